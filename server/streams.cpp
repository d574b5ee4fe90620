// Server-Sent Events, GET /v1/sessions/{id}/stream, and an external session's WebSocket,
// GET /v1/sessions/{id}/ws.
#include <algorithm>
#include <atomic>

#include "server/handlers.hpp"
#include "server/service_options.hpp"

namespace tubeguard::server {

void StreamHandlers::stream(Call& c) {
  const long every = query_long(c.query, "every", 1, 1, 1000000);
  Entry& e = *c.entry;
  if (c.head) {  // the headers a GET would have; no stream is opened
    Response r;
    r.content_type = "text/event-stream";
    return c.send(std::move(r));
  }
  auto stream = std::make_shared<EventStream>(options_.stream_buffer);
  {
    std::lock_guard lock(e.subs_m);
    std::erase_if(e.subs, [](auto& x) { return x.first->closed(); });
    if (e.subs.size() >= options_.max_streams)
      throw HttpError{429, "too_many_streams",
                      "at most " + std::to_string(options_.max_streams) + " streams per session",
                      ""};
    if (open_->load() >= options_.max_streams_total)
      throw HttpError{429, "too_many_streams",
                      "at most " + std::to_string(options_.max_streams_total) + " streams in all",
                      ""};
    // Counted while open: the stream's end gives its place back.
    ++*open_;
    stream->on_close([counter = open_] { --*counter; });
    stream->push("event: state\ndata: " + e.current_snapshot() + "\n\n");
    e.subs.emplace_back(stream, every);
  }
  {
    std::lock_guard lock(e.m);
    const auto st = e.live ? e.live->state() : api::State::finished;
    if (st == api::State::finished || st == api::State::failed) stream->close();
  }
  Response r;
  r.stream = stream;
  c.send(std::move(r));
}

namespace {

// One answer as one message: {"status": N, ...the answer's fields}, "status" first and the
// answer's bytes as they came.
std::string message_of(int status, const std::string& body) {
  std::string out = "{\"status\":" + std::to_string(status);
  const std::size_t open = body.find_first_not_of(" \t\r\n");
  if (open == std::string::npos || body[open] != '{')
    return out +
           ",\"error\":{\"code\":\"internal\",\"message\":\"an answer that is not an object\"," +
           "\"path\":null}}";
  const std::size_t first = body.find_first_not_of(" \t\r\n", open + 1);
  return out + (first != std::string::npos && body[first] == '}' ? "" : ",") +
         body.substr(open + 1);
}

// Answers a message once: an exchange dropped unanswered (a task gone at shutdown) is answered
// 503 when the last copy of its callback goes, so the client is not left waiting.
struct AnswerOnce {
  MessageSocket::Answer answer;
  std::atomic<bool> sent{false};
  void send(int status, const std::string& body) {
    if (!sent.exchange(true)) answer(message_of(status, body));
  }
  ~AnswerOnce() {
    try {
      send(503, error_body("unavailable", "the request was dropped"));
    } catch (...) {
    }
  }
};

}  // namespace

void StreamHandlers::websocket(Call& c) {
  if (!c.req.upgrade || c.head)
    throw HttpError{426,
                    "upgrade_required",
                    "a WebSocket: GET with 'Connection: Upgrade' and 'Upgrade: websocket'",
                    "",
                    {{"Upgrade", "websocket"}, {"Connection", "Upgrade"}}};
  // Counted while open: the socket's end gives its place back.
  if (sockets_->fetch_add(1) >= options_.max_websockets) {
    --*sockets_;
    throw HttpError{503,
                    "unavailable",
                    "at most " + std::to_string(options_.max_websockets) + " WebSockets in all",
                    "",
                    {{"Retry-After", "1"}}};
  }
  auto socket = std::make_shared<MessageSocket>();
  socket->closed = [counter = sockets_] { --*counter; };
  socket->message = [&exchange = exchange_, id = c.session](std::string text,
                                                            MessageSocket::Answer answer) {
    auto once = std::make_shared<AnswerOnce>();
    once->answer = std::move(answer);
    try {
      exchange.exchange(id, std::move(text),
                        [once](int status, const std::string& body) { once->send(status, body); });
    } catch (...) {
      const HttpError e = http_error(std::current_exception());
      once->send(e.status, error_body(e.code, echo(e.message), e.path));
    }
  };
  Response r;
  r.status = 101;
  r.socket = std::move(socket);
  c.send(std::move(r));
}

}  // namespace tubeguard::server
