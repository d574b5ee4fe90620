// A small asynchronous HTTP/1.1 server on Boost.Beast, after Beast's advanced server example:
// a listener accepts, each connection is a session that owns its socket and keeps itself alive
// with shared_from_this. An HTTP session only translates bytes to Request and Response to bytes
// (what a request means is the Handler's business); an answer that opens a stream hands the
// socket to an SSE session, which only writes events, as Beast hands a socket to a websocket
// session, and an upgrade answered with a MessageSocket hands it to a WebSocket session.
#pragma once

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp misses std::exchange under C++20

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace tubeguard::server {

struct Request {
  std::string method;  // HEAD is answered as GET without the body
  std::string path;    // without the query
  std::string query;   // after '?', undecoded
  std::string authorization;
  std::string content_type;
  std::string idempotency_key;  // the Idempotency-Key header, if any
  std::string body;
  bool upgrade = false;  // a WebSocket opening handshake (GET with Upgrade: websocket)
};

// Server-Sent Events for one client: the producer never waits; when the client reads too
// slowly, the oldest events are dropped (and counted) so that it cannot slow anyone down, and
// what waits for it stays under `max_bytes`.
class EventStream {
 public:
  explicit EventStream(std::size_t max_bytes = 256 << 10) : max_bytes_(max_bytes) {}
  ~EventStream();
  void push(std::string event);  // any thread
  void close();                  // any thread
  // Called once, when the stream closes (or is destroyed unclosed).
  void on_close(std::function<void()> f);
  // Connection side.
  bool pop_all(std::string& out);  // false once closed and drained
  void set_wake(std::function<void()> wake);
  bool closed() const;
  long dropped() const;

 private:
  mutable std::mutex m_;
  std::deque<std::string> q_;
  std::size_t max_bytes_, bytes_ = 0;
  long dropped_ = 0;
  bool closed_ = false;
  std::function<void()> wake_;
  std::function<void()> on_close_;
};

// A WebSocket for one client, after its upgrade: each text message in goes to `message` with
// the function that answers it (once, from any thread) as one text message out; the next
// message is given on only after that answer is written.
struct MessageSocket {
  using Answer = std::function<void(std::string text)>;
  std::function<void(std::string text, Answer answer)> message;
  std::function<void()> closed;  // once, when the socket goes
  MessageSocket() = default;
  MessageSocket(const MessageSocket&) = delete;
  MessageSocket& operator=(const MessageSocket&) = delete;
  ~MessageSocket() {
    if (closed) closed();
  }
};

struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  std::shared_ptr<EventStream> stream;  // set: an SSE response that stays open
  // Set, on an upgrade request: the connection becomes this WebSocket (101 Switching Protocols).
  std::shared_ptr<MessageSocket> socket;
  bool close = false;  // close the connection after this response
};

// Called once per request on an I/O thread; `reply` may be called later, from any thread.
using Reply = std::function<void(Response)>;
using Handler = std::function<void(Request, Reply)>;

// What one client can make the HTTP layer hold (README "Limits").
struct HttpLimits {
  std::size_t max_body = 1 << 20;      // as sent, chunk framing and trailers included: 413 past it
  std::size_t max_header = 16 << 10;   // request line and fields together: 431 past it; also
                                       // each chunk line, and the last chunk with its trailer
  std::size_t max_target = 8 << 10;    // the request target: 414 past it
  std::size_t max_connections = 1024;  // past it the oldest idle connection is closed, or 503
  int header_timeout_s = 10;  // to send one request, head and body, from its first byte (the
                              // first request of a connection: from the connect)
  int idle_timeout_s = 60;    // between requests, for the next one's first byte; on a
                              // WebSocket, without a frame (a ping goes out at half of it)
  std::size_t max_message = 64 << 10;  // one WebSocket message: closed with 1009 past it
};

class HttpServer {
 public:
  HttpServer(boost::asio::io_context& ioc, const boost::asio::ip::tcp::endpoint& endpoint,
             Handler handler, HttpLimits limits = {});
  ~HttpServer();
  unsigned short port() const;
  void start();
  // Stops accepting and closes every open stream.
  void stop();

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

}  // namespace tubeguard::server
