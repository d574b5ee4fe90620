#include "server/service.hpp"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <random>
#include <sstream>

#include "api/run.hpp"
#include "server/log.hpp"
#include "server/openapi.hpp"
#include "server/report.hpp"
#include "server/version.hpp"

namespace tubeguard::server {

using nlohmann::json;

namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double now_ms() { return now_s() * 1000.0; }

std::string new_id() {
  static std::mutex m;
  static std::mt19937_64 rng{std::random_device{}()};
  std::lock_guard lock(m);
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(rng()));
  return buf;
}

// Compares without an early exit, so the time taken says nothing about the token.
bool constant_time_equal(const std::string& a, const std::string& b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < a.size(); ++i)
    diff |= a[i] ^ b[i % std::max<std::size_t>(b.size(), 1)];
  return diff == 0 && !b.empty();
}

std::vector<std::string> split_path(const std::string& path) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < path.size()) {
    while (i < path.size() && path[i] == '/') ++i;
    const std::size_t j = path.find('/', i);
    if (i < path.size()) out.push_back(path.substr(i, j == std::string::npos ? j : j - i));
    if (j == std::string::npos) break;
    i = j;
  }
  return out;
}

std::map<std::string, std::string> parse_query(const std::string& q) {
  std::map<std::string, std::string> out;
  std::size_t i = 0;
  while (i <= q.size() && !q.empty()) {
    const std::size_t amp = std::min(q.find('&', i), q.size());
    const std::string kv = q.substr(i, amp - i);
    const std::size_t eq = kv.find('=');
    if (!kv.empty()) out[kv.substr(0, eq)] = eq == std::string::npos ? "" : kv.substr(eq + 1);
    i = amp + 1;
    if (amp >= q.size()) break;
  }
  return out;
}

struct HttpError {
  int status;
  const char* code;
  std::string message;
  std::string path;
};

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

std::string sse(const char* event, const json& data) {
  return std::string("event: ") + event + "\ndata: " + data.dump() + "\n\n";
}

constexpr double kSolveBuckets[] = {0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.5};

}  // namespace

struct Service::Metrics {
  std::atomic<long> steps{0}, alarms{0}, missed{0};
  std::mutex m;
  long solve_count = 0;
  double solve_sum = 0.0;
  long buckets[std::size(kSolveBuckets)] = {};
  std::map<std::pair<std::string, int>, long> requests;

  void solve(double seconds) {
    std::lock_guard lock(m);
    ++solve_count;
    solve_sum += seconds;
    for (std::size_t i = 0; i < std::size(kSolveBuckets); ++i)
      if (seconds <= kSolveBuckets[i]) ++buckets[i];
  }
  void request(const std::string& route, int status) {
    std::lock_guard lock(m);
    ++requests[{route, status}];
  }
};

struct Service::Entry {
  std::mutex m;  // guards live
  std::unique_ptr<api::LiveSession> live;
  double next_due = 0.0;
  std::mutex snap_m;
  std::string snapshot;  // describe(), refreshed after every step, read without waiting on m
  std::mutex subs_m;
  std::vector<std::pair<std::shared_ptr<EventStream>, long>> subs;  // stream, every
  std::optional<Reply> run_reply;   // POST /v1/runs waits for the run to finish
  std::optional<Reply> step_reply;  // a step command waits for its steps
  bool run = false;                 // made by POST /v1/runs
  bool alarm_logged = false;        // since the last ack_alarm: alarms come in bursts

  void refresh() {
    std::string s = live->describe().dump();
    std::lock_guard lock(snap_m);
    snapshot = std::move(s);
  }
  void publish(const char* event, const json& data) {
    std::lock_guard lock(subs_m);
    std::erase_if(subs, [](auto& s) { return s.first->closed(); });
    if (subs.empty()) return;
    const bool sample = std::string_view(event) == "sample";
    const long k = sample ? data["k"].get<long>() : 0;
    std::string text;
    for (auto& [stream, every] : subs) {
      if (sample && k % every != 0) continue;
      if (text.empty()) text = sse(event, data);
      stream->push(text);
    }
  }
  void close_streams() {
    std::lock_guard lock(subs_m);
    for (auto& s : subs) s.first->close();
    subs.clear();
  }
};

Service::Service(ServiceOptions options)
    : options_(std::move(options)), metrics_(std::make_unique<Metrics>()) {
  thread_ = std::thread([this] { stepper(); });
}

Service::~Service() { shutdown(); }

void Service::shutdown() {
  {
    std::lock_guard lock(tasks_m_);
    if (stopping_ && !thread_.joinable()) return;
    stopping_ = true;
  }
  tasks_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  renderer_.stop();
  std::shared_lock lock(registry_m_);
  for (auto& [id, e] : sessions_) e->close_streams();
}

void Service::post(Task task) {
  {
    std::lock_guard lock(tasks_m_);
    tasks_.push_back(std::move(task));
  }
  tasks_cv_.notify_one();
}

std::shared_ptr<Service::Entry> Service::find(const std::string& id) {
  std::shared_lock lock(registry_m_);
  auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second;
}

void Service::step_entry(Entry& e) {
  const engine::Sample& s = e.live->step();
  ++metrics_->steps;
  if (s.alarm) ++metrics_->alarms;
  metrics_->solve(s.solve_ms / 1000.0);
}

void Service::stepper() {
  std::vector<std::shared_ptr<Entry>> entries;
  for (;;) {
    std::deque<Task> tasks;
    {
      std::lock_guard lock(tasks_m_);
      tasks.swap(tasks_);
      if (tasks.empty() && stopping_) break;
    }
    for (auto& t : tasks) t();

    double now = now_s();
    double wake = now + 0.25;
    {
      std::shared_lock lock(registry_m_);
      entries.clear();
      for (auto& [id, e] : sessions_) entries.push_back(e);
    }
    for (auto& ep : entries) {
      Entry& e = *ep;
      std::unique_lock lock(e.m);
      api::LiveSession& live = *e.live;
      const bool pending = live.pending_steps() > 0;
      if (pending) {
        wake = now;  // explicit steps run one per round, like pace "max"
      } else if (!live.paced()) {
        continue;
      } else if (live.pace().kind == api::Pace::realtime) {
        const double period = live.dt() / live.pace().factor;
        if (e.next_due > now) {
          wake = std::min(wake, e.next_due);
          continue;
        }
        // A step that starts more than a period late missed its pace; far behind (a pause,
        // an overloaded machine), the schedule restarts from now instead of catching up.
        if (e.next_due > 0.0 && now - e.next_due > period) ++metrics_->missed;
        e.next_due =
            (e.next_due == 0.0 || now - e.next_due > 1.0) ? now + period : e.next_due + period;
        wake = std::min(wake, e.next_due);
      } else {
        wake = now;  // "max": step again as soon as the others have had their turn
      }
      try {
        if (pending) {
          live.run_pending_step();
          ++metrics_->steps;
        } else {
          step_entry(e);
        }
      } catch (const std::exception& ex) {
        live.fail(ex.what());
      }
      e.refresh();
      if (e.step_reply && live.pending_steps() == 0) {
        Response r;
        r.body = live.step_answer().dump();
        metrics_->request("/v1/sessions/{id}/commands", 200);
        (*e.step_reply)(std::move(r));
        e.step_reply.reset();
      }
      if (live.state() == api::State::finished || live.state() == api::State::failed) {
        if (e.run_reply) {
          Response r;
          json body = live.result();
          body["session"] = live.id();
          body["links"] = {{"session", "/v1/sessions/" + live.id()},
                           {"samples", "/v1/sessions/" + live.id() + "/samples?format=csv"}};
          r.body = body.dump();
          r.status = live.state() == api::State::finished ? 200 : 500;
          metrics_->request("/v1/runs", r.status);
          (*e.run_reply)(std::move(r));
          e.run_reply.reset();
        }
        e.close_streams();  // the final state event went out: nothing more will come
      }
      now = now_s();
    }
    std::unique_lock lock(tasks_m_);
    if (!tasks_.empty() || stopping_) continue;
    const double delay = wake - now_s();
    if (delay > 0)
      tasks_cv_.wait_for(lock, std::chrono::duration<double>(delay),
                         [this] { return !tasks_.empty() || stopping_; });
  }
}

void Service::log_event(Entry& e, const char* event, const json& data) {
  const std::string_view ev = event;
  const std::string& id = e.live->id();
  if (ev == "alarm") {
    // CUSUM restarts after each alarm, so an attack raises one every few steps: the first of
    // a burst is logged, the rest until the next ack_alarm are only counted (alarms, metrics).
    if (e.alarm_logged) return;
    e.alarm_logged = true;
    log::warning(
        "alarm raised",
        {{"session", id}, {"k", data["k"]}, {"t", data["t"]}, {"statistic", data["statistic"]}});
  } else if (ev == "command") {
    const json& cmd = data["command"];
    const json& answer = data["answer"];
    const std::string name = cmd.value("cmd", "");
    json f = {{"session", id}, {"k", data["k"]}, {"t", data["t"]}};
    if (name == "attack") {
      f["attack"] = answer["id"];
      f["channel"] = cmd.value("channel", json());
      f["index"] = cmd.value("index", json(0));
      f["profile"] = cmd.value("profile", json());
      if (!answer["end"].is_null()) f["end"] = answer["end"];
      log::info("attack started", f);
    } else if (name == "stop_attack") {
      f["attack"] = cmd["id"];
      log::info("attack stopped", f);
    } else if (name == "ack_alarm") {
      e.alarm_logged = false;
      f["acknowledged"] = answer["acknowledged"];
      log::info("alarms acknowledged", f);
    } else {
      f["command"] = cmd;
      log::write(name == "step" ? log::Level::debug : log::Level::info, "command", f);
    }
  } else if (ev == "state") {
    const std::string state = data.value("state", "");
    if (state != "finished" && state != "failed") return;  // pause, resume: logged as commands
    const json d = e.live->describe();
    json f = {{"session", id}, {"k", data["k"]}, {"t", data["t"]}, {"alarms", d["alarms"]}};
    if (state == "finished") {
      log::info(e.run ? "run finished" : "session finished", f);
    } else {
      f["error"] = d.value("failure", "");
      log::error(e.run ? "run failed" : "session failed", f);
    }
  }
}

std::string Service::create(const json& doc, std::optional<Reply> run_reply) {
  const bool run = run_reply.has_value();
  api::ParseOptions po;
  po.require_duration = run;
  po.allow_pace = !run;
  api::Scenario scenario = api::parse_scenario(doc, po);
  if (run) scenario.pace = {api::Pace::max, 0.0};
  const std::string id = new_id();
  auto e = std::make_shared<Entry>();
  api::LiveOptions lo;
  // A run keeps all its samples (up to a bound), so that they can be fetched afterwards.
  lo.max_samples =
      run ? std::clamp<std::size_t>(scenario.steps, 1, 2'000'000) : options_.max_samples;
  e->live = std::make_unique<api::LiveSession>(id, std::move(scenario), now_ms, lo);
  Entry* raw = e.get();
  e->run = run;
  e->live->on_event = [raw](const char* event, const json& data) {
    raw->publish(event, data);
    log_event(*raw, event, data);
  };
  e->refresh();
  e->run_reply = std::move(run_reply);
  std::unique_lock lock(registry_m_);
  // Finished runs make room for new sessions, oldest first.
  for (auto it = runs_.begin(); sessions_.size() >= options_.max_sessions && it != runs_.end();) {
    auto s = sessions_.find(*it);
    bool done = s == sessions_.end();
    if (!done) {
      std::lock_guard l(s->second->snap_m);
      done = s->second->snapshot.find("\"state\":\"finished\"") != std::string::npos;
    }
    if (done) {
      if (s != sessions_.end()) sessions_.erase(s);
      it = runs_.erase(it);
    } else {
      ++it;
    }
  }
  if (sessions_.size() >= options_.max_sessions)
    throw HttpError{429, "too_many_sessions",
                    "at most " + std::to_string(options_.max_sessions) + " sessions", ""};
  // Logged before the stepper can see it, so that this line comes before its events.
  json fields = {{"session", id}, {"name", e->live->scenario().name}};
  if (!run) fields["pace"] = api::pace_json(e->live->pace());
  if (e->live->scenario().steps > 0) fields["steps"] = e->live->scenario().steps;
  log::info(run ? "run started" : "session created", fields);
  sessions_[id] = e;
  if (run) runs_.push_back(id);
  lock.unlock();
  post([] {});  // wake the stepper
  return id;
}

void Service::reply_json(Reply& reply, int status, const json& body, const std::string& route) {
  Response r;
  r.status = status;
  r.body = body.dump();
  metrics_->request(route, status);
  reply(std::move(r));
}

void Service::reply_error(Reply& reply, int status, const char* code, const std::string& message,
                          const std::string& path, const std::string& route,
                          const std::string& session) {
  // Server faults are errors; a client's mistakes only interest whoever debugs the client.
  if (status >= 500 || log::enabled(log::Level::debug)) {
    json f = {{"route", route}, {"status", status}, {"code", code}, {"error", message}};
    if (!session.empty()) f["session"] = session;
    log::write(status >= 500 ? log::Level::error : log::Level::debug,
               status >= 500 ? "request failed" : "request rejected", f);
  }
  reply_json(reply, status,
             {{"error",
               {{"code", code},
                {"message", message},
                {"path", path.empty() ? json(nullptr) : json(path)}}}},
             route);
}

void Service::handle(Request req, Reply reply) {
  std::string label = "unknown";
  // For the log: the session a failed request was about, if any.
  auto session = [&req] {
    const auto parts = split_path(req.path);
    return parts.size() >= 3 && parts[0] == "v1" && parts[1] == "sessions" ? parts[2] : "";
  };
  try {
    route(req, reply, label);
  } catch (const HttpError& e) {
    reply_error(reply, e.status, e.code, e.message, e.path, label, session());
  } catch (const api::ScenarioError& e) {
    reply_error(reply, 422, "invalid", e.message(), e.path(), label, session());
  } catch (const api::StateError& e) {
    reply_error(reply, 409, "conflict", e.what(), "", label, session());
  } catch (const std::exception& e) {
    reply_error(reply, 500, "internal", e.what(), "", label, session());
  }
}

namespace {

json parse_body(const Request& req) {
  std::string ct = req.content_type.substr(0, req.content_type.find(';'));
  while (!ct.empty() && ct.back() == ' ') ct.pop_back();
  std::transform(ct.begin(), ct.end(), ct.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ct != "application/json")
    throw HttpError{415, "unsupported_media_type", "the body must be application/json", ""};
  if (req.body.empty()) throw HttpError{400, "bad_request", "empty body", ""};
  try {
    return json::parse(req.body);
  } catch (const json::exception& e) {
    std::string what = e.what();
    if (auto p = what.find("] "); p != std::string::npos) what = what.substr(p + 2);
    throw HttpError{400, "bad_request", "malformed JSON: " + what, ""};
  }
}

void allow(const Request& req, std::initializer_list<const char*> methods) {
  for (const char* m : methods)
    if (req.method == m) return;
  throw HttpError{405, "method_not_allowed", req.method + " is not allowed here", ""};
}

}  // namespace

void Service::route(Request& req, Reply& reply, std::string& label) {
  const auto parts = split_path(req.path);
  const auto query = parse_query(req.query);
  if (parts.size() == 2 && parts[0] == "v1" && parts[1] == "health") {
    label = "/v1/health";
    allow(req, {"GET"});
    std::size_t n;
    {
      std::shared_lock lock(registry_m_);
      n = sessions_.size();
    }
    return reply_json(reply, 200,
                      {{"status", "ok"}, {"version", TUBEGUARD_VERSION}, {"sessions", n}}, label);
  }
  if (!options_.token.empty() &&
      !constant_time_equal(req.authorization, "Bearer " + options_.token)) {
    label = "unauthorized";
    throw HttpError{401, "unauthorized", "a valid 'Authorization: Bearer' token is required", ""};
  }
  if (req.path == "/metrics") {
    label = "/metrics";
    allow(req, {"GET"});
    std::map<std::string, long> by_state = {
        {"running", 0}, {"paused", 0}, {"finished", 0}, {"failed", 0}};
    {
      std::shared_lock lock(registry_m_);
      for (auto& [id, e] : sessions_) {
        std::lock_guard l(e->snap_m);
        auto st = json::parse(e->snapshot)["state"].get<std::string>();
        ++by_state[st];
      }
    }
    std::ostringstream m;
    m << "# HELP tubeguard_sessions Sessions by state.\n# TYPE tubeguard_sessions gauge\n";
    for (auto& [st, n] : by_state) m << "tubeguard_sessions{state=\"" << st << "\"} " << n << "\n";
    m << "# HELP tubeguard_steps_total Closed-loop steps run.\n# TYPE tubeguard_steps_total "
         "counter\n"
      << "tubeguard_steps_total " << metrics_->steps << "\n"
      << "# HELP tubeguard_alarms_total CUSUM alarms raised.\n# TYPE tubeguard_alarms_total "
         "counter\n"
      << "tubeguard_alarms_total " << metrics_->alarms << "\n"
      << "# HELP tubeguard_missed_steps_total Steps that started more than a period late.\n"
      << "# TYPE tubeguard_missed_steps_total counter\n"
      << "tubeguard_missed_steps_total " << metrics_->missed << "\n";
    {
      std::lock_guard lock(metrics_->m);
      m << "# HELP tubeguard_solve_seconds Time of one NMPC solve.\n"
        << "# TYPE tubeguard_solve_seconds histogram\n";
      for (std::size_t i = 0; i < std::size(kSolveBuckets); ++i)
        m << "tubeguard_solve_seconds_bucket{le=\"" << kSolveBuckets[i] << "\"} "
          << metrics_->buckets[i] << "\n";
      m << "tubeguard_solve_seconds_bucket{le=\"+Inf\"} " << metrics_->solve_count << "\n"
        << "tubeguard_solve_seconds_sum " << metrics_->solve_sum << "\n"
        << "tubeguard_solve_seconds_count " << metrics_->solve_count << "\n"
        << "# HELP tubeguard_http_requests_total HTTP requests by route and status.\n"
        << "# TYPE tubeguard_http_requests_total counter\n";
      for (auto& [key, n] : metrics_->requests)
        m << "tubeguard_http_requests_total{route=\"" << key.first << "\",status=\"" << key.second
          << "\"} " << n << "\n";
    }
    Response r;
    r.content_type = "text/plain; version=0.0.4";
    r.body = m.str();
    metrics_->request(label, 200);
    return reply(std::move(r));
  }
  if (parts.size() < 2 || parts[0] != "v1") {
    throw HttpError{404, "not_found", "no route " + req.path, ""};
  }
  if (parts.size() == 2 && parts[1] == "openapi.yaml") {
    label = "/v1/openapi.yaml";
    allow(req, {"GET"});
    Response r;
    r.content_type = "application/yaml";
    r.body = openapi_yaml();
    metrics_->request(label, 200);
    return reply(std::move(r));
  }
  if (parts.size() == 2 && parts[1] == "runs") {
    label = "/v1/runs";
    allow(req, {"POST"});
    // The stepper replies when the last step is done.
    create(parse_body(req), reply);
    return;
  }
  if (parts[1] != "sessions") throw HttpError{404, "not_found", "no route " + req.path, ""};
  if (parts.size() == 2) {
    label = "/v1/sessions";
    allow(req, {"GET", "POST"});
    if (req.method == "POST") {
      const std::string id = create(parse_body(req));
      auto e = find(id);
      std::lock_guard lock(e->snap_m);
      Response r;
      r.status = 201;
      r.body = e->snapshot;
      r.headers.push_back({"Location", "/v1/sessions/" + id});
      metrics_->request(label, 201);
      return reply(std::move(r));
    }
    std::string body = "{\"sessions\":[";
    {
      std::shared_lock lock(registry_m_);
      bool first = true;
      for (auto& [id, e] : sessions_) {
        std::lock_guard l(e->snap_m);
        body += (first ? "" : ",") + e->snapshot;
        first = false;
      }
    }
    body += "]}";
    Response r;
    r.body = std::move(body);
    metrics_->request(label, 200);
    return reply(std::move(r));
  }
  const std::string& id = parts[2];
  auto e = find(id);
  label = parts.size() == 3 ? "/v1/sessions/{id}" : "/v1/sessions/{id}/" + parts[3];
  if (parts.size() > 4) throw HttpError{404, "not_found", "no route " + req.path, ""};
  if (parts.size() == 4) {
    static const char* known[] = {"commands", "samples", "result", "alarms", "stream", "plot.png"};
    if (std::find_if(std::begin(known), std::end(known),
                     [&](const char* k) { return parts[3] == k; }) == std::end(known)) {
      label = "unknown";
      throw HttpError{404, "not_found", "no route " + req.path, ""};
    }
  }
  if (!e) throw HttpError{404, "not_found", "no session " + id, "id"};

  if (parts.size() == 3) {
    allow(req, {"GET", "DELETE"});
    if (req.method == "DELETE") {
      {
        std::unique_lock lock(registry_m_);
        sessions_.erase(id);
      }
      e->close_streams();
      log::info("session deleted", {{"session", id}});
      post([e] {
        std::lock_guard lock(e->m);
        if (e->run_reply) {
          Response r;
          r.status = 410;
          r.body = R"({"error":{"code":"gone","message":"the run was deleted","path":null}})";
          (*e->run_reply)(std::move(r));
          e->run_reply.reset();
        }
      });
      return reply_json(reply, 200, {{"deleted", id}}, label);
    }
    std::lock_guard lock(e->snap_m);
    Response r;
    r.body = e->snapshot;
    metrics_->request(label, 200);
    return reply(std::move(r));
  }
  const std::string& what = parts[3];
  if (what == "commands") {
    allow(req, {"GET", "POST"});
    if (req.method == "GET") {
      std::lock_guard lock(e->m);
      return reply_json(reply, 200, {{"commands", e->live->commands()}}, label);
    }
    json cmd = parse_body(req);
    // Commands run on the stepper between two steps: the answer's k is where it took effect.
    post([this, e, cmd = std::move(cmd), reply, label]() mutable {
      std::unique_lock lock(e->m);
      try {
        const json answer = e->live->command(cmd);
        const std::string name = cmd.value("cmd", "");
        if (name == "resume" || name == "pace") e->next_due = 0.0;
        e->refresh();
        if (name == "step") {
          // Answered by the stepper once the steps are done (see stepper()).
          e->step_reply = std::move(reply);
          return;
        }
        lock.unlock();
        reply_json(reply, 200, answer, label);
      } catch (const api::ScenarioError& ex) {
        lock.unlock();
        reply_error(reply, 422, "invalid", ex.message(), ex.path(), label, e->live->id());
      } catch (const api::StateError& ex) {
        lock.unlock();
        reply_error(reply, 409, "conflict", ex.what(), "", label, e->live->id());
      } catch (const std::exception& ex) {
        lock.unlock();
        reply_error(reply, 500, "internal", ex.what(), "", label, e->live->id());
      }
    });
    return;
  }
  allow(req, {"GET"});
  if (what == "samples") {
    const long from = query_long(query, "from", 0, 0, 1L << 50);
    const long to = query_long(query, "to", 1L << 50, 0, 1L << 50);
    const long every = query_long(query, "every", 1, 1, 1000000);
    std::string format = "json";
    if (auto it = query.find("format"); it != query.end()) format = it->second;
    if (format != "json" && format != "csv")
      throw HttpError{422, "invalid", "must be json or csv", "format"};
    Response r;
    {
      std::lock_guard lock(e->m);
      if (format == "csv") {
        r.content_type = "text/csv";
        r.body = e->live->samples_csv(from, to, every);
      } else {
        r.body = e->live->samples_json(from, to, every).dump();
      }
    }
    metrics_->request(label, 200);
    return reply(std::move(r));
  }
  if (what == "result") {
    std::lock_guard lock(e->m);
    return reply_json(reply, 200, e->live->result(), label);
  }
  if (what == "alarms") {
    std::lock_guard lock(e->m);
    return reply_json(reply, 200, {{"alarms", e->live->alarms()}}, label);
  }
  if (what == "plot.png") return plot(e, query, reply, label);
  // stream
  const long every = query_long(query, "every", 1, 1, 1000000);
  auto stream = std::make_shared<EventStream>();
  {
    std::lock_guard lock(e->subs_m);
    std::erase_if(e->subs, [](auto& s) { return s.first->closed(); });
    if (e->subs.size() >= options_.max_streams)
      throw HttpError{429, "too_many_streams",
                      "at most " + std::to_string(options_.max_streams) + " streams per session",
                      ""};
  }
  {
    std::lock_guard l(e->snap_m);
    stream->push("event: state\ndata: " + e->snapshot + "\n\n");
  }
  {
    std::lock_guard lock(e->subs_m);
    e->subs.emplace_back(stream, every);
  }
  {
    std::lock_guard lock(e->m);
    const auto st = e->live->state();
    if (st == api::State::finished || st == api::State::failed) stream->close();
  }
  Response r;
  r.stream = stream;
  metrics_->request(label, 200);
  reply(std::move(r));
}

static std::string percent_decode(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    auto hex = [](char c) {
      return c >= '0' && c <= '9'   ? c - '0'
             : c >= 'a' && c <= 'f' ? c - 'a' + 10
             : c >= 'A' && c <= 'F' ? c - 'A' + 10
                                    : -1;
    };
    if (s[i] == '%' && i + 2 < s.size() && hex(s[i + 1]) >= 0 && hex(s[i + 2]) >= 0) {
      out += static_cast<char>(hex(s[i + 1]) * 16 + hex(s[i + 2]));
      i += 2;
    } else {
      out += s[i] == '+' ? ' ' : s[i];
    }
  }
  return out;
}

void Service::plot(const std::shared_ptr<Entry>& e, const std::map<std::string, std::string>& query,
                   Reply& reply, const std::string& label) {
  ReportOptions options;
  for (const auto& [key, value] : query) {
    try {
      set_report_option(options, key, percent_decode(value));
    } catch (const render::RenderError& ex) {
      throw HttpError{422, "invalid", std::string(ex.what()).substr(ex.field().size() + 2),
                      ex.field()};
    }
  }
  if (options.from && options.to && !(*options.from < *options.to))
    throw HttpError{422, "invalid", "the window must have from < to", "from"};
  api::Trace trace;
  {
    std::lock_guard lock(e->m);
    const api::Scenario& sc = e->live->scenario();
    options.title = sc.name.empty() ? e->live->id() : sc.name;
    options.u_bounds = sc.run.controller.u_bounds;
    for (const auto& b : sc.run.controller.y_bounds) options.brim = std::max(*options.brim, b.hi);
    trace = e->live->trace(options.from.value_or(-INFINITY), options.to.value_or(INFINITY));
  }
  if (trace.size() == 0) throw HttpError{409, "no_samples", "the session has no samples yet", ""};
  auto job = [this, trace = std::move(trace), options, reply, label](
                 render::Renderer* renderer, const std::string& error) mutable {
    if (!renderer)
      return reply_error(reply, 503, "unavailable", "cannot render: " + error, "", label);
    try {
      Response r;
      r.content_type = "image/png";
      r.headers.emplace_back("Cache-Control", "no-store");
      r.body = renderer->png(report_figure(trace, options));
      metrics_->request(label, 200);
      reply(std::move(r));
    } catch (const render::RenderError& ex) {
      reply_error(reply, 422, "invalid", std::string(ex.what()).substr(ex.field().size() + 2),
                  ex.field(), label);
    } catch (const std::exception& ex) {
      reply_error(reply, 500, "internal", ex.what(), "", label);
    }
  };
  if (!renderer_.submit(std::move(job)))
    throw HttpError{503, "busy", "too many plots are being drawn; retry shortly", ""};
}

}  // namespace tubeguard::server
