#include "server/http.hpp"

#include <array>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <optional>

namespace tubeguard::server {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;
using tcp = net::ip::tcp;

// ---- EventStream ----------------------------------------------------------------------------

void EventStream::push(std::string event) {
  std::function<void()> wake;
  {
    std::lock_guard lock(m_);
    if (closed_) return;
    if (q_.size() >= capacity_) {
      q_.pop_front();
      ++dropped_;
    }
    q_.push_back(std::move(event));
    wake = wake_;
  }
  if (wake) wake();
}

void EventStream::close() {
  std::function<void()> wake;
  {
    std::lock_guard lock(m_);
    closed_ = true;
    wake = wake_;
  }
  if (wake) wake();
}

bool EventStream::pop_all(std::string& out) {
  std::lock_guard lock(m_);
  for (auto& e : q_) out += e;
  q_.clear();
  return !closed_ || !out.empty();
}

void EventStream::set_wake(std::function<void()> wake) {
  std::lock_guard lock(m_);
  wake_ = std::move(wake);
}

bool EventStream::closed() const {
  std::lock_guard lock(m_);
  return closed_;
}

long EventStream::dropped() const {
  std::lock_guard lock(m_);
  return dropped_;
}

// ---- Connection -----------------------------------------------------------------------------

namespace {

std::string error_body(const char* code, const char* message) {
  return std::string("{\"error\":{\"code\":\"") + code + "\",\"message\":\"" + message +
         "\",\"path\":null}}";
}

class Connection : public std::enable_shared_from_this<Connection> {
 public:
  Connection(tcp::socket socket, const Handler& handler, const HttpLimits& limits)
      : stream_(std::move(socket)),
        handler_(handler),
        limits_(limits),
        ping_(stream_.get_executor()) {}

  void start() {
    net::dispatch(stream_.get_executor(), [self = shared_from_this()] { self->read(); });
  }

  void close_stream() {
    net::post(stream_.get_executor(), [self = shared_from_this()] {
      if (self->events_)
        self->events_->close();
      else {
        beast::error_code ec;
        self->stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
      }
    });
  }

 private:
  void read() {
    parser_.emplace();
    parser_->body_limit(limits_.max_body);
    parser_->header_limit(16 * 1024);
    // The first request gets the header timeout; later ones on a kept-alive connection the
    // idle timeout, so an idle client holds nothing for long.
    stream_.expires_after(
        std::chrono::seconds(first_ ? limits_.header_timeout_s : limits_.idle_timeout_s));
    first_ = false;
    http::async_read(
        stream_, buffer_, *parser_,
        [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_read(ec); });
  }

  void on_read(beast::error_code ec) {
    if (ec == http::error::end_of_stream || ec == beast::error::timeout ||
        ec == net::error::operation_aborted || ec == net::error::connection_reset ||
        ec == net::error::eof) {
      return shutdown();
    }
    if (ec == http::error::body_limit) {
      keep_alive_ = false;
      drain_ = true;  // read the rest of the body, or the client sees a reset, not the 413
      return send_plain(413, error_body("payload_too_large", "request body over the limit"));
    }
    if (ec) {
      keep_alive_ = false;
      return send_plain(400, error_body("bad_request", "malformed HTTP request"));
    }
    auto& req = parser_->get();
    keep_alive_ = req.keep_alive();
    Request r;
    r.method = std::string(req.method_string());
    const std::string target(req.target());
    const auto q = target.find('?');
    r.path = target.substr(0, q);
    if (q != std::string::npos) r.query = target.substr(q + 1);
    r.authorization = std::string(req[http::field::authorization]);
    r.content_type = std::string(req[http::field::content_type]);
    r.body = std::move(req.body());
    stream_.expires_never();
    auto self = shared_from_this();
    handler_(std::move(r), [self](Response res) {
      net::post(self->stream_.get_executor(),
                [self, res = std::move(res)]() mutable { self->send(std::move(res)); });
    });
  }

  void send_plain(int status, std::string body) {
    Response r;
    r.status = status;
    r.body = std::move(body);
    send(std::move(r));
  }

  void send(Response r) {
    if (r.stream) return start_events(std::move(r.stream));
    auto res = std::make_shared<http::response<http::string_body>>(
        static_cast<http::status>(r.status), 11);
    res->set(http::field::server, "tubeguard");
    res->set(http::field::content_type, r.content_type);
    for (auto& [k, v] : r.headers) res->set(k, v);
    res->keep_alive(keep_alive_);
    res->body() = std::move(r.body);
    res->prepare_payload();
    stream_.expires_after(std::chrono::seconds(limits_.idle_timeout_s));
    http::async_write(stream_, *res,
                      [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
                        if (!ec && self->drain_) return self->drain();
                        if (ec || !self->keep_alive_) return self->shutdown();
                        self->read();
                      });
  }

  // SSE: headers once, then events as they come; the connection closes with the stream.
  void start_events(std::shared_ptr<EventStream> events) {
    events_ = std::move(events);
    std::weak_ptr<Connection> weak = shared_from_this();
    events_->set_wake([weak] {
      if (auto self = weak.lock())
        net::post(self->stream_.get_executor(), [self] { self->pump(); });
    });
    pending_ =
        "HTTP/1.1 200 OK\r\nServer: tubeguard\r\nContent-Type: text/event-stream\r\n"
        "Cache-Control: no-cache\r\nConnection: close\r\n\r\n: stream open\n\n";
    ping();
    pump();
  }

  void ping() {
    ping_.expires_after(std::chrono::seconds(15));
    ping_.async_wait([self = shared_from_this()](beast::error_code ec) {
      if (ec || self->done_) return;
      self->pending_ += ": ping\n\n";  // finds a vanished client, keeps proxies open
      self->pump();
      self->ping();
    });
  }

  void pump() {
    if (writing_ || done_) return;
    const bool open = events_->pop_all(pending_);
    if (pending_.empty()) {
      if (!open) {
        done_ = true;
        ping_.cancel();
        shutdown();
      }
      return;
    }
    writing_ = true;
    auto data = std::make_shared<std::string>(std::move(pending_));
    pending_.clear();
    stream_.expires_after(std::chrono::seconds(limits_.idle_timeout_s));
    net::async_write(stream_, net::buffer(*data),
                     [self = shared_from_this(), data](beast::error_code ec, std::size_t) {
                       self->writing_ = false;
                       if (ec) {
                         self->done_ = true;
                         self->ping_.cancel();
                         self->events_->close();
                         return self->shutdown();
                       }
                       self->pump();
                     });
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
                              if (ec || self->drained_ > (16u << 20)) return self->shutdown();
                              self->drain_more();
                            });
  }

  void shutdown() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    stream_.socket().close(ec);
  }

  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  const Handler& handler_;
  const HttpLimits& limits_;
  bool keep_alive_ = true;
  bool first_ = true;
  std::shared_ptr<EventStream> events_;
  std::string pending_;
  bool writing_ = false, done_ = false;
  bool drain_ = false;
  std::size_t drained_ = 0;
  std::shared_ptr<std::array<char, 65536>> drain_buf_;
  net::steady_timer ping_;
};

}  // namespace

struct HttpServer::Impl : std::enable_shared_from_this<HttpServer::Impl> {
  Impl(net::io_context& ioc, Handler h, HttpLimits l)
      : ioc(ioc), acceptor(net::make_strand(ioc)), handler(std::move(h)), limits(l) {}

  void accept() {
    acceptor.async_accept(net::make_strand(ioc), [self = shared_from_this()](beast::error_code ec,
                                                                             tcp::socket socket) {
      if (!self->acceptor.is_open()) return;
      if (!ec) {
        auto c = std::make_shared<Connection>(std::move(socket), self->handler, self->limits);
        {
          std::lock_guard lock(self->m);
          std::erase_if(self->connections, [](auto& w) { return w.expired(); });
          self->connections.push_back(c);
        }
        c->start();
      }
      self->accept();
    });
  }

  net::io_context& ioc;
  tcp::acceptor acceptor;
  Handler handler;
  HttpLimits limits;
  std::mutex m;
  std::vector<std::weak_ptr<Connection>> connections;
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
  });
  std::lock_guard lock(impl_->m);
  for (auto& w : impl_->connections)
    if (auto c = w.lock()) c->close_stream();
}

}  // namespace tubeguard::server
