#include "api/live.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <variant>

#include "api/csv.hpp"
#include "api/json_text.hpp"
#include "engine/controller.hpp"

namespace tubeguard::api {

using nlohmann::json;

// ---- SampleStore ----------------------------------------------------------------------------
// Row layout: k, t, x[nx], y[nx], ref[nx], ya[nx], u[nu], u_applied[nu], ua[nu], residual,
// cusum, alarm, slack, tube_active, solver_ok, solver_status, iterations, solve_ms.

SampleStore::SampleStore(int nx, int nu, std::size_t capacity)
    : nx_(nx),
      nu_(nu),
      width_(16 + 5 * nx + 3 * nu),
      capacity_(std::max<std::size_t>(capacity, 1)) {}

void SampleStore::push(const engine::Sample& s) {
  if (data_.size() < capacity_ * width_) data_.resize(std::min(capacity_, size_ + 1) * width_);
  const std::size_t slot = (head_ + size_) % capacity_;
  if (size_ == capacity_) {
    head_ = (head_ + 1) % capacity_;
    ++dropped_;
  } else {
    ++size_;
  }
  double* r = data_.data() + slot * width_;
  *r++ = static_cast<double>(s.k);
  *r++ = s.t;
  for (const engine::Vec* v :
       {&s.x, &s.y, &s.ref, &s.sensor_attack, &s.setpoint, &s.u, &s.u_applied, &s.actuator_attack})
    for (int i = 0; i < v->size(); ++i) *r++ = (*v)[i];
  for (double d :
       {s.residual, s.cusum, double(s.alarm), s.slack, double(s.tube_active), double(s.solver_ok),
        double(s.solver_status), double(s.iterations), s.solve_ms, double(s.attacks_active),
        double(s.tube_enabled), s.radius, s.delta, s.threshold})
    *r++ = d;
}

engine::Sample SampleStore::at(std::size_t i) const {
  const double* r = data_.data() + ((head_ + i) % capacity_) * width_;
  engine::Sample s;
  s.k = static_cast<long>(*r++);
  s.t = *r++;
  auto take = [&](engine::Vec& v, int n) {
    v.resize(n);
    for (int j = 0; j < n; ++j) v[j] = *r++;
  };
  take(s.x, nx_);
  take(s.y, nx_);
  take(s.ref, nx_);
  take(s.sensor_attack, nx_);
  take(s.setpoint, nx_);
  take(s.u, nu_);
  take(s.u_applied, nu_);
  take(s.actuator_attack, nu_);
  s.residual = *r++;
  s.cusum = *r++;
  s.alarm = *r++ != 0.0;
  s.slack = *r++;
  s.tube_active = *r++ != 0.0;
  s.solver_ok = *r++ != 0.0;
  s.solver_status = static_cast<int>(*r++);
  s.iterations = static_cast<int>(*r++);
  s.solve_ms = *r++;
  s.attacks_active = static_cast<int>(*r++);
  s.tube_enabled = *r++ != 0.0;
  s.radius = *r++;
  s.delta = *r++;
  s.threshold = *r++;
  return s;
}

std::size_t SampleStore::lower_bound(long k0) const {
  if (size_ == 0) return 0;
  const long first = static_cast<long>(data_[head_ * width_]);
  if (k0 <= first) return 0;
  return std::min(size_, static_cast<std::size_t>(k0 - first));  // rows are consecutive steps
}

// ---- LiveSession ----------------------------------------------------------------------------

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
      samples_(session_.plant().nx(), session_.plant().nu(), options.max_samples),
      pace_(scenario_.pace) {
  for (const auto& a : scenario_.run.attacks) series_values_ += series_values(a);
}

void LiveSession::set_state(State s) {
  if (s == state_) return;
  state_ = s;
  if (on_event) on_event("state", {{"state", state_name(s)}, {"k", k()}, {"t", t()}});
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
  const engine::Sample* next = nullptr;
  try {
    next = &session_.step();
  } catch (const engine::NonFinite& e) {
    fail(e.what());
    throw;
  }
  const engine::Sample& s = *next;
  result_.add(s);
  samples_.push(s);
  if (s.alarm) ++unacknowledged_;
  if (on_event) {
    on_event("sample", sample_json(s));
    if (s.alarm) on_event("alarm", {{"t", s.t}, {"k", s.k}, {"statistic", s.cusum}});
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
  return s;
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

}  // namespace

json LiveSession::command(const json& cmd) {
  if (!cmd.is_object()) throw ScenarioError("", "a command must be a JSON object");
  const json& name_v = need(cmd, "cmd");
  if (!name_v.is_string()) throw ScenarioError("cmd", "must be a string");
  const std::string name = name_v.get<std::string>();
  if (state_ == State::finished || state_ == State::failed)
    throw StateError(std::string("session is ") + state_name(state_) + "; it takes no commands");
  if (log_.size() >= options_.max_commands)
    throw LimitError(
        "", "a session takes at most " + std::to_string(options_.max_commands) + " commands");
  const int nx = session_.plant().nx(), nu = session_.plant().nu();
  json answer = {{"cmd", name}, {"k", k()}, {"t", t()}};

  if (name == "attack") {
    only(cmd, {"channel", "index", "profile", "start", "duration"});
    json a = cmd;  // the attack object of the contract, with start and end from now
    a.erase("cmd");
    a.erase("duration");
    double start = t();
    if (cmd.contains("start")) {
      start = finite_number(cmd["start"], "start");
      if (start < t() - engine::kTimeTolerance)
        throw ScenarioError("start",
                            "must not be in the past (now is t = " + json(t()).dump() + ")");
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
    engine::AttackConfig config = parse_attack(a, "", nx, nu);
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
    const std::size_t id = session_.add_attack(std::move(config));
    series_values_ += values;
    answer["id"] = id;
    answer["k"] = engine::first_step_at(start, dt());
    answer["t"] = engine::step_time(answer["k"].get<long>(), dt());
    answer["start"] = start;
    answer["end"] = a.contains("end") ? a["end"] : json(nullptr);
  } else if (name == "stop_attack") {
    only(cmd, {"id"});
    const json& id = need(cmd, "id");
    if (!id.is_number_integer() || id.get<long>() < 0 ||
        id.get<std::size_t>() >= session_.attacks().size())
      throw ScenarioError("id", "no such attack");
    session_.stop_attack(id.get<std::size_t>());
    answer["id"] = id;
  } else if (name == "set") {
    only(cmd, {"params"});
    const json& params = need(cmd, "params");
    if (!params.is_object() || params.empty())
      throw ScenarioError("params", "must be a non-empty object of parameter: value");
    std::vector<engine::Setting> settings;
    for (const auto& [key, value] : params.items())
      settings.push_back(parse_setting(key, value, "params." + safe_excerpt(key), nx));
    for (const auto& s : settings) session_.apply(s);  // all or nothing
    answer["params"] = params;
  } else if (name == "pause") {
    only(cmd, {});
    if (state_ != State::running) throw StateError("session is not running");
    set_state(State::paused);
  } else if (name == "resume") {
    only(cmd, {});
    if (state_ != State::paused) throw StateError("session is not paused");
    set_state(State::running);
  } else if (name == "step") {
    only(cmd, {"n"});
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
  } else if (name == "pace") {
    only(cmd, {"pace"});
    pace_ = parse_pace(need(cmd, "pace"), "pace");
    answer["pace"] = pace_json(pace_);
  } else if (name == "ack_alarm") {
    only(cmd, {});
    answer["acknowledged"] = unacknowledged_;
    unacknowledged_ = 0;
  } else {
    throw ScenarioError("cmd", "unknown command \"" + safe_excerpt(name) +
                                   "\" (attack, stop_attack, set, pause, resume, step, pace, "
                                   "ack_alarm)");
  }
  answer["seq"] = log_.size();
  log_.push_back({{"seq", log_.size()},
                  {"k", answer["k"]},
                  {"t", answer["t"]},
                  {"command", cmd},
                  {"answer", answer}});
  if (on_event) on_event("command", log_.back());
  return answer;
}

json LiveSession::describe() const {
  const auto& c = session_.config();
  const std::string self = "/v1/sessions/" + id_;
  json params = {
      {"controller.tube.radius", c.controller.tube.radius},
      {"controller.tube.enabled", c.controller.tube.enabled},
      {"controller.setpoint",
       std::vector<double>(c.controller.setpoint.begin(), c.controller.setpoint.end())},
      {"controller.terminal_weight", c.controller.terminal_weight},
      {"detector.delta", c.detector.delta},
      {"detector.threshold", c.detector.threshold},
      {"noise.sensor_std",
       std::vector<double>(c.noise.sensor_std.begin(), c.noise.sensor_std.end())},
  };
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
             {{"self", self},
              {"commands", self + "/commands"},
              {"samples", self + "/samples"},
              {"result", self + "/result"},
              {"alarms", self + "/alarms"},
              {"stream", self + "/stream"}}}};
  if (!failure_.empty()) d["failure"] = failure_;
  return d;
}

json LiveSession::alarms() const {
  json out = json::array();
  for (const auto& a : result_.alarms())
    out.push_back({{"t", a.t}, {"k", a.k}, {"statistic", a.statistic}});
  return out;
}

json LiveSession::sample_json(const engine::Sample& s) const {
  auto v = [](const engine::Vec& x) { return std::vector<double>(x.begin(), x.end()); };
  return {{"k", s.k},
          {"t", s.t},
          {"x", v(s.x)},
          {"y", v(s.y)},
          {"u", v(s.u)},
          {"u_applied", v(s.u_applied)},
          {"ref", v(s.ref)},
          {"residual", s.residual},
          {"cusum", s.cusum},
          {"alarm", s.alarm},
          {"slack", s.slack},
          {"ya", v(s.sensor_attack)},
          {"ua", v(s.actuator_attack)},
          {"solver_status", engine::Nmpc::status_name(s.solver_status)},
          {"iterations", s.iterations},
          {"attacks", s.attacks_active},
          {"tube", s.tube_enabled},
          {"radius", s.radius},
          {"delta", s.delta},
          {"threshold", s.threshold},
          {"setpoint", v(s.setpoint)}};
}

Trace LiveSession::trace(double from, double to) const {
  Trace tr;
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
  for_samples(from, to, every, [&](const engine::Sample& s) { rows.push_back(sample_json(s)); });
  return {{"from", from}, {"every", every}, {"dropped", samples_.dropped()}, {"samples", rows}};
}

std::string LiveSession::samples_json_text(long from, long to, long every) const {
  // Keys in nlohmann's (sorted) order, so the bytes equal samples_json(...).dump().
  const auto dump = [](const json& j) {
    return j.dump(-1, ' ', false, json::error_handler_t::replace);
  };
  std::string out = "{\"dropped\":" + std::to_string(samples_.dropped()) +
                    ",\"every\":" + std::to_string(every) + ",\"from\":" + std::to_string(from) +
                    ",\"samples\":[";
  bool first = true;
  for_samples(from, to, every, [&](const engine::Sample& s) {
    if (!first) out += ',';
    first = false;
    out += dump(sample_json(s));
  });
  out += "]}";
  return out;
}

std::string LiveSession::samples_csv(long from, long to, long every) const {
  std::string out = csv_header(session_.plant().nx(), session_.plant().nu());
  for_samples(from, to, every, [&](const engine::Sample& s) { csv_row(s, out); });
  return out;
}

}  // namespace tubeguard::api
