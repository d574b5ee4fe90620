// A WebSocket connection: the upgrade answered, then one message in and its answer out at a
// time.
#include "server/ws_session.hpp"

#include <boost/asio/post.hpp>
#include <chrono>

namespace tubeguard::server::connection {

WsSession::WsSession(tcp::socket socket, http::request<http::string_body> upgrade,
                     std::shared_ptr<MessageSocket> handler, const HttpLimits& limits)
    : ws_(std::move(socket)),
      upgrade_(std::move(upgrade)),
      handler_(std::move(handler)),
      limits_(limits) {}

void WsSession::start() {
  // The websocket's own timers from here on, not the TCP stream's.
  beast::get_lowest_layer(ws_).expires_never();
  websocket::stream_base::timeout timeout{};
  timeout.handshake_timeout = std::chrono::seconds(limits_.header_timeout_s);  // and the close's
  timeout.idle_timeout = std::chrono::seconds(limits_.idle_timeout_s);
  timeout.keep_alive_pings = true;
  ws_.set_option(timeout);
  ws_.set_option(websocket::stream_base::decorator(
      [](websocket::response_type& res) { res.set(http::field::server, "tubeguard"); }));
  ws_.read_message_max(limits_.max_message);
  ws_.auto_fragment(false);  // an answer is one frame, however long
  ws_.async_accept(upgrade_,
                   [self = shared_from_this()](beast::error_code ec) { self->on_accept(ec); });
}

void WsSession::close() {
  net::post(ws_.get_executor(), [self = shared_from_this()] {
    if (!self->open_) {
      self->closing_ = true;  // on_accept closes it
      return;
    }
    self->shut(websocket::close_code::going_away);
  });
}

void WsSession::on_accept(beast::error_code ec) {
  upgrade_ = {};
  if (ec) return end();
  open_ = true;
  if (closing_) {
    closing_ = false;
    return shut(websocket::close_code::going_away);
  }
  read();
}

void WsSession::read() {
  if (reading_ || closing_ || done_ || ahead_) return;
  reading_ = true;
  ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
    self->on_read(ec);
  });
}

void WsSession::on_read(beast::error_code ec) {
  reading_ = false;
  // A close from the client, a message too big, a protocol error or the idle timeout: Beast
  // has answered with its close frame (or dropped the connection) already.
  if (ec) return end();
  if (closing_) return;
  if (!ws_.got_text()) {
    buffer_.consume(buffer_.size());
    return shut(websocket::close_reason(websocket::close_code::policy_error, "text messages only"));
  }
  ahead_ = beast::buffers_to_string(buffer_.data());
  buffer_.consume(buffer_.size());
  next();
  read();
}

void WsSession::next() {
  if (in_flight_ || !ahead_ || closing_ || done_) return;
  in_flight_ = true;
  std::string text = std::move(*ahead_);
  ahead_.reset();
  // The callback gives its hold on the session to the write it posts: a copy of it that
  // outlives the call (kept by whichever thread answered) must not be the session's last owner,
  // whose end would then run off the I/O threads, perhaps after the io_context. The post itself
  // (and the executor's copy) touch the io_context after the write may have run: the answering
  // threads end before the io_context does (the service's steppers stop first).
  handler_->message(std::move(text), [self = shared_from_this()](std::string answer) mutable {
    auto session = std::move(self);
    if (!session) return;
    const auto executor = session->ws_.get_executor();
    net::post(executor, [session = std::move(session), answer = std::move(answer)]() mutable {
      session->write(std::move(answer));
    });
  });
}

void WsSession::write(std::string text) {
  if (closing_ || done_) return;
  writing_ = true;
  out_ = std::move(text);
  ws_.text(true);
  ws_.async_write(
      net::buffer(out_),
      [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_write(ec); });
}

void WsSession::on_write(beast::error_code ec) {
  writing_ = false;
  in_flight_ = false;
  out_.clear();
  if (ec) return end();
  if (shut_) {
    const websocket::close_reason reason = *shut_;
    shut_.reset();
    closing_ = false;
    return shut(reason);
  }
  next();
  read();
}

// Sends the close frame (after the answer being written, if any); Beast then waits for the
// client's, within the handshake timeout, and closes the socket.
void WsSession::shut(const websocket::close_reason& reason) {
  if (closing_ || done_) return;
  closing_ = true;
  if (writing_) {
    shut_ = reason;
    return;
  }
  ws_.async_close(reason, [self = shared_from_this()](beast::error_code) { self->end(); });
}

void WsSession::end() {
  if (done_) return;
  done_ = true;
  beast::get_lowest_layer(ws_).close();
}

}  // namespace tubeguard::server::connection
