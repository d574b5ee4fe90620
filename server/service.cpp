#include "server/service.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>

#include "server/log.hpp"
#include "server/service_parts.hpp"

namespace tubeguard::server {

using nlohmann::json;

namespace {

std::string new_id() {
  static std::mutex m;
  static std::mt19937_64 rng{std::random_device{}()};
  std::lock_guard lock(m);
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(rng()));
  return buf;
}

}  // namespace

// ---- Construction -----------------------------------------------------------------------------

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

// ---- The registry -----------------------------------------------------------------------------

std::shared_ptr<Service::Entry> Service::find(const std::string& id) {
  std::shared_lock lock(registry_m_);
  auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second;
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
  e->id = id;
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

void Service::make_room() {
  for (auto it = runs_.begin(); sessions_.size() >= options_.max_sessions && it != runs_.end();) {
    auto s = sessions_.find(*it);
    const bool done = s == sessions_.end() || s->second->finished();
    if (!done) {
      ++it;
      continue;
    }
    if (s != sessions_.end()) {
      if (s->second->kept && !forget(*it)) break;  // it would come back: keep it
      sessions_.erase(s);
    }
    it = runs_.erase(it);
  }
}

std::string Service::create(const json& doc, std::optional<Reply> run_reply, bool keep) {
  const bool run = run_reply.has_value();
  std::string id = new_id();
  auto e = make_entry(id, doc, run);
  watch(*e);
  e->run_reply = std::move(run_reply);
  std::unique_lock lock(registry_m_);
  make_room();
  if (sessions_.size() >= options_.max_sessions)
    throw HttpError{429, "too_many_sessions",
                    "at most " + std::to_string(options_.max_sessions) + " sessions", ""};
  // Logged before the stepper can see it, so that this line comes before its events.
  json fields = {{"session", id}, {"name", e->live->scenario().name}};
  if (!run) fields["pace"] = api::pace_json(e->live->pace());
  if (e->live->scenario().steps > 0) fields["steps"] = e->live->scenario().steps;
  if (store_ && keep) store_session(*e, doc, run);
  log::info(run ? "run started" : "session created", fields);
  sessions_[id] = e;
  if (run) runs_.push_back(id);
  lock.unlock();
  post([] {});  // wake the stepper
  return id;
}

// ---- The event log ----------------------------------------------------------------------------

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
    log_command(e, data);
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

void Service::log_command(Entry& e, const json& data) {
  const json& cmd = data["command"];
  const json& answer = data["answer"];
  const std::string name = cmd.value("cmd", "");
  json f = {{"session", e.live->id()}, {"k", data["k"]}, {"t", data["t"]}};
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
}

}  // namespace tubeguard::server
