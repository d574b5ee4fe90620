// What the HTTP server's files share of an open connection: the kind every one is, the
// registry of those open, and the session a stream's socket goes to.
#pragma once

#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "server/http.hpp"

namespace tubeguard::server::connection {

namespace beast = boost::beast;
namespace net = boost::asio;
using tcp = net::ip::tcp;

// One open connection, whichever kind holds it now: what the server's connection bound and
// stop() see of it.
class Session {
 public:
  virtual ~Session() = default;
  // Waiting for a request (none in progress, no stream): the first to go when the server is
  // full. Negative when busy.
  virtual double idle_since() const { return -1.0; }
  virtual void close_idle() {}
  // At stop: a stream ends, a request connection shuts.
  virtual void close() = 0;
};

// The open connections. A connection handed from one session to another keeps its place, so
// that it counts once against max_connections throughout.
class Registry {
 public:
  // Whether one more may open: fewer than `max` are open, or the one idle the longest is
  // closed to make room.
  bool make_room(std::size_t max) {
    std::lock_guard lock(m_);
    std::erase_if(list_, [](auto& w) { return w.expired(); });
    return list_.size() < max || evict_idle_locked();
  }
  void add(const std::shared_ptr<Session>& s) {
    std::lock_guard lock(m_);
    list_.push_back(s);
  }
  // `from`'s place goes to `to`; after close_all(), `to` is closed at once.
  void hand_over(const Session* from, const std::shared_ptr<Session>& to) {
    std::lock_guard lock(m_);
    if (stopped_) to->close();
    for (auto& w : list_)
      if (w.lock().get() == from) {
        w = to;
        return;
      }
    list_.push_back(to);
  }
  bool evict_idle() {
    std::lock_guard lock(m_);
    return evict_idle_locked();
  }
  void close_all() {
    std::lock_guard lock(m_);
    stopped_ = true;
    for (auto& w : list_)
      if (auto c = w.lock()) c->close();
  }

 private:
  // Closes the connection idle the longest; false if none is idle.
  bool evict_idle_locked() {
    std::shared_ptr<Session> oldest;
    double since = 0.0;
    for (auto& w : list_)
      if (auto c = w.lock()) {
        const double t = c->idle_since();
        if (t >= 0.0 && (!oldest || t < since)) {
          oldest = c;
          since = t;
        }
      }
    if (!oldest) return false;
    oldest->close_idle();
    return true;
  }

  std::mutex m_;
  std::vector<std::weak_ptr<Session>> list_;
  bool stopped_ = false;
};

// A connection given to Server-Sent Events, after Beast's websocket_session: its request is
// read, so it only writes (the head once, then events as they come, a ping every 15 s) and
// closes with its stream.
class SseSession : public Session, public std::enable_shared_from_this<SseSession> {
 public:
  SseSession(tcp::socket socket, std::shared_ptr<EventStream> events, const HttpLimits& limits);

  void start();
  void close() override;

 private:
  void ping();
  void pump();
  void end();

  beast::tcp_stream stream_;
  std::shared_ptr<EventStream> events_;
  const HttpLimits& limits_;
  net::steady_timer ping_;
  std::string pending_;   // written next
  bool writing_ = false;  // a write is under way
  bool done_ = false;     // the stream ended and the socket is closed
};

}  // namespace tubeguard::server::connection
