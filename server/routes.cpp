// The route table and the dispatch through it: one row per operation of api/openapi.yaml, and
// from the table alone the 404s, the 405s with their Allow, the token check, the query
// parameters each operation takes and the metric labels.
#include <algorithm>
#include <atomic>
#include <cctype>
#include <charconv>

#include "api/paths.hpp"
#include "api/version.hpp"
#include "server/handlers.hpp"
#include "server/openapi.hpp"
#include "server/routes.hpp"
#include "server/uri.hpp"

namespace tubeguard::server {

namespace paths = api::paths;

using nlohmann::json;

// NOLINTNEXTLINE(readability-function-size)
std::vector<Route> route_table(ServiceHandlers& service, SessionHandlers& sessions,
                               StreamHandlers& streams, OutputHandlers& outputs,
                               CampaignHandlers& campaigns, ModelHandlers& models,
                               ExternalHandlers& external) {
  // Each row's handler, bound to its class's object.
  auto to = [](auto& handlers, auto member) {
    return [&handlers, member](Call& c) { (handlers.*member)(c); };
  };
  using Se = ServiceHandlers;
  using S = SessionHandlers;
  using C = CampaignHandlers;
  return {
      {.method = "GET",
       .pattern = paths::health,
       .handler = to(service, &Se::health),
       .open = true},
      {.method = "GET", .pattern = paths::metrics, .handler = to(service, &Se::metrics)},
      {.method = "GET", .pattern = paths::openapi, .handler = to(service, &Se::openapi)},
      {.method = "POST", .pattern = paths::runs, .handler = to(sessions, &S::create_run)},
      {.method = "GET", .pattern = paths::sessions, .handler = to(sessions, &S::list_sessions)},
      {.method = "POST", .pattern = paths::sessions, .handler = to(sessions, &S::create_session)},
      {.method = "GET",
       .pattern = paths::session,
       .handler = to(sessions, &S::get_session),
       .while_recovering = true},
      {.method = "DELETE", .pattern = paths::session, .handler = to(sessions, &S::delete_session)},
      {.method = "GET",
       .pattern = paths::session_commands,
       .handler = to(sessions, &S::list_commands)},
      {.method = "POST", .pattern = paths::session_commands, .handler = to(sessions, &S::command)},
      {.method = "GET",
       .pattern = paths::session_samples,
       .handler = to(outputs, &OutputHandlers::samples),
       .keys = {"from", "to", "every", "format"}},
      {.method = "GET", .pattern = paths::session_result, .handler = to(sessions, &S::result)},
      {.method = "GET", .pattern = paths::session_alarms, .handler = to(sessions, &S::alarms)},
      {.method = "GET",
       .pattern = paths::session_stream,
       .handler = to(streams, &StreamHandlers::stream),
       .keys = {"every"}},
      {.method = "GET",
       .pattern = paths::session_ws,
       .handler = to(streams, &StreamHandlers::websocket)},
      {.method = "GET",
       .pattern = paths::session_plot,
       .handler = to(outputs, &OutputHandlers::plot),
       .any_keys = true},
      {.method = "POST",
       .pattern = paths::session_measurements,
       .handler = to(external, &ExternalHandlers::measurements)},
      {.method = "GET",
       .pattern = paths::session_record,
       .handler = to(external, &ExternalHandlers::record)},
      {.method = "GET", .pattern = paths::campaigns, .handler = to(campaigns, &C::list_campaigns)},
      {.method = "POST",
       .pattern = paths::campaigns,
       .handler = to(campaigns, &C::create_campaign)},
      {.method = "GET", .pattern = paths::campaign, .handler = to(campaigns, &C::get_campaign)},
      {.method = "DELETE",
       .pattern = paths::campaign,
       .handler = to(campaigns, &C::delete_campaign)},
      {.method = "GET",
       .pattern = paths::campaign_runs_csv,
       .handler = to(campaigns, &C::campaign_runs_csv)},
      {.method = "GET",
       .pattern = paths::campaign_summary_csv,
       .handler = to(campaigns, &C::campaign_summary_csv)},
      {.method = "GET",
       .pattern = paths::campaign_summary_json,
       .handler = to(campaigns, &C::campaign_summary_json)},
      {.method = "GET",
       .pattern = paths::campaign_figure,
       .handler = to(campaigns, &C::campaign_figure),
       .keys = {"name"}},
      {.method = "GET",
       .pattern = paths::models,
       .handler = to(models, &ModelHandlers::list_models)},
      {.method = "GET", .pattern = paths::model, .handler = to(models, &ModelHandlers::get_model)},
      {.method = "POST",
       .pattern = paths::model_check,
       .handler = to(models, &ModelHandlers::check_model)},
  };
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
    r.body = error_body("unavailable", "the request was dropped");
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

void Router::handle(Request req, Reply reply) const {
  // The last line of defence.
  auto state = std::make_shared<ReplyOnce>();
  state->reply = std::move(reply);
  Reply once = [state](Response r) {
    if (!state->sent.exchange(true)) state->reply(std::move(r));
  };
  Call call{req, once, metrics_};
  try {
    route(call);
  } catch (...) {
    if (state->sent) return;
    Responder(once, metrics_, call.label, call.session).fail(std::current_exception());
  }
}

void Router::route(Call& c) const {
  const Request& req = c.req;
  auto parts = split_path(req.path);
  if (!parts) throw HttpError{400, "bad_request", "the path is not percent-encoded UTF-8", ""};
  c.parts = std::move(*parts);
  c.head = req.method == "HEAD";
  std::string allow;
  const Route* row = match(c, c.head ? "GET" : req.method, allow);
  if (c.parts.size() >= 3 && c.parts[0] == "v1" && c.parts[1] == "sessions") c.session = c.parts[2];
  check_token(c, row);
  if (allow.empty()) throw HttpError{404, "not_found", "no route " + echo(req.path, 120), ""};
  if (!row)
    throw HttpError{
        405, "method_not_allowed", req.method + " is not allowed here", "", {{"Allow", allow}}};
  take_query(c, *row);
  if (std::string_view(row->pattern).find("{id}") != std::string_view::npos &&
      c.parts[1] == "sessions") {
    c.entry = registry_.find(c.session);
    if (!c.entry) throw HttpError{404, "not_found", "no session " + echo(c.session, 120), "id"};
    // Only its description is there until it is back (from its checkpoint, replayed).
    if (c.entry->recovering && !row->while_recovering)
      throw HttpError{503,
                      "recovering",
                      "the session is being brought back after a restart; try again shortly",
                      "",
                      {{"Retry-After", "1"}}};
  }
  row->handler(c);
}

namespace {

bool matches(const char* pattern, const std::vector<std::string>& parts) {
  std::string_view p = pattern;
  std::size_t i = 0;
  while (!p.empty()) {
    p.remove_prefix(1);  // '/'
    const std::size_t slash = std::min(p.find('/'), p.size());
    const std::string_view seg = p.substr(0, slash);
    p.remove_prefix(slash);
    const bool variable = !seg.empty() && seg.front() == '{';  // {id}, {name}
    if (i >= parts.size() || (!variable && seg != parts[i])) return false;
    ++i;
  }
  return i == parts.size();
}

}  // namespace

const Route* Router::match(Call& c, const std::string& method, std::string& allow) const {
  const Route* row = nullptr;
  for (const Route& r : table_) {
    if (!matches(r.pattern, c.parts)) continue;
    c.label = r.pattern;
    allow += (allow.empty() ? "" : ", ") + std::string(r.method);
    if (std::string_view(r.method) == "GET") allow += ", HEAD";
    if (method == r.method) row = &r;
  }
  return row;
}

void Router::check_token(Call& c, const Route* row) const {
  if ((row && row->open) || token_.empty() ||
      constant_time_equal(c.req.authorization, "Bearer " + token_))
    return;
  c.label = "unauthorized";
  throw HttpError{401,
                  "unauthorized",
                  "a valid 'Authorization: Bearer' token is required",
                  "",
                  {{"WWW-Authenticate", "Bearer realm=\"tubeguard\""}}};
}

void Router::take_query(Call& c, const Route& row) {
  std::optional<QueryError> qerr;
  c.query = parse_query(c.req.query, qerr);
  if (qerr) throw HttpError{400, "bad_request", qerr->message, qerr->key};
  if (row.any_keys) return;
  for (const auto& kv : c.query)
    if (std::find_if(row.keys.begin(), row.keys.end(),
                     [&](const std::string& k) { return kv.first == k; }) == row.keys.end())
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

void ServiceHandlers::health(Call& c) {
  std::size_t n = 0, recovering = 0;
  registry_.each([&](Entry& e) {
    ++n;
    recovering += e.recovering ? 1 : 0;
  });
  c.send_json(200, {{"status", "ok"},
                    {"version", TUBEGUARD_VERSION},
                    {"sessions", n},
                    {"recovering", recovering}});
}

void ServiceHandlers::openapi(Call& c) {
  Response r;
  r.content_type = "application/yaml";
  r.body = openapi_yaml();
  c.send(std::move(r));
}

}  // namespace tubeguard::server
