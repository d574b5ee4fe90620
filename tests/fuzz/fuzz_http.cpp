// Raw HTTP requests through the server's own parsing (Beast, with server/http.cpp's limits)
// into one in-process Service, without a socket. Every request is answered once, with a status
// of 100..599; a JSON answer parses, an error answer has the documented {"error": {code,
// message}} shape, a PNG answer decodes; and nothing ends in a 500 "internal" (an exception
// that no route expected).
//
// Session ids are random, so a target may name the harness's own sessions: "{id}" is a live
// session at pace "manual" (not stepped), "{run}" a finished short run (with samples). Up to 4
// requests per input, pipelined as on one connection. Solves are what make a request slow, so
// after an input that changed anything (any method but GET and HEAD) every session but the run
// goes and a fresh "{id}" is made: sessions, runs, steps and paces that inputs ask for never
// pile up on the stepper thread.
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "render/render.hpp"
#include "server/http.hpp"
#include "server/log.hpp"
#include "server/service.hpp"
#include "tests/fuzz/fuzz.hpp"

using namespace tubeguard;
using namespace std::chrono_literals;
using fuzz::require;
using nlohmann::json;
namespace beast = boost::beast;
namespace http = beast::http;

namespace {

server::Service* service = nullptr;  // never destroyed: its threads outlive the inputs
std::string live_id, run_id;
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
  run_id = service->create(kRun, server::Reply([done](server::Response r) {
                             std::lock_guard lock(done->m);
                             done->response = std::move(r);
                             done->cv.notify_all();
                           }));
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
  live_id = service->create(kLive);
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
  live_id = service->create(kLive);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const server::HttpLimits limits;
  std::string_view rest = fuzz::text_of(data, size);
  bool changed = false;
  for (int n = 0; n < 4 && !rest.empty(); ++n) {
    // As server/http.cpp reads a request.
    http::request_parser<http::string_body> parser;
    parser.body_limit(limits.max_body);
    parser.header_limit(static_cast<std::uint32_t>(limits.max_header));
    parser.eager(true);
    beast::error_code ec;
    while (!parser.is_done() && !ec) {
      const std::size_t used =
          rest.empty() ? 0 : parser.put(boost::asio::buffer(rest.data(), rest.size()), ec);
      rest.remove_prefix(used);
      if (ec == http::error::need_more) ec = {};
      if (used == 0 && !ec) {
        parser.put_eof(ec);  // the client closed: no more bytes will come
        break;
      }
    }
    if (ec || !parser.is_done()) break;  // the connection answers 400, 413 or 431 itself
    auto& msg = parser.get();
    if (msg.version() >= 11 && msg.count(http::field::host) != 1) break;  // 400
    if (msg.target().size() > limits.max_target) break;                   // 414
    server::Request r;
    r.method = std::string(msg.method_string());
    std::string target(msg.target());
    replace_all(target, "{id}", live_id);
    replace_all(target, "{run}", run_id);
    const auto q = target.find('?');
    r.path = target.substr(0, q);
    if (q != std::string::npos) r.query = target.substr(q + 1);
    r.authorization = std::string(msg[http::field::authorization]);
    r.content_type = std::string(msg[http::field::content_type]);
    r.body = std::move(msg.body());
    changed = changed || (r.method != "GET" && r.method != "HEAD");
    const std::string line = r.method + " " + target;
    const bool keep_alive = msg.keep_alive();
    const auto t0 = std::chrono::steady_clock::now();
    auto res = call(std::move(r), 2s);
    if (trace)
      std::fprintf(
          stderr, "fuzz_http: %s -> %d in %.0f ms\n", line.c_str(), res ? res->status : 0,
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (res) check(line, *res);
    if (!keep_alive) break;
  }
  if (changed) tidy();
  return 0;
}
