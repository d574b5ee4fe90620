// A session as the service holds it: its snapshot, its streams, its log lines, and how one is
// made from a document.
#include "server/entry.hpp"

#include <algorithm>
#include <cstdio>
#include <string_view>

#include "server/log.hpp"
#include "server/service_options.hpp"

namespace tubeguard::server {

using nlohmann::json;

void Entry::remember(const std::string& key, long seq, std::size_t bound) {
  if (key.empty() || !keys.emplace(key, seq).second) return;
  key_order.push_back(key);
  while (key_order.size() > bound) {
    keys.erase(key_order.front());
    key_order.pop_front();
  }
}

void Entry::refresh() {
  if (!live) return;
  json d = live->describe();
  if (modbus && d.contains("external")) d["external"]["modbus"] = modbus->status();
  std::string s = text(d);
  const api::State st = live->state();
  std::lock_guard lock(snap_m);
  snapshot = std::move(s);
  state = st;
}

std::string Entry::current_snapshot() {
  std::lock_guard lock(snap_m);
  return snapshot;
}

api::State Entry::current_state() {
  std::lock_guard lock(snap_m);
  return state;
}

bool Entry::unfinished() {
  const api::State st = current_state();
  return !ended && st != api::State::finished && st != api::State::failed;
}

namespace {

std::string sse(const api::LiveEvent& event) {
  return std::string("event: ") + api::event_name(event) +
         "\ndata: " + text(api::event_data(event)) + "\n\n";
}

void log_command(Entry& e, const json& data) {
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

// The session events worth a line (not samples); called on the stepper thread.
void log_event(Entry& e, const api::LiveEvent& event) {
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
  } else if (const auto* st = std::get_if<api::StateEvent>(&event)) {
    // pause, resume: logged as commands
    if (st->state != api::State::finished && st->state != api::State::failed) return;
    const json d = e.live->describe();
    json f = {{"session", id}, {"k", st->k}, {"t", st->t}, {"alarms", d["alarms"]}};
    if (st->state == api::State::finished) {
      log::info(e.run ? "run finished" : "session finished", f);
    } else {
      f["error"] = d.value("failure", "");
      log::error(e.run ? "run failed" : "session failed", f);
    }
  }
}

}  // namespace

void Entry::publish(const api::LiveEvent& event) {
  std::lock_guard lock(subs_m);
  std::erase_if(subs, [](auto& s) { return s.first->closed(); });
  if (subs.empty()) return;
  const auto* sample = std::get_if<api::SampleEvent>(&event);
  std::string event_text;  // made once, for the first stream that takes it
  for (auto& [stream, every] : subs) {
    if (sample && sample->sample.k % every != 0) continue;
    if (event_text.empty()) event_text = sse(event);
    stream->push(event_text);
  }
}

void Entry::close_streams() {
  std::lock_guard lock(subs_m);
  for (auto& s : subs) s.first->close();
  subs.clear();
}

void Entry::watch() {
  live->on_event = [this](const api::LiveEvent& event) {
    publish(event);
    log_event(*this, event);
  };
  refresh();
}

namespace {

// A pattern is HOST:PORT, each side an exact value or a '*' glob (e.g. "127.*:*", "10.0.0.5:502").
bool glob(std::string_view pattern, std::string_view text) {
  if (pattern.empty()) return text.empty();
  if (pattern[0] == '*')
    for (std::size_t i = 0; i <= text.size(); ++i)
      if (glob(pattern.substr(1), text.substr(i))) return true;
  return !text.empty() && pattern[0] == text[0] && glob(pattern.substr(1), text.substr(1));
}

}  // namespace

void SessionFactory::check_modbus_allowed(const api::ModbusConfig& m) const {
  const std::string target = m.host + ":" + std::to_string(m.port);
  for (const std::string& p : options_.modbus_allow)
    if (glob(p, target)) return;
  std::string allowed;
  for (const std::string& p : options_.modbus_allow) allowed += (allowed.empty() ? "" : ", ") + p;
  throw api::ScenarioError(
      "plant.external.modbus.host",
      target + " is not among the Modbus targets this server may connect to (" +
          (allowed.empty() ? std::string("none") : allowed) + "; the server's modbus-allow)");
}

api::Scenario SessionFactory::scenario(const json& doc, bool run) const {
  api::ParseOptions po;
  po.require_duration = run;
  po.allow_pace = !run;
  po.allow_external = !run;
  po.max_horizon = options_.max_horizon;
  if (run) po.max_work = options_.max_run_work;
  api::Scenario scenario = api::parse_scenario(doc, po);
  if (run) scenario.pace = {api::Pace::max, 0.0};
  if (scenario.external && scenario.external->modbus)
    check_modbus_allowed(*scenario.external->modbus);
  return scenario;
}

std::unique_ptr<api::LiveSession> SessionFactory::make_live(const std::string& id,
                                                            api::Scenario scenario,
                                                            bool run) const {
  api::LiveOptions lo;
  // A run keeps its samples (up to a bound), so that they can be fetched afterwards.
  lo.max_samples = run ? std::clamp<std::size_t>(scenario.steps, 1, options_.max_run_samples)
                       : options_.max_samples;
  lo.solver_max_seconds = options_.solve_time_limit;
  lo.solver_max_iter = options_.solve_iteration_limit;
  lo.max_record_bytes = options_.max_record_bytes;
  auto live = std::make_unique<api::LiveSession>(id, std::move(scenario), now_ms, lo);
  live->set_interrupt(&interrupt_);
  return live;
}

std::shared_ptr<Entry> SessionFactory::make_entry(const std::string& id, const json& doc,
                                                  bool run) const {
  auto e = std::make_shared<Entry>();
  e->id = id;
  e->live = make_live(id, doc, run);
  e->run = run;
  return e;
}

}  // namespace tubeguard::server
