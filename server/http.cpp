#include "server/http.hpp"

#include <array>
#include <atomic>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket/rfc6455.hpp>
#include <cerrno>
#include <chrono>
#include <optional>

#include "campaign/clock.hpp"
#include "server/connection.hpp"
#include "server/errors.hpp"
#include "server/ws_session.hpp"

namespace tubeguard::server {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using connection::Registry;
using connection::Session;
using connection::SseSession;
using connection::WsSession;

namespace {

// A connection reading requests and writing their answers, until it closes or a stream is
// asked for (it hands its socket to an SseSession and goes) or a WebSocket (a WsSession).
class HttpSession : public Session, public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket socket, const Handler& handler, const HttpLimits& limits,
              Registry& registry)
      : stream_(std::move(socket)),
        buffer_(limits.max_header),
        handler_(handler),
        limits_(limits),
        registry_(registry) {}

  // The first request's header timeout counts from the connect.
  void start() {
    net::dispatch(stream_.get_executor(), [self = shared_from_this()] { self->read(true); });
  }

  void close() override {
    net::post(stream_.get_executor(), [self = shared_from_this()] {
      beast::error_code ec;
      self->stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    });
  }

  double idle_since() const override { return idle_since_.load(); }

  void close_idle() override {
    net::post(stream_.get_executor(), [self = shared_from_this()] {
      if (self->idle_since_.load() < 0) return;  // a request came in meanwhile
      self->shutdown();
    });
  }

 private:
  // What follows the answer being written.
  enum class After {
    read,   // the next request (keep-alive)
    close,  // the connection closes
    drain,  // what the client still sends is read and dropped, then it closes
  };

  // A new request. Each one has header_timeout_s for its head and body from its first byte
  // (the first request of a connection from the connect); waiting for that byte between
  // requests is the idle timeout.
  void read(bool first = false) {
    parser_.emplace();
    parser_->body_limit(limits_.max_body);
    parser_->header_limit(static_cast<std::uint32_t>(limits_.max_header));
    head_bytes_ = body_bytes_ = 0;
    idle_since_ = campaign::now_s();
    const bool started = first || buffer_.size() > 0;
    awaiting_first_byte_ = !started;
    stream_.expires_after(
        std::chrono::seconds(started ? limits_.header_timeout_s : limits_.idle_timeout_s));
    if (started) return parse();
    read_more();
  }

  // Bytes from the socket into buffer_, which holds at most max_header bytes the parser could
  // not use: a full buffer is a framing line (or trailer section) that does not end.
  void read_more() {
    const std::size_t room = beast::read_size(buffer_, 65536);
    if (room == 0) return on_read(http::error::buffer_overflow);
    stream_.async_read_some(buffer_.prepare(room),
                            [self = shared_from_this()](beast::error_code ec, std::size_t n) {
                              self->buffer_.commit(n);
                              self->on_bytes(ec);
                            });
  }

  void on_bytes(beast::error_code ec) {
    if (ec == net::error::eof)
      ec = parser_->got_some() ? beast::error_code(http::error::partial_message)
                               : beast::error_code(http::error::end_of_stream);
    if (ec) return on_read(ec);
    if (awaiting_first_byte_) {
      awaiting_first_byte_ = false;
      stream_.expires_after(std::chrono::seconds(limits_.header_timeout_s));
    }
    parse();
  }

  // Feeds the parser what is buffered, counting the bytes it takes: the head's against
  // max_header however it was split into reads, the body's as sent (chunk framing and trailers
  // included) against max_body.
  void parse() {
    while (buffer_.size() > 0 && !parser_->is_done()) {
      const bool in_body = parser_->is_header_done();
      beast::error_code ec;
      const std::size_t used = parser_->put(buffer_.data(), ec);
      buffer_.consume(used);
      (in_body ? body_bytes_ : head_bytes_) += used;
      if (ec && ec != http::error::need_more) return on_read(ec);
      if (head_bytes_ > limits_.max_header) return on_read(http::error::header_limit);
      if (body_bytes_ > limits_.max_body) return on_read(http::error::body_limit);
      if (ec) break;  // need_more
      if (!in_body && expects_continue()) return send_continue();
      if (used == 0) break;
    }
    if (parser_->is_done()) return on_read({});
    if (!parser_->is_header_done() && head_bytes_ + buffer_.size() >= limits_.max_header)
      return on_read(http::error::header_limit);
    read_more();
  }

  // RFC 9110 10.1.1: the client waits for a 100 before it sends the body. A Content-Length
  // over the limit never gets here: the parser fails the head with body_limit, answered 413.
  bool expects_continue() const {
    const auto& req = parser_->get();
    return parser_->is_header_done() && !parser_->is_done() && req.version() >= 11 &&
           beast::iequals(req[http::field::expect], "100-continue");
  }

  void send_continue() {
    static constexpr std::string_view kContinue = "HTTP/1.1 100 Continue\r\n\r\n";
    net::async_write(stream_, net::buffer(kContinue.data(), kContinue.size()),
                     [self = shared_from_this()](beast::error_code ec, std::size_t) {
                       if (ec) return self->shutdown();
                       self->parse();
                     });
  }

  // Whether the request line alone (parsed, or in the bytes read so far) is over the target
  // limit.
  bool request_line_too_long() const {
    const auto target = parser_->get().target();
    if (!target.empty()) return target.size() > limits_.max_target;
    const auto data = buffer_.cdata();
    const std::string_view bytes(static_cast<const char*>(data.data()), data.size());
    const auto eol = bytes.find('\n');
    return (eol == std::string_view::npos ? bytes.size() : eol) > limits_.max_target;
  }

  // A request that cannot be read: closed, or answered and then closed.
  void on_read_error(beast::error_code ec) {
    after_ = After::close;
    if (ec == http::error::end_of_stream || ec == beast::error::timeout ||
        ec == net::error::operation_aborted || ec == net::error::connection_reset) {
      return shutdown();
    }
    if (ec == http::error::body_limit)
      return reject(413, error_body("payload_too_large", "request body over the limit"),
                    kBodyDrain);
    if (ec == http::error::header_limit && request_line_too_long())
      return reject(414, error_body("uri_too_long", "request target over the limit"), kHeadDrain);
    if (ec == http::error::header_limit)
      return reject(431, error_body("header_fields_too_large", "request header over the limit"),
                    kHeadDrain);
    if (ec == http::error::buffer_overflow)
      return reject(431,
                    error_body("header_fields_too_large", "a chunk line or trailer over the limit"),
                    kHeadDrain);
    reject(400, error_body("bad_request", "malformed HTTP request"), 0);
  }

  // Answers, then reads (up to `drain` bytes) what the client still sends before closing: a
  // client still writing its request sees a reset instead of the answer if the server closes
  // with unread bytes. A body may be large; a head-like line gets what may be in flight.
  void reject(int status, std::string body, std::size_t drain) {
    after_ = drain > 0 ? After::drain : After::close;
    drain_limit_ = drain;
    send_plain(status, std::move(body));
  }

  void on_read(beast::error_code ec) {
    idle_since_ = -1.0;
    head_ = upgrade_ = false;
    if (ec) return on_read_error(ec);
    auto& req = parser_->get();
    after_ = req.keep_alive() ? After::read : After::close;
    head_ = req.method() == http::verb::head;
    upgrade_ = beast::websocket::is_upgrade(req);
    // RFC 9112 3.2: an HTTP/1.1 request without exactly one Host is answered 400.
    if (req.version() >= 11 && req.count(http::field::host) != 1) {
      after_ = After::close;
      return send_plain(400, error_body("bad_request", "an HTTP/1.1 request needs one Host field"));
    }
    if (req.target().size() > limits_.max_target) {
      after_ = After::close;
      return send_plain(414, error_body("uri_too_long", "request target over the limit"));
    }
    Request r;
    r.method = std::string(req.method_string());
    const std::string_view target(req.target().data(), req.target().size());
    const auto q = target.find('?');
    r.path = std::string(target.substr(0, q));
    if (q != std::string_view::npos) r.query = std::string(target.substr(q + 1));
    r.authorization = std::string(req[http::field::authorization]);
    r.content_type = std::string(req[http::field::content_type]);
    r.idempotency_key = std::string(req["Idempotency-Key"]);
    r.body = std::move(req.body());
    r.upgrade = upgrade_;
    stream_.expires_never();
    try {
      // The callback hands its hold on the connection to the send it posts (as a WebSocket's
      // does): a copy kept by the thread that answered must not end the connection off the I/O
      // threads.
      handler_(std::move(r), [self = shared_from_this()](Response res) mutable {
        auto conn = std::move(self);
        if (!conn) return;
        const auto executor = conn->stream_.get_executor();
        net::post(executor, [conn = std::move(conn), res = std::move(res)]() mutable {
          conn->send(std::move(res));
        });
      });
    } catch (...) {
      // The handler answers its own failures; this is for one that escaped it.
      after_ = After::close;
      send_plain(500, error_body("internal", "internal error"));
    }
  }

  void send_plain(int status, std::string body) {
    Response r;
    r.status = status;
    r.body = std::move(body);
    send(std::move(r));
  }

  template <class Body>
  void write(std::shared_ptr<http::response<Body>> res) {
    stream_.expires_after(std::chrono::seconds(limits_.idle_timeout_s));
    http::async_write(stream_, *res,
                      [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
                        if (!ec && self->after_ == After::drain) return self->drain();
                        if (ec || self->after_ != After::read) return self->shutdown();
                        self->read();
                      });
  }

  void send(Response r) {
    if (r.stream && !head_) return hand_to_events(std::move(r.stream));
    if (r.socket && upgrade_) return hand_to_socket(std::move(r.socket));
    if (r.close && after_ == After::read) after_ = After::close;
    const auto status = static_cast<http::status>(r.status);
    auto fill = [&](auto& res) {
      res.set(http::field::server, "tubeguard");
      res.set(http::field::content_type, r.content_type);
      for (auto& [k, v] : r.headers) res.set(k, v);
      res.keep_alive(after_ == After::read);
    };
    if (head_) {
      // RFC 9110 9.3.2: the fields of the GET answer, Content-Length included, and no body.
      auto res = std::make_shared<http::response<http::empty_body>>(status, 11);
      fill(*res);
      res->content_length(r.body.size());
      return write(std::move(res));
    }
    auto res = std::make_shared<http::response<http::string_body>>(status, 11);
    fill(*res);
    res->body() = std::move(r.body);
    res->prepare_payload();
    write(std::move(res));
  }

  // SSE: the socket goes to a session of its own, which takes this one's place in the
  // registry; this one ends when the last handler holding it returns.
  void hand_to_events(std::shared_ptr<EventStream> events) {
    auto sse = std::make_shared<SseSession>(stream_.release_socket(), std::move(events), limits_);
    registry_.hand_over(this, sse);
    sse->start();
  }

  // Likewise a WebSocket: the upgrade request, read, goes with the socket for its answer.
  void hand_to_socket(std::shared_ptr<MessageSocket> socket) {
    auto ws = std::make_shared<WsSession>(stream_.release_socket(), parser_->release(),
                                          std::move(socket), limits_);
    registry_.hand_over(this, ws);
    ws->start();
  }

  // Discards what the client still sends (bounded in bytes and time), then closes.
  void drain() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    stream_.expires_after(std::chrono::seconds(2));
    drain_buf_ = std::make_shared<std::array<char, 65536>>();
    drain_more();
  }
  void drain_more() {
    stream_.async_read_some(net::buffer(*drain_buf_),
                            [self = shared_from_this()](beast::error_code ec, std::size_t n) {
                              self->drained_ += n;
                              if (ec || self->drained_ > self->drain_limit_)
                                return self->shutdown();
                              self->drain_more();
                            });
  }

  void shutdown() {
    idle_since_ = -1.0;
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    stream_.socket().close(ec);
  }

  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;  // bytes read and not yet parsed: at most max_header
  std::optional<http::request_parser<http::string_body>> parser_;
  std::size_t head_bytes_ = 0, body_bytes_ = 0;  // of the request being read, as sent
  bool awaiting_first_byte_ = false;             // the idle timeout runs, not the request's
  bool head_ = false;                            // the request is a HEAD
  bool upgrade_ = false;                         // the request is a WebSocket upgrade
  After after_ = After::read;
  const Handler& handler_;
  const HttpLimits& limits_;
  Registry& registry_;
  std::atomic<double> idle_since_{-1.0};
  std::size_t drained_ = 0, drain_limit_ = 0;
  static constexpr std::size_t kBodyDrain = 16 << 20, kHeadDrain = 64 << 10;
  std::shared_ptr<std::array<char, 65536>> drain_buf_;
};

// Out of descriptors or memory: the pending connection stays in the kernel's queue, so
// accepting again at once would spin.
bool resource_exhausted(const beast::error_code& ec) {
  return ec == net::error::no_descriptors || ec == net::error::no_buffer_space ||
         ec == net::error::no_memory || ec.value() == ENFILE;
}

}  // namespace

struct HttpServer::Impl : std::enable_shared_from_this<HttpServer::Impl> {
  Impl(net::io_context& ioc, Handler h, HttpLimits l)
      : ioc(ioc),
        acceptor(net::make_strand(ioc)),
        backoff(acceptor.get_executor()),
        handler(std::move(h)),
        limits(l) {}

  void accept() {
    acceptor.async_accept(net::make_strand(ioc), [self = shared_from_this()](beast::error_code ec,
                                                                             tcp::socket socket) {
      if (!self->acceptor.is_open()) return;
      if (resource_exhausted(ec)) {
        // Free a descriptor if an idle client holds one; either way wait a little before
        // the next try, so that the loop does not spin.
        const bool freed = self->registry.evict_idle();
        self->backoff.expires_after(std::chrono::milliseconds(freed ? 10 : 100));
        self->backoff.async_wait([self](beast::error_code e) {
          if (!e && self->acceptor.is_open()) self->accept();
        });
        return;
      }
      if (!ec) self->admit(std::move(socket));
      self->accept();
    });
  }

  void admit(tcp::socket socket) {
    // Only the acceptor's strand adds connections, so the room made stays until the add.
    if (!registry.make_room(limits.max_connections)) {
      // Full of busy connections: a short answer instead of a silent drop.
      static const std::string kFull = [] {
        const std::string body = error_body("unavailable", "too many open connections");
        return "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\n"
               "Connection: close\r\nRetry-After: 1\r\nContent-Length: " +
               std::to_string(body.size()) + "\r\n\r\n" + body;
      }();
      beast::error_code ec;
      socket.non_blocking(true, ec);
      socket.write_some(net::buffer(kFull), ec);
      socket.shutdown(tcp::socket::shutdown_both, ec);
      socket.close(ec);
      return;
    }
    auto c = std::make_shared<HttpSession>(std::move(socket), handler, limits, registry);
    registry.add(c);
    c->start();
  }

  net::io_context& ioc;
  tcp::acceptor acceptor;
  net::steady_timer backoff;
  Handler handler;
  HttpLimits limits;
  Registry registry;
};

HttpServer::HttpServer(net::io_context& ioc, const tcp::endpoint& endpoint, Handler handler,
                       HttpLimits limits)
    : impl_(std::make_shared<Impl>(ioc, std::move(handler), limits)) {
  auto& a = impl_->acceptor;
  a.open(endpoint.protocol());
  a.set_option(net::socket_base::reuse_address(true));
  a.bind(endpoint);
  a.listen(net::socket_base::max_listen_connections);
}

HttpServer::~HttpServer() = default;

unsigned short HttpServer::port() const { return impl_->acceptor.local_endpoint().port(); }

void HttpServer::start() { impl_->accept(); }

void HttpServer::stop() {
  net::post(impl_->acceptor.get_executor(), [impl = impl_] {
    beast::error_code ec;
    impl->acceptor.close(ec);
    impl->backoff.cancel();
  });
  impl_->registry.close_all();
}

}  // namespace tubeguard::server
