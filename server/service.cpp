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
  if (options_.steppers <= 0)
    options_.steppers = static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
  for (int i = 0; i < options_.steppers; ++i) {
    steppers_.push_back(std::make_unique<Stepper>());
    steppers_.back()->index = i;
  }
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
    recover();  // before the steppers start, which then replay the running sessions
  }
  std::filesystem::path campaign_dir = options_.campaign_dir;
  if (campaign_dir.empty() && !options_.state_dir.empty())
    campaign_dir = std::filesystem::path(options_.state_dir) / "campaigns";
  if (campaign_dir.empty())
    campaign_dir = temp_campaign_dir_ =
        std::filesystem::temp_directory_path() / ("tubeguard-campaigns-" + new_id());
  CampaignLimits limits = options_.campaigns;
  if (limits.jobs <= 0) limits.jobs = options_.steppers;
  limits.max_solve_seconds = options_.solve_time_limit;
  limits.max_solve_iterations = options_.solve_iteration_limit;
  api::ParseOptions po;
  po.max_horizon = options_.max_horizon;
  po.max_work = options_.max_run_work;
  // In a state folder they outlive the process, and are taken back here.
  campaigns_ = std::make_unique<CampaignQueue>(
      campaign_dir, limits, po, [this] { return stepping_.load() > 0; },
      temp_campaign_dir_.empty());
  for (auto& st : steppers_) st->thread = std::thread([this, s = st.get()] { stepper(*s); });
}

Service::~Service() { shutdown(); }

void Service::shutdown() {
  std::call_once(shut_down_, [this] { stop_steppers(); });
}

void Service::stop_steppers() {
  if (campaigns_) campaigns_->stop();
  if (!temp_campaign_dir_.empty()) {
    std::error_code ec;
    std::filesystem::remove_all(temp_campaign_dir_, ec);
  }
  for (auto& st : steppers_) {
    // Under the stepper's lock, so that one about to wait cannot miss it.
    std::lock_guard lock(st->m);
    stopping_ = true;
  }
  interrupt_ = true;
  for (auto& st : steppers_) {
    st->cv.notify_all();
    if (st->thread.joinable()) st->thread.join();
  }
  renderer_.stop();
  std::vector<std::shared_ptr<Entry>> all;
  {
    std::shared_lock lock(registry_m_);
    for (auto& [id, e] : sessions_) {
      e->close_streams();
      all.push_back(e);
    }
  }
  keep_progress(all, true);  // a clean stop resumes exactly where it was, from a checkpoint
}

Service::Stepper& Service::stepper_of(const Entry& e) { return *steppers_[e.stepper]; }

void Service::post(const Entry& e, Task task) {
  Stepper& st = stepper_of(e);
  {
    std::lock_guard lock(st.m);
    st.tasks.push_back(std::move(task));
  }
  st.cv.notify_one();
}

int Service::pick_stepper(const api::LiveSession& live) {
  if (live.scenario().run.controller.solver.process_exclusive()) return 0;
  std::vector<long> load(steppers_.size(), 0);
  for (auto& [id, e] : sessions_) {
    const api::State st = e->current_state();
    if (!e->ended && st != api::State::finished && st != api::State::failed) ++load[e->stepper];
  }
  return static_cast<int>(std::min_element(load.begin(), load.end()) - load.begin());
}

// ---- The registry -----------------------------------------------------------------------------

std::shared_ptr<Service::Entry> Service::find(const std::string& id) {
  std::shared_lock lock(registry_m_);
  auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second;
}

std::unique_ptr<api::LiveSession> Service::make_live(const std::string& id, const json& doc,
                                                     bool run) {
  api::ParseOptions po;
  po.require_duration = run;
  po.allow_pace = !run;
  po.max_horizon = options_.max_horizon;
  if (run) po.max_work = options_.max_run_work;
  api::Scenario scenario = api::parse_scenario(doc, po);
  if (run) scenario.pace = {api::Pace::max, 0.0};
  api::LiveOptions lo;
  // A run keeps its samples (up to a bound), so that they can be fetched afterwards.
  lo.max_samples = run ? std::clamp<std::size_t>(scenario.steps, 1, options_.max_run_samples)
                       : options_.max_samples;
  lo.solver_max_seconds = options_.solve_time_limit;
  lo.solver_max_iter = options_.solve_iteration_limit;
  auto live = std::make_unique<api::LiveSession>(id, std::move(scenario), now_ms, lo);
  live->set_interrupt(&interrupt_);
  return live;
}

std::shared_ptr<Service::Entry> Service::make_entry(const std::string& id, const json& doc,
                                                    bool run) {
  auto e = std::make_shared<Entry>();
  e->id = id;
  e->live = make_live(id, doc, run);
  e->run = run;
  return e;
}

void Service::watch(Entry& e) {
  Entry* raw = &e;
  e.live->on_event = [raw](const api::LiveEvent& event) {
    raw->publish(event);
    log_event(*raw, event);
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
  e->stepper = pick_stepper(*e->live);
  sessions_[id] = e;
  if (run) runs_.push_back(id);
  lock.unlock();
  post(*e, [] {});  // wake its stepper
  return id;
}

// ---- The event log ----------------------------------------------------------------------------

void Service::log_event(Entry& e, const api::LiveEvent& event) {
  const std::string& id = e.live->id();
  if (const auto* a = std::get_if<api::AlarmEvent>(&event)) {
    // CUSUM restarts after each alarm, so an attack raises one every few steps: the first of
    // a burst is logged, the rest until the next ack_alarm are only counted (alarms, metrics).
    if (e.alarm_logged) return;
    e.alarm_logged = true;
    log::warning("alarm raised",
                 {{"session", id}, {"k", a->k}, {"t", a->t}, {"statistic", a->statistic}});
  } else if (const auto* c = std::get_if<api::CommandEvent>(&event)) {
    log_command(e, c->entry);
  } else if (const auto* s = std::get_if<api::StateEvent>(&event)) {
    // pause, resume: logged as commands
    if (s->state != api::State::finished && s->state != api::State::failed) return;
    const json d = e.live->describe();
    json f = {{"session", id}, {"k", s->k}, {"t", s->t}, {"alarms", d["alarms"]}};
    if (s->state == api::State::finished) {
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
