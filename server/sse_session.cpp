// A stream's events on their way out: the queue the handlers push to, and the connection that
// writes it.
#include <boost/asio/write.hpp>
#include <chrono>

#include "server/connection.hpp"

namespace tubeguard::server {

// ---- EventStream ----------------------------------------------------------------------------

EventStream::~EventStream() {
  if (on_close_) on_close_();
}

void EventStream::push(std::string event) {
  std::function<void()> wake;
  {
    std::lock_guard lock(m_);
    if (closed_) return;
    if (event.size() > max_bytes_) {
      ++dropped_;
      return;
    }
    while (bytes_ + event.size() > max_bytes_ && !q_.empty()) {
      bytes_ -= q_.front().size();
      q_.pop_front();
      ++dropped_;
    }
    bytes_ += event.size();
    q_.push_back(std::move(event));
    wake = wake_;
  }
  if (wake) wake();
}

void EventStream::close() {
  std::function<void()> wake, closed;
  {
    std::lock_guard lock(m_);
    if (!closed_) closed = std::move(on_close_);
    on_close_ = nullptr;
    closed_ = true;
    wake = wake_;
  }
  if (closed) closed();
  if (wake) wake();
}

void EventStream::on_close(std::function<void()> f) {
  std::lock_guard lock(m_);
  on_close_ = std::move(f);
}

bool EventStream::pop_all(std::string& out) {
  std::lock_guard lock(m_);
  for (auto& e : q_) out += e;
  q_.clear();
  bytes_ = 0;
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
// ---- SseSession -----------------------------------------------------------------------------

namespace connection {

SseSession::SseSession(tcp::socket socket, std::shared_ptr<EventStream> events,
                       const HttpLimits& limits)
    : stream_(std::move(socket)),
      events_(std::move(events)),
      limits_(limits),
      ping_(stream_.get_executor()) {}

void SseSession::start() {
  std::weak_ptr<SseSession> weak = shared_from_this();
  events_->set_wake([weak] {
    if (auto self = weak.lock()) net::post(self->stream_.get_executor(), [self] { self->pump(); });
  });
  pending_ =
      "HTTP/1.1 200 OK\r\nServer: tubeguard\r\nContent-Type: text/event-stream\r\n"
      "Cache-Control: no-cache\r\nConnection: close\r\n\r\n: stream open\n\n";
  ping();
  pump();
}

void SseSession::close() {
  net::post(stream_.get_executor(), [self = shared_from_this()] { self->events_->close(); });
}

void SseSession::ping() {
  ping_.expires_after(std::chrono::seconds(15));
  ping_.async_wait([self = shared_from_this()](beast::error_code ec) {
    if (ec || self->done_) return;
    self->pending_ += ": ping\n\n";  // finds a vanished client, keeps proxies open
    self->pump();
    self->ping();
  });
}

void SseSession::pump() {
  if (writing_ || done_) return;
  const bool open = events_->pop_all(pending_);
  if (pending_.empty()) {
    if (!open) end();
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
                       self->events_->close();
                       return self->end();
                     }
                     self->pump();
                   });
}

void SseSession::end() {
  done_ = true;
  ping_.cancel();
  beast::error_code ec;
  stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
  stream_.socket().close(ec);
}

}  // namespace connection

}  // namespace tubeguard::server
