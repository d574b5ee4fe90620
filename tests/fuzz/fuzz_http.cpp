// Raw HTTP bytes through the server's own connection, on loopback: server/http.cpp's HTTP
// session reads them (framing bounds, 100-continue, keep-alive, HEAD, pipelining, the hand-over
// to an SSE session or a WebSocket session) into one in-process Service. Every request the
// connection hands on is answered once, with a status of 100..599; a JSON answer parses, an error
// answer has the documented {"error": {code, message}} shape, a PNG answer decodes; nothing ends in
// a 500 "internal" (an exception that no route expected); and what comes back on the socket, if
// anything, starts with a status line.
//
// Session ids are random, so a target may name the harness's own sessions: "{id}" is a live
// session at pace "manual" (not stepped), "{run}" a finished short run (with samples). The
// client sends the input, closes its side and reads for at most 5 s. Solves are what make a
// request slow, so after an input that changed anything (any method but GET and HEAD) every
// session but the run goes and a fresh "{id}" is made: sessions, runs, steps and paces that
// inputs ask for never pile up on the stepper thread.
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <boost/asio/executor_work_guard.hpp>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "render/render.hpp"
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
// The server in front of it and its I/O thread's context, likewise never destroyed.
boost::asio::io_context* io = nullptr;
server::HttpServer* http_server = nullptr;
unsigned short port = 0;
std::atomic<bool> changed{false};  // a request of this input may have changed something
// Written by the fuzzing thread, read by the server's as it hands requests on (a request of
// an earlier input may still be on its way): under ids_m.
std::mutex ids_m;
std::string live_id, run_id;

void set_id(std::string& which, std::string id) {
  std::lock_guard lock(ids_m);
  which = std::move(id);
}
// TUBEGUARD_FUZZ_TRACE=1: each request, its status (0: no answer in time) and how long it took.
const bool trace = std::getenv("TUBEGUARD_FUZZ_TRACE") != nullptr;

struct Pending {
  std::mutex m;
  std::condition_variable cv;
  int calls = 0;
  std::optional<server::Response> response;
};

// The answer, if it came within `limit` (a step command or a run answers when its steps are
// done; the harness does not wait for long).
std::optional<server::Response> call(server::Request req, std::chrono::milliseconds limit) {
  auto p = std::make_shared<Pending>();
  const std::string what = req.method + " " + req.path;
  service->handle(std::move(req), [p, what](server::Response r) {
    std::lock_guard lock(p->m);
    if (++p->calls > 1) fuzz::fail("a request is answered once", what);
    p->response = std::move(r);
    p->cv.notify_all();
  });
  std::unique_lock lock(p->m);
  p->cv.wait_for(lock, limit, [&] { return p->response.has_value(); });
  return p->response;
}

server::Request request(std::string method, std::string path) {
  server::Request r;
  r.method = std::move(method);
  r.path = std::move(path);
  return r;
}

const json kLive = {{"name", "fuzz-live"}, {"plant", {{"x0", {0.8, 0.8}}}}, {"pace", "manual"}};
const json kRun = {
    {"name", "fuzz-run"},
    {"plant", {{"x0", {0.8, 0.8}}}},
    {"attacks",
     {{{"channel", "sensor"}, {"start", 0.1}, {"profile", {{"type", "bias"}, {"value", -0.05}}}}}},
    {"duration", 0.3}};

void make_run(std::chrono::milliseconds wait) {
  auto done = std::make_shared<Pending>();
  set_id(run_id, service->create(kRun, server::Reply([done](server::Response r) {
                                   std::lock_guard lock(done->m);
                                   done->response = std::move(r);
                                   done->cv.notify_all();
                                 })));
  std::unique_lock lock(done->m);
  done->cv.wait_for(lock, wait, [&] { return done->response.has_value(); });
}

// Every session but the run goes; "{id}" is made afresh, and "{run}" again if it went.
void tidy() {
  const auto list = call(request("GET", "/v1/sessions"), 2s);
  require(list && list->status == 200, "GET /v1/sessions answers 200");
  const json doc = json::parse(list->body, nullptr, false);
  require(doc.is_object() && doc.contains("sessions") && doc["sessions"].is_array(),
          "GET /v1/sessions lists sessions", list->body);
  bool run_kept = false;
  for (const auto& s : doc["sessions"]) {
    const std::string id = s.is_object() ? s.value("id", "") : "";
    if (id == run_id) {
      run_kept = true;
    } else if (!id.empty()) {
      const auto r = call(request("DELETE", "/v1/sessions/" + id), 2s);
      require(r && r->status == 200, "DELETE of a listed session answers 200", id);
    }
  }
  set_id(live_id, service->create(kLive));
  if (!run_kept) make_run(0ms);
}

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

void check(const std::string& request, server::Response& res) {
  const std::string what = request + " -> " + std::to_string(res.status);
  require(res.status >= 100 && res.status <= 599, "the status is 100..599", what);
  if (res.stream) {
    res.stream->close();  // the client went away
    // Drained as the connection drains it: false once closed and empty.
    for (std::string events; res.stream->pop_all(events); events.clear()) {
    }
    return;
  }
  if (res.socket) return;  // a WebSocket upgrade (fuzz_ws_message fuzzes what follows it)
  const std::string ct = lower(res.content_type);
  if (ct.rfind("application/json", 0) == 0) {
    const json body = json::parse(res.body, nullptr, false);
    require(!body.is_discarded(), "a JSON answer parses", what + ": " + res.body);
    // A run that failed part way answers 500 with its result (api/openapi.yaml).
    const bool failed_run = res.status == 500 && body.is_object() && body.contains("session") &&
                            !body.contains("error");
    if (res.status >= 400 && !failed_run) {
      require(body.is_object() && body.contains("error") && body["error"].is_object() &&
                  body["error"].value("code", json()).is_string() &&
                  body["error"].value("message", json()).is_string(),
              "an error answer is {\"error\": {code, message, path}}", what + ": " + res.body);
      require(!(res.status == 500 && body["error"]["code"] == "internal"),
              "no request ends in an unexpected exception (500 internal)", what + ": " + res.body);
    }
  } else if (ct == "image/png") {
    try {
      (void)render::decode_png(res.body);
    } catch (const std::runtime_error& e) {
      fuzz::fail("a PNG answer decodes", what + ": " + e.what());
    }
  }
}

void replace_all(std::string& s, std::string_view from, const std::string& to) {
  for (std::size_t p = 0; (p = s.find(from, p)) != std::string::npos; p += to.size())
    s.replace(p, from.size(), to);
}

// The handler of the server: the harness's ids in the target, the answer checked on its way
// back. A stream is closed at once (the client is gone), so its connection ends.
void handle(server::Request r, server::Reply reply) {
  {
    std::lock_guard lock(ids_m);
    for (std::string* s : {&r.path, &r.query}) {
      replace_all(*s, "{id}", live_id);
      replace_all(*s, "{run}", run_id);
    }
  }
  if (r.method != "GET" && r.method != "HEAD") changed = true;
  std::string line = r.method + " " + r.path + (r.query.empty() ? "" : "?" + r.query);
  auto calls = std::make_shared<std::atomic<int>>(0);
  const auto t0 = std::chrono::steady_clock::now();
  service->handle(std::move(r), [reply = std::move(reply), line = std::move(line), calls,
                                 t0](server::Response res) {
    if (++*calls > 1) fuzz::fail("a request is answered once", line);
    if (trace)
      std::fprintf(
          stderr, "fuzz_http: %s -> %d in %.0f ms\n", line.c_str(), res.status,
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    check(line, res);
    reply(std::move(res));
  });
}

void start_server() {
  io = new net::io_context(1);
  static auto work = net::make_work_guard(*io);
  http_server = new server::HttpServer(
      *io, {net::ip::make_address("127.0.0.1"), 0},
      [](server::Request r, server::Reply reply) { handle(std::move(r), std::move(reply)); });
  http_server->start();
  port = http_server->port();
  std::thread([] { io->run(); }).detach();
}

// The input as one client sends it: written whole (or until the server closes), the client's
// side closed, and what comes back read until the server closes or `limit` passes.
std::string exchange(std::string_view input, std::chrono::milliseconds limit) {
  const int fd = fuzz::connect_loopback(port);
  const auto deadline = std::chrono::steady_clock::now() + limit;
  std::string got;
  char buf[65536];
  auto drain = [&](int wait_ms) {
    pollfd p{fd, POLLIN, 0};
    while (::poll(&p, 1, wait_ms) > 0) {
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) return false;  // closed (or reset): nothing more comes
      got.append(buf, static_cast<std::size_t>(n));
      wait_ms = 0;
    }
    return true;
  };
  bool open = true;
  while (!input.empty() && open) {
    const ssize_t n = ::send(fd, input.data(), input.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0)
      input.remove_prefix(static_cast<std::size_t>(n));
    else if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK)
      break;  // the server closed
    open = drain(n > 0 ? 0 : 10) && std::chrono::steady_clock::now() < deadline;
  }
  ::shutdown(fd, SHUT_WR);
  while (open && std::chrono::steady_clock::now() < deadline) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(std::max<long>(1, left.count()))) <= 0) break;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    got.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return got;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  server::log::configure(server::log::Format::text, server::log::Level::error);
  server::ServiceOptions options;
  options.max_sessions = 8;
  options.max_samples = 1000;
  // Solves are slow here (sanitizers, a busy machine): a time limit would fail sessions by load.
  options.solve_time_limit = 60.0;
  service = new server::Service(options);
  std::atexit([] { service->shutdown(); });
  make_run(30s);
  set_id(live_id, service->create(kLive));
  start_server();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  changed = false;
  const std::string got = exchange(fuzz::text_of(data, size), 5s);
  // An answer begins with its status line; no answer at all is a connection closed unread
  // (a read timeout, or a client gone before its request was complete).
  if (!got.empty()) {
    const bool status_line = got.size() >= 12 && got.compare(0, 9, "HTTP/1.1 ") == 0 &&
                             got[9] >= '1' && got[9] <= '5' && std::isdigit(got[10]) &&
                             std::isdigit(got[11]);
    require(status_line, "what comes back starts with a status line", got.substr(0, 200));
  }
  if (changed) tidy();
  return 0;
}
