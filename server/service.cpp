#include "server/service.hpp"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <random>
#include <sstream>

#include "api/json_text.hpp"
#include "api/replay.hpp"
#include "api/run.hpp"
#include "server/log.hpp"
#include "server/openapi.hpp"
#include "report/figure.hpp"
#include "server/uri.hpp"
#include "api/version.hpp"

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

// Every body the service writes goes through here: text that is not UTF-8 becomes U+FFFD
// instead of an exception, so no client input can make serialising a reply fail.
std::string text(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

// Client text quoted back in a message: UTF-8 without control characters, and bounded.
std::string echo(std::string_view s, std::size_t max = 1024) { return api::safe_excerpt(s, max); }

// Compares without an early exit, so the time taken says nothing about the token.
bool constant_time_equal(const std::string& a, const std::string& b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < a.size(); ++i)
    diff |= a[i] ^ b[i % std::max<std::size_t>(b.size(), 1)];
  return diff == 0 && !b.empty();
}

struct HttpError {
  int status;
  const char* code;
  std::string message;
  std::string path;
  std::vector<std::pair<std::string, std::string>> headers = {};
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
  return std::string("event: ") + event + "\ndata: " + text(data) + "\n\n";
}

constexpr double kSolveBuckets[] = {0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.5};

// At most this many "request failed" lines a second: a client that finds a fault cannot flood
// the journal with it.
class ErrorLogLimiter {
 public:
  bool allow(long& suppressed) {
    std::lock_guard lock(m_);
    const double now = now_s();
    if (now - window_ >= 1.0) {
      window_ = now;
      count_ = 0;
    }
    if (++count_ > kPerSecond) {
      ++suppressed_;
      return false;
    }
    suppressed = suppressed_;
    suppressed_ = 0;
    return true;
  }

 private:
  static constexpr int kPerSecond = 10;
  std::mutex m_;
  double window_ = 0.0;
  int count_ = 0;
  long suppressed_ = 0;
};

ErrorLogLimiter& error_log_limiter() {
  static ErrorLogLimiter limiter;
  return limiter;
}

}  // namespace

struct Service::Metrics {
  std::atomic<long> steps{0}, alarms{0}, missed{0};
  std::mutex m;
  long solve_count = 0;
  double solve_sum = 0.0;
  long buckets[std::size(kSolveBuckets)] = {};
  // Keyed by route pattern (from the table, or "unknown") and status: a bounded set.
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
  bool kept = false;                // in the state database
  bool end_kept = false;            // its end too
  long kept_k = 0;                  // the step reached, as last stored
  // A session that had ended before the server restarted comes back as it was shown then,
  // without being run again: `live` is null, `snapshot` is its description, and its samples
  // are not kept.
  struct Ended {
    json result, log;
  };
  std::unique_ptr<Ended> ended;

  void refresh() {
    if (!live) return;
    std::string s = text(live->describe());
    std::lock_guard lock(snap_m);
    snapshot = std::move(s);
  }
  bool finished() {
    std::lock_guard lock(snap_m);
    return snapshot.find("\"state\":\"finished\"") != std::string::npos;
  }
  void publish(const char* event, const json& data) {
    std::lock_guard lock(subs_m);
    std::erase_if(subs, [](auto& s) { return s.first->closed(); });
    if (subs.empty()) return;
    const bool sample = std::string_view(event) == "sample";
    const long k = sample ? data["k"].get<long>() : 0;
    std::string event_text;
    for (auto& [stream, every] : subs) {
      if (sample && k % every != 0) continue;
      if (event_text.empty()) event_text = sse(event, data);
      stream->push(event_text);
    }
  }
  void close_streams() {
    std::lock_guard lock(subs_m);
    for (auto& s : subs) s.first->close();
    subs.clear();
  }
};

// ---- Construction, the stepper --------------------------------------------------------------

Service::Service(ServiceOptions options)
    : options_(std::move(options)), metrics_(std::make_unique<Metrics>()) {
  if (!options_.state_dir.empty()) {
    try {
      store_ = StateStore::open(options_.state_dir);
    } catch (const UnusableStore& e) {
      // Started afresh rather than refused: a detector that stays down until someone looks is
      // worse than one that lost its sessions, and nothing is lost, only set aside.
      const auto aside = StateStore::move_aside(options_.state_dir);
      log::error("state database unusable, moved aside; starting with no sessions",
                 {{"error", e.what()}, {"moved_to", aside.string()}});
      store_ = StateStore::open(options_.state_dir);
    }
    recover();  // before the stepper starts: the replays are the only engine work
  }
  thread_ = std::thread([this] { stepper(); });
}

Service::~Service() { shutdown(); }

void Service::shutdown() {
  {
    std::lock_guard lock(tasks_m_);
    if (stopping_ && !thread_.joinable()) return;
    stopping_ = true;
  }
  interrupt_ = true;
  tasks_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  renderer_.stop();
  std::vector<std::shared_ptr<Entry>> all;
  {
    std::shared_lock lock(registry_m_);
    for (auto& [id, e] : sessions_) {
      e->close_streams();
      all.push_back(e);
    }
  }
  keep_progress(all);  // a clean stop resumes exactly where it was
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

void Service::answer_run(Entry& e) {
  api::LiveSession& live = *e.live;
  Response r;
  json body = live.result();
  body["session"] = live.id();
  body["links"] = {{"session", "/v1/sessions/" + live.id()},
                   {"samples", "/v1/sessions/" + live.id() + "/samples?format=csv"}};
  if (live.state() == api::State::failed) body["failure"] = live.describe().value("failure", "");
  r.body = text(body);
  r.status = live.state() == api::State::finished ? 200 : 500;
  metrics_->request("/v1/runs", r.status);
  (*e.run_reply)(std::move(r));
  e.run_reply.reset();
}

void Service::stepper() {
  std::vector<std::shared_ptr<Entry>> entries;
  const auto stopping = [this] {
    std::lock_guard lock(tasks_m_);
    return stopping_;
  };
  for (;;) {
    std::deque<Task> tasks;
    {
      std::lock_guard lock(tasks_m_);
      tasks.swap(tasks_);
      if (tasks.empty() && stopping_) break;
    }
    // The round's commands go to the state database in one transaction: one disk sync for
    // all of them, and each is answered once it is committed.
    std::unique_lock<std::recursive_mutex> batch;
    if (store_ && !tasks.empty()) {
      batch = std::unique_lock(store_m_);
      try {
        store_->begin();
      } catch (const StoreError& ex) {
        log::error("cannot begin storing commands", {{"error", ex.what()}});
      }
    }
    for (auto& t : tasks) {
      // A task answers its own client; whatever escapes it must not end the stepper, which
      // every session shares.
      try {
        t();
      } catch (const std::exception& ex) {
        log::error("stepper task failed", {{"error", ex.what()}});
      } catch (...) {
        log::error("stepper task failed", {{"error", "unknown exception"}});
      }
    }
    if (batch) {
      std::string failure;
      try {
        if (store_->in_transaction()) store_->commit();
      } catch (const StoreError& ex) {
        failure = ex.what();
      }
      batch.unlock();
      for (auto& u : uncommitted_) {
        try {
          failure.empty() ? u.answer() : u.refuse(failure);
        } catch (const std::exception& ex) {
          log::error("cannot answer a command", {{"error", ex.what()}});
        }
      }
      uncommitted_.clear();
    }
    if (stopping()) break;

    double now = now_s();
    double wake = now + 0.25;
    {
      std::shared_lock lock(registry_m_);
      entries.clear();
      for (auto& [id, e] : sessions_) entries.push_back(e);
    }
    bool interrupted = false;
    for (auto& ep : entries) {
      if (interrupted || stopping()) break;
      Entry& e = *ep;
      if (!e.live) continue;  // ended before a restart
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
      } catch (const engine::Interrupted&) {
        interrupted = true;  // shutting down: the step is abandoned, not failed
        break;
      } catch (const std::exception& ex) {
        live.fail(ex.what());
      } catch (...) {
        live.fail("unknown error while stepping");
      }
      try {
        e.refresh();
        if (e.step_reply && live.pending_steps() == 0) {
          Response r;
          r.body = text(live.step_answer());
          metrics_->request("/v1/sessions/{id}/commands", 200);
          (*e.step_reply)(std::move(r));
          e.step_reply.reset();
        }
        if (live.state() == api::State::finished || live.state() == api::State::failed) {
          keep_end(e);  // before a run's answer: a result given out is a result kept
          if (e.run_reply) answer_run(e);
          e.close_streams();  // the final state event went out: nothing more will come
        }
      } catch (const std::exception& ex) {
        log::error("cannot publish a step", {{"session", live.id()}, {"error", ex.what()}});
        live.fail(std::string("cannot publish a step: ") + ex.what());
      }
      now = now_s();
    }
    if (interrupted) break;
    // The steps reached, once a second: a restart replays to there (and any command fixes
    // its own step), so this only spares a session re-running its last second.
    if (store_ && now_s() - progress_kept_ >= 1.0) {
      keep_progress(entries);
      progress_kept_ = now_s();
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

std::shared_ptr<Service::Entry> Service::make_entry(const std::string& id, const json& doc,
                                                    bool run) {
  api::ParseOptions po;
  po.require_duration = run;
  po.allow_pace = !run;
  po.max_horizon = options_.max_horizon;
  if (run) po.max_work = options_.max_run_work;
  api::Scenario scenario = api::parse_scenario(doc, po);
  if (run) scenario.pace = {api::Pace::max, 0.0};
  auto e = std::make_shared<Entry>();
  api::LiveOptions lo;
  // A run keeps its samples (up to a bound), so that they can be fetched afterwards.
  lo.max_samples = run ? std::clamp<std::size_t>(scenario.steps, 1, options_.max_run_samples)
                       : options_.max_samples;
  lo.solver_max_seconds = options_.solve_time_limit;
  lo.solver_max_iter = options_.solve_iteration_limit;
  e->live = std::make_unique<api::LiveSession>(id, std::move(scenario), now_ms, lo);
  e->live->set_interrupt(&interrupt_);
  e->run = run;
  return e;
}

void Service::watch(Entry& e) {
  Entry* raw = &e;
  e.live->on_event = [raw](const char* event, const json& data) {
    raw->publish(event, data);
    log_event(*raw, event, data);
  };
  e.refresh();
}

std::string Service::create(const json& doc, std::optional<Reply> run_reply, bool keep) {
  const bool run = run_reply.has_value();
  const std::string id = new_id();
  auto e = make_entry(id, doc, run);
  watch(*e);
  e->run_reply = std::move(run_reply);
  std::unique_lock lock(registry_m_);
  // Finished runs make room for new sessions, oldest first.
  for (auto it = runs_.begin(); sessions_.size() >= options_.max_sessions && it != runs_.end();) {
    auto s = sessions_.find(*it);
    const bool done = s == sessions_.end() || s->second->finished();
    if (done) {
      if (s != sessions_.end()) {
        if (s->second->kept && !forget(*it)) break;  // it would come back: keep it
        sessions_.erase(s);
      }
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
  if (store_ && keep) {
    // Stored before anyone can see it: its commands are stored after it, and its creation is
    // answered only once it would come back after a crash.
    const double created =
        std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    try {
      std::lock_guard l(store_m_);
      store_->put_session(id, e->live->scenario().name, text(doc),
                          text(api::pace_json(e->live->pace())), created, run);
    } catch (const StoreError& ex) {
      log::error("cannot store a session", {{"session", id}, {"error", ex.what()}});
      throw HttpError{503, "unavailable", "the session could not be stored", ""};
    }
    e->kept = true;
  }
  log::info(run ? "run started" : "session created", fields);
  sessions_[id] = e;
  if (run) runs_.push_back(id);
  lock.unlock();
  post([] {});  // wake the stepper
  return id;
}

// ---- The state database ---------------------------------------------------------------------

void Service::keep_command(Entry& e, long seq, long k, const json& cmd) {
  std::lock_guard l(store_m_);
  store_->append_command(e.live->id(), seq, k, text(cmd));
}

void Service::keep_end(Entry& e) {
  if (!e.kept || e.end_kept || !e.live) return;
  e.end_kept = true;
  const api::LiveSession& live = *e.live;
  try {
    std::lock_guard l(store_m_);
    store_->put_result(live.id(), api::state_name(live.state()), live.k(), text(live.result()),
                       text(live.describe()), text(live.commands()));
  } catch (const StoreError& ex) {
    // It is still replayed after a restart, from its document and commands, to the same end.
    log::error("cannot store the end of a session", {{"session", live.id()}, {"error", ex.what()}});
  }
}

void Service::keep_progress(const std::vector<std::shared_ptr<Entry>>& entries) {
  if (!store_) return;
  std::vector<std::pair<std::string, long>> moved;
  for (const auto& e : entries) {
    if (!e->kept || e->end_kept || !e->live) continue;
    std::lock_guard lock(e->m);
    if (e->live->k() == e->kept_k) continue;
    e->kept_k = e->live->k();
    moved.emplace_back(e->live->id(), e->kept_k);
  }
  if (moved.empty()) return;
  std::lock_guard l(store_m_);
  try {
    store_->begin();  // one transaction, one disk sync, for every session
    for (const auto& [id, k] : moved) store_->set_progress(id, k);
    store_->commit();
  } catch (const StoreError& ex) {
    store_->rollback();
    log::error("cannot store the steps reached", {{"error", ex.what()}});
  }
}

bool Service::forget(const std::string& id) {
  try {
    std::lock_guard l(store_m_);
    store_->delete_session(id);
    return true;
  } catch (const StoreError& ex) {
    log::error("cannot delete a stored session", {{"session", id}, {"error", ex.what()}});
    return false;
  }
}

void Service::recover() {
  const double t0 = now_s();
  double told = t0;
  std::vector<StoredSession> stored = store_->load();
  long running = 0, ended = 0, dropped = 0, lost = 0, steps = 0, commands = 0;
  for (StoredSession& s : stored) {
    if (s.run && s.state == "running") {
      // Its client's request ended with the old process: no one waits for this result.
      if (forget(s.id)) log::info("unfinished run dropped", {{"session", s.id}});
      ++dropped;
      continue;
    }
    std::shared_ptr<Entry> e;
    try {
      if (s.state != "running") {
        e = std::make_shared<Entry>();
        e->run = s.run;
        e->ended =
            std::make_unique<Entry::Ended>(Entry::Ended{json::parse(s.result), json::parse(s.log)});
        json d = json::parse(s.description);
        if (d.contains("samples") && d["samples"].is_object()) {
          d["samples"]["dropped"] =
              d["samples"].value("dropped", 0L) + d["samples"].value("retained", 0L);  // not kept
          d["samples"]["retained"] = 0;
        }
        e->snapshot = text(d);
        e->end_kept = true;
        ++ended;
      } else {
        e = make_entry(s.id, json::parse(s.document), false);
        std::vector<api::LoggedCommand> log;
        log.reserve(s.commands.size());
        for (const StoredCommand& c : s.commands)
          log.push_back({c.seq, c.k, json::parse(c.command)});
        try {
          const api::ReplayStats r = api::replay(*e->live, log, s.progress, [&](long k) {
            if (!options_.on_recovering || now_s() - told < 5.0) return;
            told = now_s();
            options_.on_recovering("replaying session " + s.id + ": step " + std::to_string(k) +
                                   " of " + std::to_string(s.progress));
          });
          steps += r.steps;
          commands += r.commands;
          // A step command answered before the crash said where its steps ended, and the
          // progress stored may lag it: its steps, all determined, are run now.
          while (e->live->pending_steps() > 0 && e->live->run_pending_step()) ++steps;
        } catch (const api::ReplayError& ex) {
          // Shown as failed where it stopped, so that it can be looked at and deleted.
          log::error("session not replayed", {{"session", s.id}, {"error", ex.what()}});
          e->live->fail(std::string("cannot be recovered after a restart: ") + ex.what());
        }
        e->kept_k = s.progress;
        watch(*e);
        const auto st = e->live->state();
        if (st == api::State::finished || st == api::State::failed) {
          e->kept = true;
          keep_end(*e);
          ++ended;
        } else {
          ++running;
        }
      }
      e->kept = true;
    } catch (const std::exception& ex) {
      // Left in the database: a later version may read it again.
      log::error("session not recovered", {{"session", s.id}, {"error", ex.what()}});
      ++lost;
      continue;
    }
    sessions_[s.id] = e;
    if (e->run) runs_.push_back(s.id);
  }
  log::info("sessions recovered", {{"state_db", store_->path().string()},
                                   {"sessions", running + ended},
                                   {"running", running},
                                   {"ended", ended},
                                   {"runs_dropped", dropped},
                                   {"not_recovered", lost},
                                   {"replayed_steps", steps},
                                   {"replayed_commands", commands},
                                   {"replay_ms", std::round((now_s() - t0) * 1000.0)}});
}

// ---- Replies --------------------------------------------------------------------------------

void Service::reply_json(const Reply& reply, int status, const json& body,
                         const std::string& route) {
  Response r;
  r.status = status;
  r.body = text(body);
  metrics_->request(route, status);
  reply(std::move(r));
}

void Service::reply_error(const Reply& reply, int status, const char* code,
                          const std::string& message, const std::string& path,
                          const std::string& route, const std::string& session) {
  // Server faults are errors; a client's mistakes only interest whoever debugs the client.
  long suppressed = 0;
  if ((status >= 500 && error_log_limiter().allow(suppressed)) ||
      (status < 500 && log::enabled(log::Level::debug))) {
    json f = {{"route", route}, {"status", status}, {"code", code}, {"error", message}};
    if (!session.empty()) f["session"] = session;
    if (suppressed > 0) f["suppressed"] = suppressed;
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

// ---- The route table ------------------------------------------------------------------------

struct Service::Call {
  Request& req;
  Reply reply;
  std::vector<std::string> parts{};
  std::map<std::string, std::string> query{};
  std::string label = "unknown";   // the route's pattern once matched: the metric label
  std::shared_ptr<Entry> entry{};  // for /v1/sessions/{id}/...
  std::string session{};           // the id named in the path, for the log
  bool head = false;               // answered as GET without a body (the connection drops it)
};

namespace {

HttpError not_kept() {
  return {410, "gone",
          "the samples of a session that ended before the server restarted are not kept (its "
          "result, alarms and commands are)",
          ""};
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

}  // namespace

struct Service::Routes {
  using Handler = void (*)(Service&, Call&);
  struct Row {
    const char* method;
    const char* pattern;  // segments; {id} is a session id
    Handler handler;
    bool open;                                // answered without the token (health checks)
    std::initializer_list<const char*> keys;  // query parameters taken
    bool any_keys;                            // the handler checks the query itself
  };

  static bool matches(const char* pattern, const std::vector<std::string>& parts) {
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

  static void health(Service& s, Call& c) {
    std::size_t n;
    {
      std::shared_lock lock(s.registry_m_);
      n = s.sessions_.size();
    }
    s.reply_json(c.reply, 200, {{"status", "ok"}, {"version", TUBEGUARD_VERSION}, {"sessions", n}},
                 c.label);
  }

  static void metrics(Service& s, Call& c) {
    std::map<std::string, long> by_state = {
        {"running", 0}, {"paused", 0}, {"finished", 0}, {"failed", 0}};
    {
      std::shared_lock lock(s.registry_m_);
      for (auto& [id, e] : s.sessions_) {
        std::lock_guard l(e->snap_m);
        const json snap = json::parse(e->snapshot, nullptr, false);
        if (snap.is_object()) ++by_state[snap.value("state", "failed")];
      }
    }
    Metrics& mt = *s.metrics_;
    std::ostringstream m;
    m << "# HELP tubeguard_sessions Sessions by state.\n# TYPE tubeguard_sessions gauge\n";
    for (auto& [st, n] : by_state) m << "tubeguard_sessions{state=\"" << st << "\"} " << n << "\n";
    m << "# HELP tubeguard_steps_total Closed-loop steps run.\n# TYPE tubeguard_steps_total "
         "counter\n"
      << "tubeguard_steps_total " << mt.steps << "\n"
      << "# HELP tubeguard_alarms_total CUSUM alarms raised.\n# TYPE tubeguard_alarms_total "
         "counter\n"
      << "tubeguard_alarms_total " << mt.alarms << "\n"
      << "# HELP tubeguard_missed_steps_total Steps that started more than a period late.\n"
      << "# TYPE tubeguard_missed_steps_total counter\n"
      << "tubeguard_missed_steps_total " << mt.missed << "\n"
      << "# HELP tubeguard_streams Open Server-Sent Event streams.\n"
      << "# TYPE tubeguard_streams gauge\n"
      << "tubeguard_streams " << s.streams_->load() << "\n";
    {
      std::lock_guard lock(mt.m);
      m << "# HELP tubeguard_solve_seconds Time of one NMPC solve.\n"
        << "# TYPE tubeguard_solve_seconds histogram\n";
      for (std::size_t i = 0; i < std::size(kSolveBuckets); ++i)
        m << "tubeguard_solve_seconds_bucket{le=\"" << kSolveBuckets[i] << "\"} " << mt.buckets[i]
          << "\n";
      m << "tubeguard_solve_seconds_bucket{le=\"+Inf\"} " << mt.solve_count << "\n"
        << "tubeguard_solve_seconds_sum " << mt.solve_sum << "\n"
        << "tubeguard_solve_seconds_count " << mt.solve_count << "\n"
        << "# HELP tubeguard_http_requests_total HTTP requests by route and status.\n"
        << "# TYPE tubeguard_http_requests_total counter\n";
      // Labels are route patterns from the table: no client text reaches them.
      for (auto& [key, n] : mt.requests)
        m << "tubeguard_http_requests_total{route=\"" << key.first << "\",status=\"" << key.second
          << "\"} " << n << "\n";
    }
    Response r;
    r.content_type = "text/plain; version=0.0.4";
    r.body = m.str();
    s.metrics_->request(c.label, 200);
    c.reply(std::move(r));
  }

  static void openapi(Service& s, Call& c) {
    Response r;
    r.content_type = "application/yaml";
    r.body = openapi_yaml();
    s.metrics_->request(c.label, 200);
    c.reply(std::move(r));
  }

  static void create_run(Service& s, Call& c) {
    s.create(parse_body(c.req), c.reply);  // the stepper answers when the last step is done
  }

  static void list_sessions(Service& s, Call& c) {
    std::string body = "{\"sessions\":[";
    {
      std::shared_lock lock(s.registry_m_);
      bool first = true;
      for (auto& [id, e] : s.sessions_) {
        std::lock_guard l(e->snap_m);
        body += (first ? "" : ",") + e->snapshot;
        first = false;
      }
    }
    body += "]}";
    Response r;
    r.body = std::move(body);
    s.metrics_->request(c.label, 200);
    c.reply(std::move(r));
  }

  static void create_session(Service& s, Call& c) {
    const std::string id = s.create(parse_body(c.req));
    auto e = s.find(id);
    Response r;
    r.status = 201;
    if (e) {
      std::lock_guard lock(e->snap_m);
      r.body = e->snapshot;
    } else {
      r.body = text({{"id", id}});  // already deleted by another client
    }
    r.headers.push_back({"Location", "/v1/sessions/" + id});
    s.metrics_->request(c.label, 201);
    c.reply(std::move(r));
  }

  static void get_session(Service& s, Call& c) {
    Response r;
    {
      std::lock_guard lock(c.entry->snap_m);
      r.body = c.entry->snapshot;
    }
    s.metrics_->request(c.label, 200);
    c.reply(std::move(r));
  }

  static void delete_session(Service& s, Call& c) {
    auto e = c.entry;
    const std::string id = c.session;
    // Out of the store first: a deletion answered must not be undone by a restart.
    if (e->kept && !s.forget(id))
      throw HttpError{503, "unavailable", "the session could not be deleted from the state", ""};
    {
      std::unique_lock lock(s.registry_m_);
      s.sessions_.erase(id);
    }
    e->close_streams();
    log::info("session deleted", {{"session", id}});
    s.post([e] {
      std::lock_guard lock(e->m);
      if (e->run_reply) {
        Response r;
        r.status = 410;
        r.body = R"({"error":{"code":"gone","message":"the run was deleted","path":null}})";
        (*e->run_reply)(std::move(r));
        e->run_reply.reset();
      }
    });
    s.reply_json(c.reply, 200, {{"deleted", id}}, c.label);
  }

  static void list_commands(Service& s, Call& c) {
    std::string body;
    {
      std::lock_guard lock(c.entry->m);
      body = text({{"commands", c.entry->live ? c.entry->live->commands() : c.entry->ended->log}});
    }
    Response r;
    r.body = std::move(body);
    s.metrics_->request(c.label, 200);
    c.reply(std::move(r));
  }

  static void command(Service& s, Call& c) {
    json cmd = parse_body(c.req);
    // Commands run on the stepper between two steps: the answer's k is where it took effect.
    s.post([&s, e = c.entry, cmd = std::move(cmd), reply = c.reply, label = c.label]() mutable {
      std::unique_lock lock(e->m);
      if (!e->live) {
        const json d = json::parse(e->snapshot, nullptr, false);
        return s.reply_error(
            reply, 409, "conflict",
            "session is " + (d.is_object() ? d.value("state", "") : "") + "; it takes no commands",
            "", label, d.is_object() ? d.value("id", "") : "");
      }
      const std::string& id = e->live->id();
      try {
        const long k = e->live->k();
        const json answer = e->live->command(cmd);
        if (e->kept) {
          try {
            s.keep_command(*e, answer["seq"].get<long>(), k, cmd);
          } catch (const StoreError& ex) {
            log::error("cannot store a command", {{"session", id}, {"error", ex.what()}});
            // The session now differs from what a restart would replay: it stops here.
            e->live->fail(std::string("a command could not be stored: ") + ex.what());
            e->refresh();
            s.keep_end(*e);
            lock.unlock();
            return s.reply_error(reply, 503, "unavailable",
                                 "the command could not be stored; the session has stopped", "",
                                 label, id);
          }
        }
        const std::string name = cmd.value("cmd", "");
        if (name == "resume" || name == "pace") e->next_due = 0.0;
        e->refresh();
        if (e->kept) {
          // Answered when the round's transaction commits; if it does not, the session no
          // longer matches what a restart would replay, so it stops.
          s.uncommitted_.push_back(
              {[&s, reply, answer, label, step = name == "step"] {
                 if (!step) s.reply_json(reply, 200, answer, label);
               },
               [&s, e, reply, label](const std::string& why) {
                 std::unique_lock l(e->m);
                 log::error("cannot store a command", {{"session", e->live->id()}, {"error", why}});
                 e->live->fail("a command could not be stored: " + why);
                 e->refresh();
                 e->step_reply.reset();
                 s.keep_end(*e);
                 l.unlock();
                 s.reply_error(reply, 503, "unavailable",
                               "the command could not be stored; the session has stopped", "",
                               label, e->live->id());
               }});
        }
        if (name == "step") {
          // Answered by the stepper once the steps are done (see stepper()).
          e->step_reply = std::move(reply);
          return;
        }
        if (e->kept) return;
        lock.unlock();
        s.reply_json(reply, 200, answer, label);
      } catch (const api::ScenarioError& ex) {
        lock.unlock();
        s.reply_error(reply, 422, "invalid", ex.message(), ex.path(), label, id);
      } catch (const api::LimitError& ex) {
        lock.unlock();
        s.reply_error(reply, 409, "limit", ex.what(), ex.path(), label, id);
      } catch (const api::StateError& ex) {
        lock.unlock();
        s.reply_error(reply, 409, "conflict", ex.what(), "", label, id);
      } catch (const std::exception& ex) {
        lock.unlock();
        s.reply_error(reply, 500, "internal", ex.what(), "", label, id);
      } catch (...) {
        lock.unlock();
        s.reply_error(reply, 500, "internal", "unknown error", "", label, id);
      }
    });
  }

  static void samples(Service& s, Call& c) {
    const long from = query_long(c.query, "from", 0, 0, 1L << 50);
    const long to = query_long(c.query, "to", 1L << 50, 0, 1L << 50);
    const long every = query_long(c.query, "every", 1, 1, 1000000);
    std::string format = "json";
    if (auto it = c.query.find("format"); it != c.query.end()) format = it->second;
    if (format != "json" && format != "csv")
      throw HttpError{422, "invalid", "must be json or csv", "format"};
    if (!c.entry->live) throw not_kept();
    Response r;
    {
      std::lock_guard lock(c.entry->m);
      if (format == "csv") {
        r.content_type = "text/csv";
        r.body = c.entry->live->samples_csv(from, to, every);
      } else {
        r.body = c.entry->live->samples_json_text(from, to, every);
      }
    }
    s.metrics_->request(c.label, 200);
    c.reply(std::move(r));
  }

  static void result(Service& s, Call& c) {
    json body;
    {
      std::lock_guard lock(c.entry->m);
      body = c.entry->live ? c.entry->live->result() : c.entry->ended->result;
    }
    s.reply_json(c.reply, 200, body, c.label);
  }

  static void alarms(Service& s, Call& c) {
    json body;
    {
      std::lock_guard lock(c.entry->m);
      body = {{"alarms", c.entry->live ? c.entry->live->alarms()
                                       : c.entry->ended->result.value("alarms", json::array())}};
    }
    s.reply_json(c.reply, 200, body, c.label);
  }

  static void stream(Service& s, Call& c) {
    const long every = query_long(c.query, "every", 1, 1, 1000000);
    Entry& e = *c.entry;
    if (c.head) {  // the headers a GET would have; no stream is opened
      Response r;
      r.content_type = "text/event-stream";
      s.metrics_->request(c.label, 200);
      return c.reply(std::move(r));
    }
    auto stream = std::make_shared<EventStream>(s.options_.stream_buffer);
    {
      std::lock_guard lock(e.subs_m);
      std::erase_if(e.subs, [](auto& x) { return x.first->closed(); });
      if (e.subs.size() >= s.options_.max_streams)
        throw HttpError{
            429, "too_many_streams",
            "at most " + std::to_string(s.options_.max_streams) + " streams per session", ""};
      if (s.streams_->load() >= s.options_.max_streams_total)
        throw HttpError{
            429, "too_many_streams",
            "at most " + std::to_string(s.options_.max_streams_total) + " streams in all", ""};
      // Counted while open: the stream's end gives its place back.
      ++*s.streams_;
      stream->on_close([counter = s.streams_] { --*counter; });
      {
        std::lock_guard l(e.snap_m);
        stream->push("event: state\ndata: " + e.snapshot + "\n\n");
      }
      e.subs.emplace_back(stream, every);
    }
    {
      std::lock_guard lock(e.m);
      const auto st = e.live ? e.live->state() : api::State::finished;
      if (st == api::State::finished || st == api::State::failed) stream->close();
    }
    Response r;
    r.stream = stream;
    s.metrics_->request(c.label, 200);
    c.reply(std::move(r));
  }

  static void plot(Service& s, Call& c) {
    report::ReportOptions options;
    for (const auto& [key, value] : c.query) {
      try {
        report::set_report_option(options, key, value);
      } catch (const render::RenderError& ex) {
        throw HttpError{422, "invalid", std::string(ex.what()).substr(ex.field().size() + 2),
                        ex.field()};
      }
    }
    if (options.from && options.to && !(*options.from < *options.to))
      throw HttpError{422, "invalid", "the window must have from < to", "from"};
    if (!c.entry->live) throw not_kept();
    api::Trace trace;
    {
      std::lock_guard lock(c.entry->m);
      const api::LiveSession& live = *c.entry->live;
      const api::Scenario& sc = live.scenario();
      options.title = sc.name.empty() ? live.id() : sc.name;
      options.u_bounds = sc.run.controller.u_bounds;
      for (const auto& b : sc.run.controller.y_bounds) options.brim = std::max(*options.brim, b.hi);
      trace = live.trace(options.from.value_or(-INFINITY), options.to.value_or(INFINITY));
    }
    if (trace.size() == 0) throw HttpError{409, "no_samples", "the session has no samples yet", ""};
    auto job = [&s, trace = std::move(trace), options, reply = c.reply, label = c.label](
                   render::Renderer* renderer, const std::string& error) mutable {
      if (!renderer)
        return s.reply_error(reply, 503, "unavailable", "cannot render: " + error, "", label);
      try {
        Response r;
        r.content_type = "image/png";
        r.headers.emplace_back("Cache-Control", "no-store");
        r.body = renderer->png(report::report_figure(trace, options));
        s.metrics_->request(label, 200);
        reply(std::move(r));
      } catch (const render::RenderError& ex) {
        s.reply_error(reply, 422, "invalid", std::string(ex.what()).substr(ex.field().size() + 2),
                      ex.field(), label);
      } catch (const std::exception& ex) {
        s.reply_error(reply, 500, "internal", ex.what(), "", label);
      }
    };
    if (!s.renderer_.submit(std::move(job)))
      throw HttpError{503, "busy", "too many plots are being drawn; retry shortly", ""};
  }

  // One row per operation of api/openapi.yaml; 404, 405 and Allow, the token check and the
  // metric labels all come from here.
  static const Row* table(std::size_t& n) {
    static const Row rows[] = {
        {"GET", "/v1/health", health, true, {}, false},
        {"GET", "/metrics", metrics, false, {}, false},
        {"GET", "/v1/openapi.yaml", openapi, false, {}, false},
        {"POST", "/v1/runs", create_run, false, {}, false},
        {"GET", "/v1/sessions", list_sessions, false, {}, false},
        {"POST", "/v1/sessions", create_session, false, {}, false},
        {"GET", "/v1/sessions/{id}", get_session, false, {}, false},
        {"DELETE", "/v1/sessions/{id}", delete_session, false, {}, false},
        {"GET", "/v1/sessions/{id}/commands", list_commands, false, {}, false},
        {"POST", "/v1/sessions/{id}/commands", command, false, {}, false},
        {"GET",
         "/v1/sessions/{id}/samples",
         samples,
         false,
         {"from", "to", "every", "format"},
         false},
        {"GET", "/v1/sessions/{id}/result", result, false, {}, false},
        {"GET", "/v1/sessions/{id}/alarms", alarms, false, {}, false},
        {"GET", "/v1/sessions/{id}/stream", stream, false, {"every"}, false},
        {"GET", "/v1/sessions/{id}/plot.png", plot, false, {}, true},
    };
    n = std::size(rows);
    return rows;
  }
};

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

}  // namespace

void Service::handle(Request req, Reply reply) {
  // The last line of defence: whatever a handler throws becomes one 500 with a JSON body on a
  // connection that is then closed, and a reply is sent exactly once.
  auto state = std::make_shared<ReplyOnce>();
  state->reply = std::move(reply);
  Reply once = [state](Response r) {
    if (!state->sent.exchange(true)) state->reply(std::move(r));
  };
  const auto sent = [state] { return state->sent.load(); };
  Call call{req, once};
  const auto fail = [&](int status, const char* code, const std::string& message,
                        const std::string& path,
                        std::vector<std::pair<std::string, std::string>> headers = {}) {
    if (sent()) return;
    Reply with_headers =
        [once, headers, close = status >= 500 && std::string_view(code) == "internal"](Response r) {
          for (auto& h : headers) r.headers.push_back(h);
          r.close = close;
          once(std::move(r));
        };
    reply_error(with_headers, status, code, echo(message), path.empty() ? "" : echo(path),
                call.label, call.session);
  };
  try {
    route(call);
  } catch (const HttpError& e) {
    fail(e.status, e.code, e.message, e.path, e.headers);
  } catch (const api::ScenarioError& e) {
    fail(422, "invalid", e.message(), e.path());
  } catch (const api::LimitError& e) {
    fail(409, "limit", e.what(), e.path());
  } catch (const api::StateError& e) {
    fail(409, "conflict", e.what(), "");
  } catch (const std::exception& e) {
    fail(500, "internal", e.what(), "");
  } catch (...) {
    fail(500, "internal", "unknown error", "");
  }
}

void Service::route(Call& c) {
  Request& req = c.req;
  auto parts = split_path(req.path);
  if (!parts) throw HttpError{400, "bad_request", "the path is not percent-encoded UTF-8", ""};
  c.parts = std::move(*parts);
  c.head = req.method == "HEAD";
  const std::string method = c.head ? "GET" : req.method;

  std::size_t n = 0;
  const Routes::Row* rows = Routes::table(n);
  const Routes::Row* row = nullptr;
  std::string allow;
  for (std::size_t i = 0; i < n; ++i) {
    if (!Routes::matches(rows[i].pattern, c.parts)) continue;
    c.label = rows[i].pattern;
    allow += (allow.empty() ? "" : ", ") + std::string(rows[i].method);
    if (std::string_view(rows[i].method) == "GET") allow += ", HEAD";
    if (method == rows[i].method) row = &rows[i];
  }
  if (c.parts.size() >= 3 && c.parts[0] == "v1" && c.parts[1] == "sessions") c.session = c.parts[2];
  if ((!row || !row->open) && !options_.token.empty() &&
      !constant_time_equal(req.authorization, "Bearer " + options_.token)) {
    c.label = "unauthorized";
    throw HttpError{401,
                    "unauthorized",
                    "a valid 'Authorization: Bearer' token is required",
                    "",
                    {{"WWW-Authenticate", "Bearer realm=\"tubeguard\""}}};
  }
  if (allow.empty()) throw HttpError{404, "not_found", "no route " + echo(req.path, 120), ""};
  if (!row)
    throw HttpError{
        405, "method_not_allowed", req.method + " is not allowed here", "", {{"Allow", allow}}};

  std::optional<QueryError> qerr;
  c.query = parse_query(req.query, qerr);
  if (qerr) throw HttpError{400, "bad_request", qerr->message, qerr->key};
  if (!row->any_keys)
    for (const auto& kv : c.query)
      if (std::find_if(row->keys.begin(), row->keys.end(),
                       [&](const char* k) { return kv.first == k; }) == row->keys.end())
        throw HttpError{422, "invalid", "unknown query parameter", kv.first};

  if (std::string_view(row->pattern).find("{id}") != std::string_view::npos) {
    c.entry = find(c.session);
    if (!c.entry) throw HttpError{404, "not_found", "no session " + echo(c.session, 120), "id"};
  }
  row->handler(*this, c);
}

}  // namespace tubeguard::server
