#include "api/live.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <sstream>
#include <type_traits>
#include <variant>

#include "api/csv.hpp"
#include "api/json_text.hpp"
#include "api/paths.hpp"
#include "engine/controller.hpp"

namespace tubeguard::api {

using nlohmann::json;

const char* state_name(State s) {
  switch (s) {
    case State::running:
      return "running";
    case State::paused:
      return "paused";
    case State::finished:
      return "finished";
    case State::failed:
      return "failed";
  }
  return "unknown";
}

namespace {

// A live session may run for weeks: it keeps as much replayable history as samples.
engine::RunConfig with_history(engine::RunConfig run, std::size_t limit) {
  run.history_limit = static_cast<long>(limit);
  return run;
}

std::size_t series_values(const engine::AttackConfig& a) {
  const auto* s = std::get_if<engine::Series>(&a.profile);
  return s ? s->values.size() : 0;
}

std::string seconds(double s) {
  std::ostringstream o;
  o << s;
  return o.str();
}

// The document within the server's bounds: too many attacks or series values are refused, the
// solver's limits are capped.
Scenario bounded(Scenario s, const LiveOptions& o, bool& time_capped) {
  if (s.recorded)
    throw ScenarioError("plant.recorded",
                        "a recorded plant is replayed by tubeguard run or tubeguard replay, not by "
                        "a live session");
  const auto& attacks = s.run.attacks;
  if (attacks.size() > o.max_attacks)
    throw LimitError("attacks", "a session holds at most " + std::to_string(o.max_attacks) +
                                    " attacks; the document has " + std::to_string(attacks.size()));
  std::size_t values = 0;
  for (const auto& a : attacks) values += series_values(a);
  if (values > o.max_series_values)
    throw LimitError("attacks", "the series attacks of a session hold at most " +
                                    std::to_string(o.max_series_values) +
                                    " values together; the document's have " +
                                    std::to_string(values));
  engine::SolverConfig& solver = s.run.controller.solver;
  time_capped = solver.max_cpu_time > o.solver_max_seconds;
  solver.max_cpu_time = std::min(solver.max_cpu_time, o.solver_max_seconds);
  solver.max_iter = std::min(solver.max_iter, o.solver_max_iter);
  return s;
}

}  // namespace

LiveSession::LiveSession(std::string id, Scenario scenario, engine::Session::Clock clock,
                         LiveOptions options)
    : id_(std::move(id)),
      options_(options),
      scenario_(bounded(std::move(scenario), options_, time_capped_)),
      session_(with_history(scenario_.run, options.max_samples), std::move(clock)),
      result_(scenario_, session_.plant()),
      samples_(session_.plant().dims(), options.max_samples,
               static_cast<int>(session_.config().detectors.size())),
      pace_(scenario_.pace) {
  for (const auto& a : scenario_.run.attacks) series_values_ += series_values(a);
}

void LiveSession::set_state(State s) {
  if (s == state_) return;
  state_ = s;
  if (on_event) on_event(StateEvent{s, k(), t()});
}

void LiveSession::fail(const std::string& why) {
  if (state_ == State::failed) return;  // the first reason is the one that counts
  failure_ = why;
  result_.fail(why);
  if (step_open_) {
    pending_steps_ = 0;  // the step command ends where the session stopped
    close_step_answer();
  }
  set_state(State::failed);
}

const engine::Sample& LiveSession::step() {
  if (state_ == State::finished || state_ == State::failed)
    throw StateError(std::string("session is ") + state_name(state_));
  if (external()) throw StateError("an external plant steps the session with its measurements");
  const engine::Sample* next = nullptr;
  try {
    next = &session_.step();
  } catch (const engine::NonFinite& e) {
    fail(e.what());
    throw;
  } catch (const engine::Interrupted&) {
    interrupted_ = true;
    throw;
  }
  took(*next);
  return *next;
}

void LiveSession::took(const engine::Sample& s) {
  result_.add(s);
  samples_.push(s);
  if (s.alarm) ++unacknowledged_;
  if (on_event) {
    on_event(SampleEvent{s, session_.config()});
    if (s.alarm) on_event(AlarmEvent{s.k, s.t, s.cusum});
  }
  if (time_capped_ && engine::Nmpc::timed_out(s.solver_status)) {
    // The document allowed this solve more time than the server gives any.
    fail("a solve took longer than the server's limit of " + seconds(options_.solver_max_seconds) +
         " s");
  } else if (scenario_.steps > 0 && session_.k() >= scenario_.steps) {
    if (pending_steps_ > 0) {
      pending_steps_ = 0;  // the step command ends with the run
      close_step_answer();
    }
    set_state(State::finished);
  }
}

bool LiveSession::run_pending_step() {
  if (pending_steps_ <= 0 || state_ == State::finished || state_ == State::failed) {
    pending_steps_ = 0;
    return false;
  }
  --pending_steps_;
  const bool last = pending_steps_ == 0;
  step();
  if (last) close_step_answer();
  return true;
}

void LiveSession::close_step_answer() {
  // The answer, here and in the command log, says where the steps ended.
  step_open_ = false;
  json& answer = log_.at(step_log_)["answer"];
  answer["steps"] = k() - step_k0_;
  answer["k_end"] = k();
}

json LiveSession::step_answer() const { return log_.at(step_log_)["answer"]; }

namespace {

const json& need(const json& cmd, const char* key) {
  auto it = cmd.find(key);
  if (it == cmd.end()) throw ScenarioError(key, "is required");
  return *it;
}

void only(const json& cmd, std::initializer_list<const char*> keys) {
  for (const auto& [key, _] : cmd.items()) {
    bool known = key == "cmd";
    for (const char* k : keys) known = known || key == k;
    if (!known) throw ScenarioError(safe_excerpt(key), "unknown key");
  }
}

double finite_number(const json& v, const char* path) {
  if (!v.is_number()) throw ScenarioError(path, "must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw ScenarioError(path, "must be finite");
  return d;
}

// The attack object of the contract from an attack command, with start and end from now.
json attack_object(const json& cmd, double now) {
  json a = cmd;
  a.erase("cmd");
  a.erase("duration");
  double start = now;
  if (cmd.contains("start")) {
    start = finite_number(cmd["start"], "start");
    if (start < now - engine::kTimeTolerance)
      throw ScenarioError("start", "must not be in the past (now is t = " + json(now).dump() + ")");
    if (start > limits::max_time) throw ScenarioError("start", "must be <= 1e9");
  }
  a["start"] = start;
  if (cmd.contains("duration")) {
    const double d = finite_number(cmd["duration"], "duration");
    if (!(d > 0.0)) throw ScenarioError("duration", "must be > 0");
    if (start + d > limits::max_time)
      throw ScenarioError("duration", "must end the attack by t = 1e9");
    a["end"] = start + d;
  }
  return a;
}

// The names and units of the plant's states, outputs and inputs, in the order of the samples'
// x, y and u (which keep their numbered columns): {"x": [{"name", "unit"}...], "y": ..., "u": ...}.
json plant_names(const PlantLabels& labels) {
  const auto list = [](const std::vector<Label>& l) {
    json out = json::array();
    for (const Label& e : l) out.push_back({{"name", e.name}, {"unit", e.unit}});
    return out;
  };
  return {{"x", list(labels.states)}, {"y", list(labels.outputs)}, {"u", list(labels.inputs)}};
}

}  // namespace

json LiveSession::command(const json& cmd) {
  using Handler = void (LiveSession::*)(const json& cmd, json& answer);
  // clang-format off
  static constexpr struct {
    const char* name;
    Handler handler;
  } commands[] = {
      {"attack", &LiveSession::attack_command},
      {"stop_attack", &LiveSession::stop_attack_command},
      {"set", &LiveSession::set_command},
      {"pause", &LiveSession::pause_command},
      {"resume", &LiveSession::resume_command},
      {"step", &LiveSession::step_command},
      {"pace", &LiveSession::pace_command},
      {"ack_alarm", &LiveSession::ack_alarm_command},
      {"response", &LiveSession::response_command},
  };
  // clang-format on
  if (!cmd.is_object()) throw ScenarioError("", "a command must be a JSON object");
  const json& name_v = need(cmd, "cmd");
  if (!name_v.is_string()) throw ScenarioError("cmd", "must be a string");
  const std::string name = name_v.get<std::string>();
  if (state_ == State::finished || state_ == State::failed)
    throw StateError(std::string("session is ") + state_name(state_) + "; it takes no commands");
  if (log_.size() >= options_.max_commands)
    throw LimitError(
        "", "a session takes at most " + std::to_string(options_.max_commands) + " commands");
  const auto* c = std::find_if(std::begin(commands), std::end(commands),
                               [&](const auto& row) { return name == row.name; });
  if (c == std::end(commands)) {
    std::string known;
    for (const auto& row : commands) known += (known.empty() ? "" : ", ") + std::string(row.name);
    throw ScenarioError("cmd", "unknown command \"" + safe_excerpt(name) + "\" (" + known + ")");
  }
  json answer = {{"cmd", name}, {"k", k()}, {"t", t()}};
  (this->*c->handler)(cmd, answer);
  answer["seq"] = log_.size();
  log_.push_back({{"seq", log_.size()},
                  {"k", answer["k"]},
                  {"t", answer["t"]},
                  {"command", cmd},
                  {"answer", answer}});
  if (on_event) on_event(CommandEvent{log_.back()});
  return answer;
}

void LiveSession::attack_command(const json& cmd, json& answer) {
  only(cmd, {"channel", "index", "profile", "start", "duration"});
  const json a = attack_object(cmd, t());
  engine::AttackConfig config = parse_attack(a, "", session_.plant().ny(), session_.plant().nu());
  admit(config);
  const std::size_t values = series_values(config);
  const std::size_t id = session_.add_attack(std::move(config));
  series_values_ += values;
  const double start = a["start"].get<double>();
  answer["id"] = id;
  answer["k"] = engine::first_step_at(start, dt());
  answer["t"] = engine::step_time(answer["k"].get<long>(), dt());
  answer["start"] = start;
  answer["end"] = a.contains("end") ? a["end"] : json(nullptr);
}

void LiveSession::admit(const engine::AttackConfig& config) const {
  if (session_.attacks().size() >= options_.max_attacks)
    throw LimitError(
        "", "a session holds at most " + std::to_string(options_.max_attacks) + " attacks");
  const std::size_t values = series_values(config);
  if (series_values_ + values > options_.max_series_values)
    throw LimitError("profile.values", "the series attacks of a session hold at most " +
                                           std::to_string(options_.max_series_values) +
                                           " values together; this one would make " +
                                           std::to_string(series_values_ + values));
  if (const auto* r = std::get_if<engine::Replay>(&config.profile)) {
    const double oldest = engine::step_time(session_.history_first_step(), dt());
    if (r->record_start < oldest - engine::kTimeTolerance)
      throw ScenarioError("profile.record_start", "must be >= " + json(oldest).dump() +
                                                      " (older clean values are no longer kept)");
  }
}

void LiveSession::stop_attack_command(const json& cmd, json& answer) {
  only(cmd, {"id"});
  const json& id = need(cmd, "id");
  if (!id.is_number_integer() || id.get<long>() < 0 ||
      id.get<std::size_t>() >= session_.attacks().size())
    throw ScenarioError("id", "no such attack");
  session_.stop_attack(id.get<std::size_t>());
  answer["id"] = id;
}

void LiveSession::set_command(const json& cmd, json& answer) {
  only(cmd, {"params"});
  const json& params = need(cmd, "params");
  if (!params.is_object() || params.empty())
    throw ScenarioError("params", "must be a non-empty object of parameter: value");
  std::vector<engine::Setting> settings;
  for (const auto& [key, value] : params.items())
    settings.push_back(
        parse_setting(key, value, "params." + safe_excerpt(key), session_.plant().ny()));
  for (const auto& s : settings) session_.apply(s);  // all or nothing
  answer["params"] = params;
}

// Engages or releases the response from the next step, whatever the scenario's mode and rule.
void LiveSession::response_command(const json& cmd, json& answer) {
  only(cmd, {"action"});
  const json& action = need(cmd, "action");
  const std::string a = action.is_string() ? action.get<std::string>() : "";
  if (a == "engage") {
    session_.engage_response();
  } else if (a == "release") {
    session_.release_response();
  } else {
    throw ScenarioError("action", "must be \"engage\" or \"release\"");
  }
  answer["action"] = a;
}

void LiveSession::pause_command(const json& cmd, json&) {
  only(cmd, {});
  if (state_ != State::running) throw StateError("session is not running");
  set_state(State::paused);
}

void LiveSession::resume_command(const json& cmd, json&) {
  only(cmd, {});
  if (state_ != State::paused) throw StateError("session is not paused");
  set_state(State::running);
}

void LiveSession::step_command(const json& cmd, json& answer) {
  only(cmd, {"n"});
  if (external()) throw StateError("an external plant steps the session with its measurements");
  long n = 1;
  if (cmd.contains("n")) {
    const json& v = cmd["n"];
    // Steps of a command run back to back on the shared stepper: bounded, so that one
    // request cannot stall every other session for long.
    if (!v.is_number_integer() || v.get<long>() < 1 || v.get<long>() > 1000)
      throw ScenarioError("n", "must be an integer from 1 to 1000");
    n = v.get<long>();
  }
  if (state_ != State::paused && pace_.kind != Pace::manual)
    throw StateError("steps are explicit only when paused or at pace \"manual\"");
  if (pending_steps_ > 0) throw StateError("a step command is still running");
  // The steps themselves are run by whoever steps the session (run_pending_step), one at a
  // time and interleaved with other sessions; the caller answers when pending_steps() is 0.
  pending_steps_ = n;
  step_k0_ = k();
  step_log_ = log_.size();
  step_open_ = true;
  answer["steps"] = n;
}

void LiveSession::pace_command(const json& cmd, json& answer) {
  if (external()) throw StateError("an external plant paces the session itself");
  only(cmd, {"pace"});
  pace_ = parse_pace(need(cmd, "pace"), "pace");
  answer["pace"] = pace_json(pace_);
}

void LiveSession::ack_alarm_command(const json& cmd, json& answer) {
  only(cmd, {});
  answer["acknowledged"] = unacknowledged_;
  unacknowledged_ = 0;
}

json LiveSession::describe() const {
  const auto& c = session_.config();
  json params = json::object();
  for (const engine::ParamSpec& p : engine::settable_params) {
    json& v = params[p.name];
    if (const auto value = p.get(c))
      std::visit(
          [&](const auto& x) {
            if constexpr (std::is_same_v<std::decay_t<decltype(x)>, engine::Vec>)
              v = std::vector<double>(x.begin(), x.end());
            else
              v = x;
          },
          *value);
  }
  json d = {{"id", id_},
            {"name", scenario_.name},
            {"state", state_name(state_)},
            {"pace", pace_json(pace_)},
            {"t", t()},
            {"k", k()},
            {"dt", dt()},
            {"steps", scenario_.steps > 0 ? json(scenario_.steps) : json(nullptr)},
            {"alarms", result_.alarms().size()},
            {"unacknowledged_alarms", unacknowledged_},
            {"attacks", session_.attacks().size()},
            {"parameters", params},
            {"samples", {{"retained", samples_.size()}, {"dropped", samples_.dropped()}}},
            {"links",
             {{"self", paths::of(paths::session, id_)},
              {"commands", paths::of(paths::session_commands, id_)},
              {"samples", paths::of(paths::session_samples, id_)},
              {"result", paths::of(paths::session_result, id_)},
              {"alarms", paths::of(paths::session_alarms, id_)},
              {"stream", paths::of(paths::session_stream, id_)}}}};
  if (!failure_.empty()) d["failure"] = failure_;
  if (!recovery_.is_null()) d["recovery"] = recovery_;
  if (external()) {
    d["external"] = external_json();
    d["links"]["measurements"] = paths::of(paths::session_measurements, id_);
    d["links"]["record"] = paths::of(paths::session_record, id_);
    d["links"]["ws"] = paths::of(paths::session_ws, id_);
  }
  return d;
}

json LiveSession::alarms() const {
  json out = json::array();
  for (const auto& a : result_.alarms()) out.push_back(alarm_json(a));
  return out;
}

json sample_json(const engine::Sample& s, const std::vector<std::string>& detectors) {
  json out = json::object();
  for (const engine::SampleField& f : engine::sample_fields) {
    if (!f.in_json()) continue;
    json& v = out[std::string(f.name)];
    if (f.vector()) {
      v = json::array();
      for (int i = 0, n = f.size(s); i < n; ++i) v.push_back(f.get(s, i));
      continue;
    }
    const double d = f.get(s);
    switch (f.kind()) {
      case engine::Kind::real:
        v = d;
        break;
      case engine::Kind::integer:
        v = static_cast<long>(d);
        break;
      case engine::Kind::flag:
        v = d != 0.0;
        break;
      case engine::Kind::status:
        v = engine::Nmpc::status_name(static_cast<int>(d));
        break;
    }
  }
  if (!detectors.empty()) {
    json& d = out["detectors"];
    d = json::object();
    for (std::size_t i = 0; i < detectors.size() && i < s.detectors.size(); ++i) {
      json& reading = d[detectors[i]];
      for (const engine::ReadingField& f : engine::reading_fields) {
        const double v = f.get(s.detectors[i]);
        if (f.kind() == engine::Kind::flag)
          reading[std::string(f.name)] = v != 0.0;
        else
          reading[std::string(f.name)] = v;
      }
    }
  }
  return out;
}

Trace LiveSession::trace(double from, double to) const {
  Trace tr;
  tr.detector_names = detector_names(session_.config());
  const double dt = scenario_.run.plant.dt;
  const long k0 = std::isfinite(from) ? static_cast<long>(std::floor(from / dt)) - 1 : 0;
  for (std::size_t i = samples_.lower_bound(std::max(k0, 0L)); i < samples_.size(); ++i) {
    const engine::Sample s = samples_.at(i);
    if (s.t < from - dt) continue;
    tr.add(s);
    if (s.t > to) break;
  }
  return tr;
}

template <typename F>
void LiveSession::for_samples(long from, long to, long every, F&& f) const {
  for (std::size_t i = samples_.lower_bound(from); i < samples_.size(); ++i) {
    const engine::Sample s = samples_.at(i);
    if (s.k >= to) break;
    if ((s.k - from) % every == 0) f(s);
  }
}

json LiveSession::samples_json(long from, long to, long every) const {
  json rows = json::array();
  const std::vector<std::string> names = detector_names(session_.config());
  for_samples(from, to, every,
              [&](const engine::Sample& s) { rows.push_back(sample_json(s, names)); });
  return {{"from", from},
          {"every", every},
          {"dropped", samples_.dropped()},
          {"names", plant_names(scenario_.labels)},
          {"samples", rows}};
}

std::string LiveSession::samples_json_text(long from, long to, long every) const {
  // Keys in nlohmann's (sorted) order, so the bytes equal samples_json(...).dump().
  const auto dump = [](const json& j) {
    return j.dump(-1, ' ', false, json::error_handler_t::replace);
  };
  std::string out = "{\"dropped\":" + std::to_string(samples_.dropped()) +
                    ",\"every\":" + std::to_string(every) + ",\"from\":" + std::to_string(from) +
                    ",\"names\":" + dump(plant_names(scenario_.labels)) + ",\"samples\":[";
  const std::vector<std::string> names = detector_names(session_.config());
  bool first = true;
  for_samples(from, to, every, [&](const engine::Sample& s) {
    if (!first) out += ',';
    first = false;
    out += dump(sample_json(s, names));
  });
  out += "]}";
  return out;
}

std::string LiveSession::samples_csv(long from, long to, long every) const {
  std::string out = csv_header(session_.plant().dims(), detector_names(session_.config()));
  for_samples(from, to, every, [&](const engine::Sample& s) { csv_row(s, out); });
  return out;
}

}  // namespace tubeguard::api
