// GET /v1/sessions/{id}/ws in process, over loopback: the real HTTP server and router in front of
// an exchange of the test's own (an echo of k), and a Beast WebSocket client. What is proved is
// the transport: the upgrade behind the token and the session lookup, the answers in order with
// their status first, and how a socket is closed. Last, the same through a whole Service.
#include <gtest/gtest.h>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "api/paths.hpp"
#include "server/handlers.hpp"
#include "server/log.hpp"
#include "server/routes.hpp"
#include "server/service.hpp"
#include "server/service_options.hpp"

namespace tubeguard::server {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using nlohmann::json;

const std::string kId = "0123456789abcdef";
const std::string kToken = "s3cret";

// Answers {"k": k, "u": [0]} from a thread of its own, as a session's stepper would, in the order
// asked; 400 at once for a body that is not an object with an integer k. k 99 is dropped
// unanswered (a task gone at shutdown); k 50 waits for release().
class Echo : public ExternalExchange {
 public:
  Echo() : worker_([this] { run(); }) {}
  ~Echo() override { stop(); }
  // Joins the worker and drops what it holds (each answered 503 as it goes). An answer posts to
  // the io_context, so this comes before the io_context goes, as the service stops its steppers
  // before the server's io_context goes.
  void stop() {
    {
      std::lock_guard lock(m_);
      stop_ = true;
    }
    cv_.notify_all();
    if (worker_.joinable()) worker_.join();
    std::deque<std::pair<long, ExchangeDone>> q;
    ExchangeDone held;
    {
      std::lock_guard lock(m_);
      q.swap(q_);
      held.swap(held_);
    }
  }
  void exchange(const std::string& id, std::string body, ExchangeDone done) override {
    const json j = json::parse(body, nullptr, false);
    if (!j.is_object() || !j.contains("k") || !j["k"].is_number_integer())
      return done(400, error_body("bad_request", "not a measurement"));
    std::lock_guard lock(m_);
    ids_.push_back(id);
    if (stop_ || j["k"] == 99) return;
    if (j["k"] == 50) {
      held_ = std::move(done);
      return;
    }
    q_.emplace_back(j["k"].get<long>(), std::move(done));
    cv_.notify_all();
  }
  void release() {
    std::lock_guard lock(m_);
    q_.emplace_back(50, std::move(held_));
    cv_.notify_all();
  }
  std::vector<std::string> ids() {
    std::lock_guard lock(m_);
    return ids_;
  }

 private:
  void run() {
    std::unique_lock lock(m_);
    for (;;) {
      cv_.wait(lock, [this] { return stop_ || !q_.empty(); });
      if (q_.empty()) return;
      auto [k, done] = std::move(q_.front());
      q_.pop_front();
      lock.unlock();
      done(200, json{{"k", k}, {"u", {0}}}.dump());
      lock.lock();
    }
  }

  std::mutex m_;
  std::condition_variable cv_;
  std::deque<std::pair<long, ExchangeDone>> q_;
  std::vector<std::string> ids_;
  ExchangeDone held_;
  bool stop_ = false;
  std::thread worker_;
};

// A synchronous WebSocket client.
struct Client {
  net::io_context ioc;
  websocket::stream<beast::tcp_stream> ws{ioc};
  websocket::response_type response;  // of the handshake
  beast::error_code ec;               // of the handshake

  Client(unsigned short port, const std::string& token, const std::string& id = kId) {
    beast::get_lowest_layer(ws).connect({net::ip::make_address("127.0.0.1"), port});
    beast::get_lowest_layer(ws).expires_after(std::chrono::seconds(30));
    ws.set_option(websocket::stream_base::decorator([token](websocket::request_type& req) {
      if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
    }));
    ws.handshake(response, "127.0.0.1", api::paths::of(api::paths::session_ws, id), ec);
  }
  void send(const std::string& text) { ws.write(net::buffer(text)); }
  std::string receive() {
    beast::flat_buffer b;
    ws.read(b);
    return beast::buffers_to_string(b.data());
  }
  // Reads until the server closes: the close code it gave (0: none came, the error instead).
  int closed_with(beast::error_code& read_error) {
    beast::flat_buffer b;
    for (;;) {
      ws.read(b, read_error);
      if (read_error) return read_error == websocket::error::closed ? ws.reason().code : 0;
      b.consume(b.size());
    }
  }
};

class WebSocketTest : public ::testing::Test {
 protected:
  explicit WebSocketTest(std::size_t max_websockets = 256)
      : memory_(options_.max_model_memory),
        registry_(options_.max_sessions, memory_),
        streams_(with_max(max_websockets), std::make_shared<std::atomic<std::size_t>>(0), echo_,
                 sockets_),
        router_({{.method = "GET",
                  .pattern = api::paths::session_ws,
                  .handler = [this](Call& c) { streams_.websocket(c); }}},
                kToken, registry_, metrics_),
        work_(net::make_work_guard(ioc_)),
        server_(ioc_, {net::ip::make_address("127.0.0.1"), 0}, [this](Request r, Reply reply) {
          router_.handle(std::move(r), std::move(reply));
        }) {
    log::configure(log::Format::text, log::Level::error);
    auto e = std::make_shared<Entry>();
    e->id = kId;
    registry_.restore(e);
    server_.start();
    io_ = std::thread([this] { ioc_.run(); });
  }
  ~WebSocketTest() override {
    echo_.stop();
    server_.stop();
    work_.reset();
    ioc_.stop();
    io_.join();
  }
  const ServiceOptions& with_max(std::size_t n) {
    options_.max_websockets = n;
    return options_;
  }
  unsigned short port() const { return server_.port(); }
  // The open WebSockets counted, once it is `n` (the count follows a close asynchronously).
  std::size_t sockets_when(std::size_t n) {
    for (int i = 0; i < 500 && sockets_->load() != n; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return sockets_->load();
  }
  // The socket's path by plain HTTP (Beast's client keeps a refused handshake's answer to
  // itself): with `upgrade`, an opening handshake's fields. The answer's status.
  int get(bool upgrade, const std::string& token = kToken, const std::string& id = kId) {
    net::io_context ioc;
    beast::tcp_stream s(ioc);
    s.connect({net::ip::make_address("127.0.0.1"), port()});
    http::request<http::empty_body> req(http::verb::get, api::paths::of(api::paths::session_ws, id),
                                        11);
    req.set(http::field::host, "127.0.0.1");
    if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
    if (upgrade) {
      req.set(http::field::connection, "Upgrade");
      req.set(http::field::upgrade, "websocket");
      req.set(http::field::sec_websocket_version, "13");
      req.set(http::field::sec_websocket_key, "dGhlIHNhbXBsZSBub25jZQ==");
    }
    http::write(s, req);
    beast::flat_buffer b;
    http::response<http::string_body> res;
    http::read(s, b, res);
    upgrade_header_ = std::string(res[http::field::upgrade]);
    retry_after_ = std::string(res[http::field::retry_after]);
    body_ = json::parse(res.body(), nullptr, false);
    return res.result_int();
  }

  ServiceOptions options_;
  Metrics metrics_;
  ModelMemory memory_;
  SessionRegistry registry_;
  Echo echo_;
  std::shared_ptr<std::atomic<std::size_t>> sockets_ =
      std::make_shared<std::atomic<std::size_t>>(0);
  StreamHandlers streams_;
  Router router_;
  net::io_context ioc_;
  net::executor_work_guard<net::io_context::executor_type> work_;
  HttpServer server_;
  std::thread io_;
  std::string upgrade_header_, retry_after_;
  json body_;
};

TEST_F(WebSocketTest, ThreeExchangesAreAnsweredInOrderWithTheStatusFirst) {
  Client c(port(), kToken);
  ASSERT_FALSE(c.ec) << c.ec.message() << " " << c.response.result_int();
  EXPECT_EQ(c.response.result_int(), 101);
  EXPECT_EQ(c.response[http::field::server], "tubeguard");
  for (int k = 0; k < 3; ++k) {
    c.send(json{{"k", k}, {"y", {0.79, 0.8}}}.dump());
    EXPECT_EQ(c.receive(), "{\"status\":200,\"k\":" + std::to_string(k) + ",\"u\":[0]}");
  }
  EXPECT_EQ(echo_.ids(), std::vector<std::string>(3, kId));
  EXPECT_EQ(sockets_->load(), 1u);
}

TEST_F(WebSocketTest, MessagesSentAheadWaitTheirTurnAndAreAnsweredInOrder) {
  Client c(port(), kToken);
  ASSERT_FALSE(c.ec) << c.ec.message();
  for (int k = 0; k < 5; ++k) c.send(json{{"k", k}, {"y", {0.8, 0.8}}}.dump());
  for (int k = 0; k < 5; ++k)
    EXPECT_EQ(c.receive(), "{\"status\":200,\"k\":" + std::to_string(k) + ",\"u\":[0]}");
}

// The message after the one in flight is read ahead, so a ping is answered while an answer is
// awaited: here the answer is released only by the pong.
TEST_F(WebSocketTest, APingIsAnsweredWhileAnAnswerIsAwaited) {
  Client c(port(), kToken);
  ASSERT_FALSE(c.ec) << c.ec.message();
  std::vector<std::string> seen;
  c.ws.control_callback([&](websocket::frame_type kind, beast::string_view) {
    if (kind != websocket::frame_type::pong) return;
    seen.emplace_back("pong");
    echo_.release();
  });
  c.send(json{{"k", 50}, {"y", {0.8, 0.8}}}.dump());
  c.ws.ping("");
  seen.push_back(c.receive());
  EXPECT_EQ(seen, (std::vector<std::string>{"pong", "{\"status\":200,\"k\":50,\"u\":[0]}"}));
}

TEST_F(WebSocketTest, AWrongTokenIs401AndNoUpgrade) {
  EXPECT_EQ(Client(port(), "wrong").ec, websocket::error::upgrade_declined);
  EXPECT_EQ(get(true, "wrong"), 401) << body_.dump();
  EXPECT_EQ(body_["error"]["code"], "unauthorized") << body_.dump();
  EXPECT_EQ(get(true, ""), 401) << body_.dump();
  EXPECT_EQ(sockets_->load(), 0u);
}

TEST_F(WebSocketTest, AnUnknownSessionIs404AndNoUpgrade) {
  EXPECT_EQ(Client(port(), kToken, "fedcba9876543210").ec, websocket::error::upgrade_declined);
  EXPECT_EQ(get(true, kToken, "fedcba9876543210"), 404) << body_.dump();
  EXPECT_EQ(body_["error"]["path"], "id") << body_.dump();
  EXPECT_EQ(sockets_->load(), 0u);
}

TEST_F(WebSocketTest, APlainGetIs426NamingTheUpgrade) {
  EXPECT_EQ(get(false), 426) << body_.dump();
  EXPECT_EQ(upgrade_header_, "websocket");
  EXPECT_EQ(body_["error"]["code"], "upgrade_required") << body_.dump();
}

TEST_F(WebSocketTest, AMessageOverTheMaximumIsClosedAsTooBig) {
  Client c(port(), kToken);
  ASSERT_FALSE(c.ec) << c.ec.message();
  c.send(std::string(HttpLimits{}.max_message, ' '));  // at the bound: read, answered 400
  EXPECT_EQ(json::parse(c.receive())["status"], 400);
  c.send(std::string(HttpLimits{}.max_message + 1, ' '));
  beast::error_code ec;
  EXPECT_EQ(c.closed_with(ec), static_cast<int>(websocket::close_code::too_big)) << ec.message();
  EXPECT_EQ(sockets_when(0), 0u);
}

TEST_F(WebSocketTest, ABinaryMessageIsClosedAsAgainstPolicy) {
  Client c(port(), kToken);
  ASSERT_FALSE(c.ec) << c.ec.message();
  c.ws.binary(true);
  c.send(json{{"k", 0}, {"y", {0.8, 0.8}}}.dump());
  beast::error_code ec;
  EXPECT_EQ(c.closed_with(ec), static_cast<int>(websocket::close_code::policy_error))
      << ec.message();
  EXPECT_EQ(c.ws.reason().reason, "text messages only");
  EXPECT_EQ(sockets_when(0), 0u);
}

TEST_F(WebSocketTest, TextThatIsNotJsonIsAnsweredAndTheSocketStaysOpen) {
  Client c(port(), kToken);
  ASSERT_FALSE(c.ec) << c.ec.message();
  c.send("{\"k\": oops");
  const json bad = json::parse(c.receive());
  EXPECT_EQ(bad["status"], 400) << bad.dump();
  EXPECT_EQ(bad["error"]["code"], "bad_request") << bad.dump();
  c.send(json{{"k", 0}, {"y", {0.8, 0.8}}}.dump());
  EXPECT_EQ(c.receive(), "{\"status\":200,\"k\":0,\"u\":[0]}");
}

TEST_F(WebSocketTest, AnExchangeDroppedUnansweredIsAnswered503) {
  Client c(port(), kToken);
  ASSERT_FALSE(c.ec) << c.ec.message();
  c.send(json{{"k", 99}, {"y", {0.8, 0.8}}}.dump());
  const json dropped = json::parse(c.receive());
  EXPECT_EQ(dropped["status"], 503) << dropped.dump();
  EXPECT_EQ(dropped["error"]["code"], "unavailable") << dropped.dump();
  c.send(json{{"k", 1}, {"y", {0.8, 0.8}}}.dump());
  EXPECT_EQ(c.receive(), "{\"status\":200,\"k\":1,\"u\":[0]}");
}

TEST_F(WebSocketTest, TheServerStoppingClosesEachSocketAsGoingAway) {
  Client c(port(), kToken);
  ASSERT_FALSE(c.ec) << c.ec.message();
  c.send(json{{"k", 0}, {"y", {0.8, 0.8}}}.dump());
  EXPECT_EQ(json::parse(c.receive())["status"], 200);
  server_.stop();
  beast::error_code ec;
  EXPECT_EQ(c.closed_with(ec), static_cast<int>(websocket::close_code::going_away)) << ec.message();
  EXPECT_EQ(sockets_when(0), 0u);
}

class OneWebSocketTest : public WebSocketTest {
 protected:
  OneWebSocketTest() : WebSocketTest(1) {}
};

TEST_F(OneWebSocketTest, PastTheBoundTheUpgradeIs503UntilOneCloses) {
  {
    Client first(port(), kToken);
    ASSERT_FALSE(first.ec) << first.ec.message();
    EXPECT_EQ(Client(port(), kToken).ec, websocket::error::upgrade_declined);
    EXPECT_EQ(get(true), 503) << body_.dump();
    EXPECT_EQ(body_["error"]["code"], "unavailable") << body_.dump();
    EXPECT_EQ(retry_after_, "1");
    first.ws.close(websocket::close_code::normal);
  }
  ASSERT_EQ(sockets_when(0), 0u);
  Client third(port(), kToken);
  EXPECT_FALSE(third.ec) << third.ec.message();
  EXPECT_EQ(third.response.result_int(), 101);
}

// The socket as the service wires it: its route in the real table, its exchange the service's,
// its count in /metrics. A session that is not external answers every message 409.
class ServiceWebSocketTest : public ::testing::Test {
 protected:
  ServiceWebSocketTest()
      : service_(options()),
        work_(net::make_work_guard(ioc_)),
        server_(ioc_, {net::ip::make_address("127.0.0.1"), 0}, [this](Request r, Reply reply) {
          service_.handle(std::move(r), std::move(reply));
        }) {
    server_.start();
    io_ = std::thread([this] { ioc_.run(); });
  }
  ~ServiceWebSocketTest() override {
    server_.stop();
    work_.reset();
    ioc_.stop();
    io_.join();
  }
  static ServiceOptions options() {
    log::configure(log::Format::text, log::Level::error);
    ServiceOptions o;
    o.steppers = 1;
    o.token = kToken;
    return o;
  }
  // GET /metrics: the line of `name`.
  std::string metric(const std::string& name) {
    net::io_context ioc;
    beast::tcp_stream s(ioc);
    s.connect({net::ip::make_address("127.0.0.1"), server_.port()});
    http::request<http::empty_body> req(http::verb::get, api::paths::metrics, 11);
    req.set(http::field::host, "127.0.0.1");
    req.set(http::field::authorization, "Bearer " + kToken);
    http::write(s, req);
    beast::flat_buffer b;
    http::response<http::string_body> res;
    http::read(s, b, res);
    const std::string& body = res.body();
    const auto at = body.find("\n" + name + " ");
    return at == std::string::npos ? "" : body.substr(at + 1, body.find('\n', at + 1) - at - 1);
  }

  net::io_context ioc_;  // first: the service's replies hold its connections
  Service service_;
  net::executor_work_guard<net::io_context::executor_type> work_;
  HttpServer server_;
  std::thread io_;
};

TEST_F(ServiceWebSocketTest, ASimulatedSessionAnswersEachMessage409AndTheSocketIsCounted) {
  const std::string id =
      service_.create({{"name", "simulated"}, {"plant", {{"x0", {0.8, 0.8}}}}, {"pace", "manual"}});
  Client c(server_.port(), kToken, id);
  ASSERT_FALSE(c.ec) << c.ec.message();
  EXPECT_EQ(metric("tubeguard_websockets"), "tubeguard_websockets 1");
  for (int k = 0; k < 2; ++k) {
    c.send(json{{"k", k}, {"y", {0.8, 0.8}}}.dump());
    const std::string answer = c.receive();
    EXPECT_EQ(answer.rfind("{\"status\":409,\"error\":{", 0), 0u) << answer;
    EXPECT_EQ(json::parse(answer)["error"]["code"], "conflict") << answer;
  }
  c.ws.close(websocket::close_code::normal);
  for (int i = 0; i < 500 && metric("tubeguard_websockets") != "tubeguard_websockets 0"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(metric("tubeguard_websockets"), "tubeguard_websockets 0");
  EXPECT_NE(metric("tubeguard_http_requests_total{route=\"/v1/sessions/{id}/ws\",status=\"101\"}"),
            "");
}

}  // namespace
}  // namespace tubeguard::server
