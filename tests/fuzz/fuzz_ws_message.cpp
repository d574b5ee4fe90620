// Raw WebSocket frames through the server's own connection, on loopback: after a fixed opening
// handshake of GET /v1/sessions/{id}/ws (a live session of one in-process Service), the input is
// sent as the client's frames, as they are (a seed's mask key is 0, so its payload reads as
// text). Beast's framing (masks, lengths, fragments, control frames, UTF-8) and the WebSocket
// session's bounds (64 KiB a message, text only, one answer per message in order) meet every
// byte. The handshake is answered 101; what comes back after it is whole server frames, never
// masked, never over the message bound; each text frame is one answer, a JSON object whose first
// key is "status" (100..599), and there are no more answers than messages the input completes;
// nothing follows a close frame, whose code is one that may be sent.
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <boost/asio/executor_work_guard.hpp>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <string>
#include <thread>

#include "api/paths.hpp"
#include "server/http.hpp"
#include "server/log.hpp"
#include "server/service.hpp"
#include "tests/fuzz/fuzz.hpp"
#include "tests/fuzz/loopback.hpp"

using namespace tubeguard;
using namespace std::chrono_literals;
using fuzz::require;
using nlohmann::json;
namespace net = boost::asio;

namespace {

server::Service* service = nullptr;  // never destroyed: its threads outlive the inputs
boost::asio::io_context* io = nullptr;
server::HttpServer* http_server = nullptr;
unsigned short port = 0;
std::string handshake;  // the opening handshake of the live session's socket

const json kLive = {{"name", "fuzz-ws"}, {"plant", {{"x0", {0.8, 0.8}}}}, {"pace", "manual"}};

// Reads what is there within `wait_ms`; false once the server closed.
bool drain(int fd, std::string& got, int wait_ms) {
  char buf[65536];
  pollfd p{fd, POLLIN, 0};
  while (::poll(&p, 1, wait_ms) > 0) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) return false;
    got.append(buf, static_cast<std::size_t>(n));
    wait_ms = 0;
  }
  return true;
}

struct Frame {
  bool fin = false;
  int opcode = 0;
  bool masked = false;
  std::uint64_t length = 0;
  std::size_t header = 0;  // bytes before the payload
};

// The frame at the start of `b`, if all of its header is there.
bool frame_at(std::string_view b, Frame& f) {
  if (b.size() < 2) return false;
  const auto byte = [&](std::size_t i) { return static_cast<unsigned char>(b[i]); };
  f.fin = (byte(0) & 0x80) != 0;
  f.opcode = byte(0) & 0x0f;
  f.masked = (byte(1) & 0x80) != 0;
  f.length = byte(1) & 0x7f;
  f.header = 2;
  const std::size_t extra = f.length == 126 ? 2 : f.length == 127 ? 8 : 0;
  if (b.size() < 2 + extra) return false;
  if (extra > 0) f.length = 0;
  for (std::size_t i = 0; i < extra; ++i) f.length = f.length << 8 | byte(2 + i);
  f.header += extra + (f.masked ? 4 : 0);
  return b.size() >= f.header;
}

// Messages the input completes, at most: its whole data frames with FIN, in order, until one
// does not fit.
long messages_in(std::string_view in) {
  long n = 0;
  Frame f;
  while (frame_at(in, f) && in.size() - f.header >= f.length) {
    if (f.fin && f.opcode <= 2) ++n;
    in.remove_prefix(f.header + static_cast<std::size_t>(f.length));
  }
  return n;
}

struct Seen {
  long answers = 0;
  bool closed = false;  // a close frame came
};

// The whole frames of `out` so far.
Seen scan(std::string_view out) {
  Seen seen;
  Frame f;
  while (frame_at(out, f) && out.size() - f.header >= f.length) {
    seen.answers += f.opcode == 0x1 ? 1 : 0;
    seen.closed = seen.closed || f.opcode == 0x8;
    out.remove_prefix(f.header + static_cast<std::size_t>(f.length));
  }
  return seen;
}

void check_answers(std::string_view out, long messages) {
  long answers = 0;
  Frame f;
  while (!out.empty()) {
    // The server may have been cut off mid-frame only by its own close of the socket, which
    // comes after a close frame or an error; a partial frame at the end is that.
    if (!frame_at(out, f) || out.size() - f.header < f.length) return;
    require(!f.masked, "a server frame is not masked");
    require(f.length <= server::HttpLimits{}.max_message, "a server frame is within the bound");
    const std::string_view payload = out.substr(f.header, static_cast<std::size_t>(f.length));
    require(f.opcode == 0x1 || f.opcode == 0x8 || f.opcode == 0x9 || f.opcode == 0xa,
            "the server sends text, close, ping or pong", std::to_string(f.opcode));
    if (f.opcode == 0x1) {
      require(f.fin, "an answer is one frame");
      ++answers;
      require(payload.rfind("{\"status\":", 0) == 0, "an answer starts with its status", payload);
      const json a = json::parse(payload, nullptr, false);
      require(a.is_object() && a["status"].is_number_integer() && a["status"] >= 100 &&
                  a["status"] <= 599,
              "an answer is a JSON object with a status of 100..599", payload);
    }
    out.remove_prefix(f.header + static_cast<std::size_t>(f.length));
    if (f.opcode == 0x8) {
      require(out.empty(), "nothing follows a close frame");
      if (payload.size() >= 2) {
        const int code =
            static_cast<unsigned char>(payload[0]) << 8 | static_cast<unsigned char>(payload[1]);
        // Ours (1001, 1008), Beast's (1002, 1007, 1009) or the client's echoed (RFC 6455 5.5.1),
        // never one reserved for no frame (1005, 1006, 1015) or below 1000.
        require(code >= 1000 && code != 1004 && code != 1005 && code != 1006 && code != 1015,
                "the close code may be sent", std::to_string(code));
      }
    }
  }
  require(answers <= messages, "no more answers than messages",
          std::to_string(answers) + " > " + std::to_string(messages));
}

void start_server() {
  io = new net::io_context(1);
  static auto work = net::make_work_guard(*io);
  http_server = new server::HttpServer(*io, {net::ip::make_address("127.0.0.1"), 0},
                                       [](server::Request r, server::Reply reply) {
                                         service->handle(std::move(r), std::move(reply));
                                       });
  http_server->start();
  port = http_server->port();
  std::thread([] { io->run(); }).detach();
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  server::log::configure(server::log::Format::text, server::log::Level::error);
  server::ServiceOptions options;
  options.max_sessions = 4;
  options.max_samples = 1000;
  options.solve_time_limit = 60.0;  // sanitizers and a busy machine: no failure by load
  service = new server::Service(options);
  std::atexit([] { service->shutdown(); });
  const std::string id = service->create(kLive);
  handshake = "GET " + api::paths::of(api::paths::session_ws, id) +
              " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: Upgrade\r\nUpgrade: websocket\r\n"
              "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n";
  start_server();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string_view input = fuzz::text_of(data, size);
  const int fd = fuzz::connect_loopback(port);
  require(::send(fd, handshake.data(), handshake.size(), MSG_NOSIGNAL) ==
              static_cast<ssize_t>(handshake.size()),
          "the handshake is sent");
  std::string got;
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (got.find("\r\n\r\n") == std::string::npos && std::chrono::steady_clock::now() < deadline)
    if (!drain(fd, got, 50)) break;
  const std::size_t head = got.find("\r\n\r\n");
  require(head != std::string::npos && got.rfind("HTTP/1.1 101 ", 0) == 0,
          "the handshake is answered 101", got.substr(0, 200));
  std::string frames = got.substr(head + 4);
  const long messages = messages_in(input);
  bool open = true;
  while (!input.empty() && open) {
    const ssize_t n = ::send(fd, input.data(), input.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0)
      input.remove_prefix(static_cast<std::size_t>(n));
    else if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK)
      break;  // the server closed
    open = drain(fd, frames, n > 0 ? 0 : 10) && std::chrono::steady_clock::now() < deadline;
  }
  // The client's side stays open (a half-closed WebSocket is a dropped one) until each message
  // is answered or the server closes.
  while (open && std::chrono::steady_clock::now() < deadline) {
    const Seen seen = scan(frames);
    if (seen.closed || seen.answers >= messages) break;
    open = drain(fd, frames, 50);
  }
  ::close(fd);
  check_answers(frames, messages);
  return 0;
}
