#include "api/result.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace tubeguard::api {

using engine::kTimeTolerance;
using nlohmann::json;

namespace {

// A slack above this is the tube giving way, not solver tolerance.
constexpr double kSlackActive = 1e-6;

std::string num(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

// One check of the result's "expectations".
void check(json& out, const std::string& name, bool ok, std::string detail) {
  out.push_back({{"check", name}, {"ok", ok}, {"detail", std::move(detail)}});
}

}  // namespace

json alarm_json(const Alarm& a) { return {{"t", a.t}, {"k", a.k}, {"statistic", a.statistic}}; }

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

std::optional<double> first_attack(const engine::RunConfig& run) {
  // A channel effect is the network a value attack is detected through (a sensor-path loss from
  // t = 0 must not turn the Fig. 4 ramp's delay into its alarm time): it counts only alone.
  std::optional<double> first, first_channel;
  for (const auto& a : run.attacks) {
    std::optional<double>& f = engine::channel_effect(a.profile) ? first_channel : first;
    f = f ? std::min(*f, a.start) : a.start;
  }
  return first ? first : first_channel;
}

void AlarmTally::alarm(double t) {
  if (!first_alarm) first_alarm = t;
  if (before_attack(t)) {
    ++false_alarms;
  } else if (!detected_at) {
    detected_at = t;
  }
}

Detection AlarmTally::detection() const {
  Detection d{first_alarm, std::nullopt, false_alarms};
  if (detected_at) d.delay = std::round((*detected_at - *first_attack) * 1e9) / 1e9;
  return d;
}

ResultBuilder::ResultBuilder(const Scenario& scenario, const engine::Plant& plant)
    : scenario_(scenario),
      first_attack_(first_attack(scenario.run)),
      primary_(first_attack_),
      max_level_(plant.nx(), -std::numeric_limits<double>::infinity()),
      plant_(&plant) {
  if (const auto& m = scenario.expect.max_tracking_error)
    tracked_state_ = plant.measured(m->component);
  for (int i = 0; i < plant.nx(); ++i) limit_.push_back(plant.safety_limit(i));
  if (scenario.steps > 0) solve_ms_.reserve(scenario.steps);
  watch_.resize(scenario.run.detectors.size());
  for (Watch& w : watch_) w.tally.first_attack = first_attack_;
}

void ResultBuilder::add(const engine::Sample& s) {
  ++steps_;
  if (s.alarm) {
    alarms_.push_back({s.t, s.k, s.cusum});
    primary_.alarm(s.t);
  }
  add_response(s);
  add_detectors(s);
  add_channels(s);
  for (int i = 0; i < static_cast<int>(max_level_.size()); ++i) {
    max_level_[i] = std::max(max_level_[i], s.x[i]);
    if (!overflow_ && s.x[i] > limit_[i]) overflow_ = Overflow{s.t, s.k, i, s.x[i]};
  }
  if (!s.missed) {  // nothing was solved at a missed step
    solve_ms_.push_back(s.solve_ms);
    iterations_ += s.iterations;
    failures_ += s.solver_ok ? 0 : 1;
    slack_active_ += s.slack > kSlackActive ? 1 : 0;
  }
  if (const auto& m = scenario_.expect.max_tracking_error; m && s.t >= m->after - kTimeTolerance) {
    double y = 0.0;
    if (tracked_state_ >= 0) {
      y = s.x[tracked_state_];
    } else {
      double h[engine::kMaxDim];
      plant_->true_output(s.x.data(), h);
      y = h[m->component];
    }
    tracking_error_ = std::max(tracking_error_, std::abs(y - s.setpoint[m->component]));
    tracking_seen_ = true;
  }
  if (const auto& m = scenario_.expect.max_residual;
      m && s.t >= m->first - kTimeTolerance && s.residual >= max_residual_) {
    max_residual_ = s.residual;
    max_residual_t_ = s.t;
  }
}

void ResultBuilder::add_detectors(const engine::Sample& s) {
  for (std::size_t i = 0; i < watch_.size() && i < s.detectors.size(); ++i) {
    const engine::DetectorReading& d = s.detectors[i];
    if (!d.alarm) continue;
    Watch& w = watch_[i];
    if (!w.first) w.first = Alarm{s.t, s.k, d.statistic};
    w.tally.alarm(s.t);
    ++w.count;
    if (w.alarms.size() < limits::max_detector_alarms) w.alarms.push_back({s.t, s.k, d.statistic});
  }
}

void ResultBuilder::add_channels(const engine::Sample& s) {
  if (!s.missed) {  // an external plant's miss is its own count
    sensor_lost_ += s.y_lost ? 1 : 0;
    sensor_late_ += !s.y_lost && s.y_age > 0 ? 1 : 0;
  }
  actuator_lost_ += s.u_lost ? 1 : 0;
  actuator_late_ += !s.u_lost && s.u_age > 0 ? 1 : 0;
}

void ResultBuilder::add_response(const engine::Sample& s) {
  if (s.response != 0) {
    ++response_steps_;
    if (!last_response_) ++response_episodes_;
    if (!first_response_) first_response_ = s.t;
  }
  last_response_ = s.response != 0;
}

void ResultBuilder::fail(const std::string& why) {
  if (!failure_) failure_ = why;
}

json ResultBuilder::expectations() const {
  json out = json::array();
  check_alarms(out);
  check_extremes(out);
  // A run without one solved step shows nothing of the controller, whatever it expected.
  if (steps_ > 0 && failures_ == steps_)
    check(
        out, "solver", false,
        "every solve failed (" + std::to_string(failures_) + " of " + std::to_string(steps_) + ")");
  if (failure_) check(out, "run", false, *failure_);
  return out;
}

namespace {

// The checks of e on a list of alarms; `prefix` goes before each check's name.
void check_alarm_list(json& out, const std::string& prefix, const std::vector<Alarm>& alarms,
                      const AlarmExpect& e) {
  const std::string first =
      alarms.empty() ? "no alarm" : "first alarm at " + num(alarms.front().t) + " s";
  if (e.no_alarm_before) {
    const double t = *e.no_alarm_before;
    const bool ok = alarms.empty() || alarms.front().t >= t - kTimeTolerance;
    check(out, (prefix + "no_alarm_before").c_str(), ok,
          first + ", expected none before " + num(t) + " s");
  }
  if (e.alarm_between) {
    const auto [t0, t1] = *e.alarm_between;
    // Copies: clang 14 cannot capture structured bindings.
    auto in = std::find_if(alarms.begin(), alarms.end(), [t0 = t0, t1 = t1](const Alarm& a) {
      return a.t >= t0 - kTimeTolerance && a.t <= t1 + kTimeTolerance;
    });
    const bool ok = in != alarms.end();
    check(out, (prefix + "alarm_between").c_str(), ok,
          (ok ? "alarm at " + num(in->t) + " s" : "no alarm") + " in [" + num(t0) + ", " + num(t1) +
              "] s");
  }
  if (e.no_alarm) {
    const bool ok = alarms.empty() == *e.no_alarm;
    check(out, (prefix + "no_alarm").c_str(), ok,
          std::to_string(alarms.size()) + " alarm(s); " + first +
              (*e.no_alarm ? ", expected none" : ", expected at least one"));
  }
}

}  // namespace

void ResultBuilder::check_alarms(json& out) const {
  check_alarm_list(out, "", alarms_, scenario_.expect);
  for (const auto& [name, e] : scenario_.expect.detectors) {
    std::size_t i = 0;
    while (scenario_.run.detectors[i].name != name) ++i;  // parse_expect checked the name
    check_alarm_list(out, "detectors." + name + ".", watch_[i].alarms, e);
  }
}

void ResultBuilder::check_extremes(json& out) const {
  const Expect& e = scenario_.expect;
  if (e.max_true_level) {
    const double m = steps_ == 0 ? 0.0 : *std::max_element(max_level_.begin(), max_level_.end());
    check(out, "max_true_level", m <= *e.max_true_level,
          "highest true level " + num(m) + ", limit " + num(*e.max_true_level));
  }
  if (e.overflow) {
    const bool happened = overflow_.has_value();
    std::string d = happened ? "tank " + std::to_string(overflow_->component + 1) +
                                   " overflowed at " + num(overflow_->t) + " s"
                             : "no overflow";
    check(out, "overflow", happened == *e.overflow,
          d + (*e.overflow ? ", expected an overflow" : ", expected none"));
  }
  if (const auto& m = e.max_tracking_error) {
    const bool ok = tracking_error_ <= m->value;
    check(out, "max_tracking_error", ok,
          tracking_seen_ ? "largest |" +
                               (tracked_state_ >= 0 ? "h" + std::to_string(tracked_state_ + 1)
                                                    : "y" + std::to_string(m->component + 1)) +
                               " - setpoint| after " + num(m->after) + " s is " +
                               num(tracking_error_) + ", limit " + num(m->value)
                         : "no step after " + num(m->after) + " s");
  }
  if (e.no_response) {
    const bool ok = (response_steps_ == 0) == *e.no_response;
    check(out, "no_response", ok,
          (response_steps_ == 0 ? std::string("the response never engaged")
                                : "the response engaged at " + num(*first_response_) + " s for " +
                                      std::to_string(response_steps_) + " steps") +
              (*e.no_response ? ", expected it never to" : ", expected it to"));
  }
  if (const auto& m = e.max_residual) {
    check(out, "max_residual", max_residual_ <= m->second,
          "largest residual after " + num(m->first) + " s is " + num(max_residual_) +
              (max_residual_t_ ? " (at " + num(*max_residual_t_) + " s)" : "") + ", limit " +
              num(m->second));
  }
}

bool ResultBuilder::ok() const {
  for (const auto& c : expectations())
    if (!c["ok"].get<bool>()) return false;
  return true;
}

json ResultBuilder::detectors_json() const {
  json detectors = json::array();
  for (std::size_t i = 0; i < watch_.size(); ++i) {
    const engine::DetectorSpec& spec = scenario_.run.detectors[i];
    const Watch& w = watch_[i];
    json list = json::array();
    for (const auto& a : w.alarms) list.push_back(alarm_json(a));
    const Detection d = w.tally.detection();
    detectors.push_back({{"name", spec.name},
                         {"type", detector_type_name(spec.type)},
                         {"residual", detector_residual_name(spec.residual)},
                         {"threshold", spec.threshold},
                         {"alarm_count", w.count},
                         {"alarms", list},
                         {"first_alarm", w.first ? json(w.first->t) : json(nullptr)},
                         {"detection_delay", d.delay ? json(*d.delay) : json(nullptr)},
                         {"false_alarms", d.false_alarms}});
  }
  return detectors;
}

RunOutcome ResultBuilder::outcome(bool ok) const {
  RunOutcome o;
  o.steps = steps_;
  o.failure = failure_;
  o.overflow = overflow_;
  for (double m : max_level_) o.max_true_level.push_back(steps_ ? m : 0.0);
  o.solver.median_ms = percentile(solve_ms_, 0.5);
  o.solver.p90_ms = percentile(solve_ms_, 0.9);
  o.solver.max_ms = solve_ms_.empty() ? 0.0 : *std::max_element(solve_ms_.begin(), solve_ms_.end());
  o.solver.mean_iterations =
      steps_ ? static_cast<double>(iterations_) / static_cast<double>(steps_) : 0.0;
  o.solver.failures = failures_;
  o.solver.slack_active_steps = slack_active_;
  o.primary = primary_.detection();
  for (const Watch& w : watch_) o.detectors.push_back(w.tally.detection());
  o.ok = ok;
  return o;
}

namespace {

json opt(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }

}  // namespace

json ResultBuilder::document(const RunOutcome& o, json expect) const {
  json r;
  r["name"] = scenario_.name;
  if (!scenario_.description.empty()) r["description"] = scenario_.description;
  r["steps"] = o.steps;
  r["dt"] = scenario_.run.plant.dt;
  json alarms = json::array();
  for (const auto& a : alarms_) alarms.push_back(alarm_json(a));
  r["alarms"] = alarms;
  r["first_alarm"] = opt(o.primary.first_alarm);
  r["detection_delay"] = opt(o.primary.delay);
  r["false_alarms"] = o.primary.false_alarms;
  r["max_true_level"] = o.max_true_level;
  r["overflow"] = o.overflow ? json{{"t", o.overflow->t},
                                    {"k", o.overflow->k},
                                    {"component", o.overflow->component},
                                    {"level", o.overflow->level}}
                             : json(nullptr);
  r["solver"] = {
      {"median_ms", o.solver.median_ms}, {"p90_ms", o.solver.p90_ms},
      {"max_ms", o.solver.max_ms},       {"mean_iterations", o.solver.mean_iterations},
      {"failures", o.solver.failures},   {"slack_active_steps", o.solver.slack_active_steps},
  };
  if (!watch_.empty()) r["detectors"] = detectors_json();
  if (scenario_.run.response.mode != engine::ResponseConfig::Mode::none || response_steps_ > 0)
    r["response"] = {
        {"steps", response_steps_},
        {"episodes", response_episodes_},
        {"first", first_response_ ? json(*first_response_)
                                  : json(nullptr)}};  // absent without watching detectors
  const bool channels =
      std::any_of(scenario_.run.attacks.begin(), scenario_.run.attacks.end(),
                  [](const engine::AttackConfig& a) { return engine::channel_effect(a.profile); });
  if (channels || sensor_lost_ + sensor_late_ + actuator_lost_ + actuator_late_ > 0)
    r["channel"] = {{"sensor", {{"lost", sensor_lost_}, {"late", sensor_late_}}},
                    {"actuator", {{"lost", actuator_lost_}, {"late", actuator_late_}}}};
  r["expect"] = std::move(expect);
  r["ok"] = o.ok;
  if (o.failure) r["failure"] = *o.failure;
  r["warnings"] = scenario_.warnings;
  return r;
}

RunResult ResultBuilder::result() const {
  json expect = expectations();
  bool ok = true;
  for (const auto& c : expect) ok = ok && c["ok"].get<bool>();
  RunResult out{outcome(ok), nullptr};
  out.document = document(out.outcome, std::move(expect));
  return out;
}

// ---- Checkpoints ------------------------------------------------------------------------------

namespace {

void save_alarm(engine::ByteWriter& w, const Alarm& a) {
  w.f64(a.t);
  w.i64(a.k);
  w.f64(a.statistic);
}

Alarm restore_alarm(engine::ByteReader& r) {
  Alarm a{};
  a.t = r.f64();
  a.k = r.i64();
  a.statistic = r.f64();
  return a;
}

void save_alarms(engine::ByteWriter& w, const std::vector<Alarm>& alarms) {
  w.u64(alarms.size());
  for (const Alarm& a : alarms) save_alarm(w, a);
}

std::vector<Alarm> restore_alarms(engine::ByteReader& r, std::size_t max) {
  std::vector<Alarm> out(r.length(max, 24));
  for (Alarm& a : out) a = restore_alarm(r);
  return out;
}

void save_optional(engine::ByteWriter& w, const std::optional<double>& v) {
  w.flag(v.has_value());
  w.f64(v.value_or(0.0));
}

std::optional<double> restore_optional(engine::ByteReader& r) {
  const bool has = r.flag();
  const double v = r.f64();
  return has ? std::optional<double>(v) : std::nullopt;
}

}  // namespace

void ResultBuilder::save(engine::ByteWriter& w) const {
  w.i64(steps_);
  save_alarms(w, alarms_);
  w.doubles(max_level_);
  w.flag(overflow_.has_value());
  const Overflow o = overflow_.value_or(Overflow{});
  w.f64(o.t);
  w.i64(o.k);
  w.i64(o.component);
  w.f64(o.level);
  for (long v : {iterations_, failures_, slack_active_}) w.i64(v);
  w.f64(tracking_error_);
  w.flag(tracking_seen_);
  w.f64(max_residual_);
  save_optional(w, max_residual_t_);
  w.flag(failure_.has_value());
  w.text(failure_.value_or(""));
  for (const Watch& x : watch_) {
    save_alarms(w, x.alarms);
    w.i64(x.count);
    w.i64(x.tally.false_alarms);
    w.flag(x.first.has_value());
    save_alarm(w, x.first.value_or(Alarm{}));
    save_optional(w, x.tally.detected_at);
  }
  w.i64(response_steps_);
  w.i64(response_episodes_);
  w.flag(last_response_);
  save_optional(w, first_response_);
  for (long v : {sensor_lost_, sensor_late_, actuator_lost_, actuator_late_}) w.i64(v);
}

void ResultBuilder::restore(engine::ByteReader& r) {
  steps_ = r.bounded(0, 1L << 50, "the steps of the result");
  alarms_ = restore_alarms(r, static_cast<std::size_t>(steps_));
  primary_ = AlarmTally(first_attack_);
  for (const Alarm& a : alarms_) primary_.alarm(a.t);
  r.doubles_into(max_level_.data(), max_level_.size());
  const bool overflowed = r.flag();
  Overflow o{};
  o.t = r.f64();
  o.k = r.i64();
  o.component =
      static_cast<int>(r.bounded(0, static_cast<long>(max_level_.size()) - 1, "a component"));
  o.level = r.f64();
  overflow_ = overflowed ? std::optional<Overflow>(o) : std::nullopt;
  for (long* v : {&iterations_, &failures_, &slack_active_}) *v = r.i64();
  tracking_error_ = r.f64();
  tracking_seen_ = r.flag();
  max_residual_ = r.f64();
  max_residual_t_ = restore_optional(r);
  const bool failed = r.flag();
  const std::string why = r.text();
  failure_ = failed ? std::optional<std::string>(why) : std::nullopt;
  for (Watch& x : watch_) {
    x.alarms = restore_alarms(r, limits::max_detector_alarms);
    x.count = r.i64();
    x.tally.false_alarms = r.i64();
    const bool first = r.flag();
    const Alarm a = restore_alarm(r);
    x.first = first ? std::optional<Alarm>(a) : std::nullopt;
    x.tally.first_alarm = first ? std::optional<double>(a.t) : std::nullopt;
    x.tally.detected_at = restore_optional(r);
  }
  response_steps_ = r.i64();
  response_episodes_ = r.i64();
  last_response_ = r.flag();
  first_response_ = restore_optional(r);
  for (long* v : {&sensor_lost_, &sensor_late_, &actuator_lost_, &actuator_late_})
    *v = r.bounded(0, steps_, "a channel's steps");
  solve_ms_.clear();
}

}  // namespace tubeguard::api
