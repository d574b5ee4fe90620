// How the service answers: every reply goes through a Responder, which counts it in the metrics
// under its route's label as it sends it, and a Call is one request on its way through the route
// table with the Responder that answers it.
#pragma once

#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "api/json_text.hpp"
#include "campaign/clock.hpp"
#include "server/errors.hpp"
#include "server/http.hpp"
#include "server/metrics.hpp"

namespace tubeguard::server {

struct Entry;

using campaign::now_ms;
using campaign::now_s;

// Every body the service writes goes through here: text that is not UTF-8 becomes U+FFFD
// instead of an exception, so no client input can make serialising a reply fail.
inline std::string text(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

// Client text quoted back in a message: UTF-8 without control characters, and bounded.
inline std::string echo(std::string_view s, std::size_t max = 1024) {
  return api::safe_excerpt(s, max);
}

// Answers one request, from whichever thread finishes its work; copied into that work.
class Responder {
 public:
  Responder(Reply reply, Metrics& metrics, std::string label, std::string session = "")
      : reply_(std::move(reply)),
        metrics_(&metrics),
        label_(std::move(label)),
        session_(std::move(session)) {}

  void send(Response r) const;
  void json(int status, const nlohmann::json& body) const;
  // The error body; a server fault is logged (at most ten lines a second), a client's mistake
  // only at debug.
  void error(int status, const char* code, const std::string& message,
             const std::string& path = "") const;
  void error(const HttpError& e) const;
  // What was thrown while answering, as one error reply: its headers, the client text in it
  // quoted back bounded, and a 500 of the server's own on a connection that is then closed.
  void fail(const std::exception_ptr& thrown) const;
  const std::string& label() const { return label_; }

 private:
  Reply reply_;
  Metrics* metrics_;
  std::string label_, session_;
};

struct Call {
  Request& req;
  Reply reply;
  Metrics& metrics;
  std::vector<std::string> parts{};
  std::map<std::string, std::string> query{};
  std::string label = "unknown";   // the route's pattern once matched: the metric label
  std::shared_ptr<Entry> entry{};  // for /v1/sessions/{id}/...
  std::string session{};           // the id named in the path, for the log
  bool head = false;               // answered as GET without a body (the connection drops it)

  Responder responder() const { return {reply, metrics, label, session}; }
  void send(Response r) const { responder().send(std::move(r)); }
  void send_json(int status, const nlohmann::json& body) const { responder().json(status, body); }
};

// The request's Idempotency-Key: empty, or 1 to 255 visible ASCII characters (400 otherwise).
std::string idempotency_key(const Request& req);
// The request body as JSON: application/json and not empty (HttpError otherwise); a syntax
// error is 400, a duplicate key 422 at its path.
nlohmann::json parse_body(const Request& req);
// An integer query parameter from lo to hi, or `fallback` when absent (422 otherwise).
long query_long(const std::map<std::string, std::string>& q, const char* key, long fallback,
                long lo, long hi);
// The samples of a session that ended before a restart.
HttpError not_kept();

}  // namespace tubeguard::server
