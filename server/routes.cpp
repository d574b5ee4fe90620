// The route table and the dispatch through it: one row per operation of api/openapi.yaml, and
// from the table alone the 404s, the 405s with their Allow, the token check, the query
// parameters each operation takes and the metric labels.
#include <algorithm>
#include <atomic>
#include <cctype>
#include <charconv>

#include "api/paths.hpp"
#include "api/version.hpp"
#include "server/openapi.hpp"
#include "server/service.hpp"
#include "server/service_parts.hpp"
#include "server/uri.hpp"

namespace tubeguard::server {

using nlohmann::json;
namespace paths = api::paths;

const Service::Routes::Row* Service::Routes::table(std::size_t& n) {
  static const Row rows[] = {
      {"GET", paths::health, health, true, {}, false},
      {"GET", paths::metrics, metrics, false, {}, false},
      {"GET", paths::openapi, openapi, false, {}, false},
      {"POST", paths::runs, create_run, false, {}, false},
      {"GET", paths::sessions, list_sessions, false, {}, false},
      {"POST", paths::sessions, create_session, false, {}, false},
      {"GET", paths::session, get_session, false, {}, false},
      {"DELETE", paths::session, delete_session, false, {}, false},
      {"GET", paths::session_commands, list_commands, false, {}, false},
      {"POST", paths::session_commands, command, false, {}, false},
      {"GET", paths::session_samples, samples, false, {"from", "to", "every", "format"}, false},
      {"GET", paths::session_result, result, false, {}, false},
      {"GET", paths::session_alarms, alarms, false, {}, false},
      {"GET", paths::session_stream, stream, false, {"every"}, false},
      {"GET", paths::session_plot, plot, false, {}, true},
      {"GET", paths::campaigns, list_campaigns, false, {}, false},
      {"POST", paths::campaigns, create_campaign, false, {}, false},
      {"GET", paths::campaign, get_campaign, false, {}, false},
      {"DELETE", paths::campaign, delete_campaign, false, {}, false},
      {"GET", paths::campaign_runs_csv, campaign_runs_csv, false, {}, false},
      {"GET", paths::campaign_summary_csv, campaign_summary_csv, false, {}, false},
      {"GET", paths::campaign_summary_json, campaign_summary_json, false, {}, false},
      {"GET", paths::campaign_figure, campaign_figure, false, {"name"}, false},
  };
  n = std::size(rows);
  return rows;
}

std::vector<std::string> Service::operations() {
  std::size_t n = 0;
  const Routes::Row* rows = Routes::table(n);
  std::vector<std::string> out;
  for (std::size_t i = 0; i < n; ++i)
    out.push_back(std::string(rows[i].method) + ' ' + rows[i].pattern);
  return out;
}

namespace {

// Sends a reply at most once; a request whose reply was never sent (a task dropped at
// shutdown, a bug) is answered 503 when the last copy goes, so no client waits forever.
struct ReplyOnce {
  Reply reply;
  std::atomic<bool> sent{false};
  ~ReplyOnce() {
    if (sent) return;
    Response r;
    r.status = 503;
    r.close = true;
    r.body = R"({"error":{"code":"unavailable","message":"the request was dropped","path":null}})";
    try {
      reply(std::move(r));
    } catch (...) {
    }
  }
};

// Compares without an early exit, so the time taken says nothing about the token.
bool constant_time_equal(const std::string& a, const std::string& b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < a.size(); ++i)
    diff |= a[i] ^ b[i % std::max<std::size_t>(b.size(), 1)];
  return diff == 0 && !b.empty();
}

}  // namespace

void Service::handle(Request req, Reply reply) {
  // The last line of defence: whatever a handler throws becomes one error reply (a 500 on a
  // connection that is then closed, for a fault of the server's), and a reply is sent exactly
  // once.
  auto state = std::make_shared<ReplyOnce>();
  state->reply = std::move(reply);
  Reply once = [state](Response r) {
    if (!state->sent.exchange(true)) state->reply(std::move(r));
  };
  Call call{req, once};
  try {
    route(call);
  } catch (...) {
    if (state->sent) return;
    const HttpError e = http_error(std::current_exception());
    Reply with_headers = [once, headers = e.headers,
                          close = e.status >= 500 &&
                                  std::string_view(e.code) == "internal"](Response r) {
      for (auto& h : headers) r.headers.push_back(h);
      r.close = close;
      once(std::move(r));
    };
    reply_error(with_headers, e.status, e.code, echo(e.message), e.path.empty() ? "" : echo(e.path),
                call.label, call.session);
  }
}

void Service::route(Call& c) {
  const Request& req = c.req;
  auto parts = split_path(req.path);
  if (!parts) throw HttpError{400, "bad_request", "the path is not percent-encoded UTF-8", ""};
  c.parts = std::move(*parts);
  c.head = req.method == "HEAD";
  std::string allow;
  const Routes::Row* row = Routes::match(c, c.head ? "GET" : req.method, allow);
  if (c.parts.size() >= 3 && c.parts[0] == "v1" && c.parts[1] == "sessions") c.session = c.parts[2];
  Routes::check_token(*this, c, row);
  if (allow.empty()) throw HttpError{404, "not_found", "no route " + echo(req.path, 120), ""};
  if (!row)
    throw HttpError{
        405, "method_not_allowed", req.method + " is not allowed here", "", {{"Allow", allow}}};
  Routes::take_query(c, *row);
  if (std::string_view(row->pattern).find("{id}") != std::string_view::npos &&
      c.parts[1] == "sessions") {
    c.entry = find(c.session);
    if (!c.entry) throw HttpError{404, "not_found", "no session " + echo(c.session, 120), "id"};
    // Only its description is there until it is back (from its checkpoint, replayed).
    if (c.entry->recovering && row->handler != Routes::get_session)
      throw HttpError{503,
                      "recovering",
                      "the session is being brought back after a restart; try again shortly",
                      "",
                      {{"Retry-After", "1"}}};
  }
  row->handler(*this, c);
}

bool Service::Routes::matches(const char* pattern, const std::vector<std::string>& parts) {
  std::string_view p = pattern;
  std::size_t i = 0;
  while (!p.empty()) {
    p.remove_prefix(1);  // '/'
    const std::size_t slash = std::min(p.find('/'), p.size());
    const std::string_view seg = p.substr(0, slash);
    p.remove_prefix(slash);
    if (i >= parts.size() || (seg != "{id}" && seg != parts[i])) return false;
    ++i;
  }
  return i == parts.size();
}

const Service::Routes::Row* Service::Routes::match(Call& c, const std::string& method,
                                                   std::string& allow) {
  std::size_t n = 0;
  const Row* rows = table(n);
  const Row* row = nullptr;
  for (std::size_t i = 0; i < n; ++i) {
    if (!matches(rows[i].pattern, c.parts)) continue;
    c.label = rows[i].pattern;
    allow += (allow.empty() ? "" : ", ") + std::string(rows[i].method);
    if (std::string_view(rows[i].method) == "GET") allow += ", HEAD";
    if (method == rows[i].method) row = &rows[i];
  }
  return row;
}

void Service::Routes::check_token(const Service& s, Call& c, const Row* row) {
  if ((row && row->open) || s.options_.token.empty() ||
      constant_time_equal(c.req.authorization, "Bearer " + s.options_.token))
    return;
  c.label = "unauthorized";
  throw HttpError{401,
                  "unauthorized",
                  "a valid 'Authorization: Bearer' token is required",
                  "",
                  {{"WWW-Authenticate", "Bearer realm=\"tubeguard\""}}};
}

void Service::Routes::take_query(Call& c, const Row& row) {
  std::optional<QueryError> qerr;
  c.query = parse_query(c.req.query, qerr);
  if (qerr) throw HttpError{400, "bad_request", qerr->message, qerr->key};
  if (row.any_keys) return;
  for (const auto& kv : c.query)
    if (std::find_if(row.keys.begin(), row.keys.end(),
                     [&](const char* k) { return kv.first == k; }) == row.keys.end())
      throw HttpError{422, "invalid", "unknown query parameter", kv.first};
}

// ---- What the handlers share ------------------------------------------------------------------

std::string idempotency_key(const Request& req) {
  const std::string& k = req.idempotency_key;
  const bool visible =
      std::all_of(k.begin(), k.end(), [](unsigned char c) { return c > 0x20 && c < 0x7f; });
  if (k.size() > 255 || !visible)
    throw HttpError{400, "bad_request", "Idempotency-Key must be 1 to 255 visible ASCII characters",
                    ""};
  return k;
}

json parse_body(const Request& req) {
  std::string ct = req.content_type.substr(0, req.content_type.find(';'));
  while (!ct.empty() && ct.back() == ' ') ct.pop_back();
  std::transform(ct.begin(), ct.end(), ct.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ct != "application/json")
    throw HttpError{415, "unsupported_media_type", "the body must be application/json", ""};
  if (req.body.empty()) throw HttpError{400, "bad_request", "empty body", ""};
  try {
    return api::parse_json_text(req.body);
  } catch (const api::ScenarioError& e) {
    // A duplicate key names its field; a syntax error has no path.
    if (!e.path().empty()) throw;
    throw HttpError{400, "bad_request", e.message(), ""};
  }
}

long query_long(const std::map<std::string, std::string>& q, const char* key, long fallback,
                long lo, long hi) {
  auto it = q.find(key);
  if (it == q.end() || it->second.empty()) return fallback;
  long v = 0;
  const auto* b = it->second.data();
  const auto r = std::from_chars(b, b + it->second.size(), v);
  if (r.ec != std::errc() || r.ptr != b + it->second.size() || v < lo || v > hi)
    throw HttpError{
        422, "invalid",
        std::string("must be an integer from ") + std::to_string(lo) + " to " + std::to_string(hi),
        key};
  return v;
}

HttpError not_kept() {
  return {410, "gone",
          "the samples of a session that ended before the server restarted are not kept (its "
          "result, alarms and commands are)",
          ""};
}

// ---- Handlers of the service itself -----------------------------------------------------------

void Service::Routes::health(Service& s, Call& c) {
  std::size_t n, recovering = 0;
  {
    std::shared_lock lock(s.registry_m_);
    n = s.sessions_.size();
    for (const auto& [id, e] : s.sessions_) recovering += e->recovering ? 1 : 0;
  }
  s.reply_json(c.reply, 200,
               {{"status", "ok"},
                {"version", TUBEGUARD_VERSION},
                {"sessions", n},
                {"recovering", recovering}},
               c.label);
}

void Service::Routes::openapi(Service& s, Call& c) {
  Response r;
  r.content_type = "application/yaml";
  r.body = openapi_yaml();
  s.metrics_->request(c.label, 200);
  c.reply(std::move(r));
}

}  // namespace tubeguard::server
