// The result of a run (contract: "Result"), built up sample by sample so that a live session
// can report its result so far.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "api/scenario.hpp"
#include "engine/session.hpp"

namespace tubeguard::api {

struct Alarm {
  double t;
  long k;
  double statistic;
};

// An alarm as the contract writes it everywhere: the result's, a detector's, GET alarms, the
// "alarm" event.
nlohmann::json alarm_json(const Alarm& a);

struct Overflow {
  double t;
  long k;
  int component;
  double level;
};

// What a detector's alarms say of the attacks (the result's first_alarm, detection_delay and
// false_alarms; a campaign's per-setting columns).
struct Detection {
  std::optional<double> first_alarm;  // any alarm
  std::optional<double> delay;        // first alarm at or after the attack's start, minus it
  long false_alarms = 0;              // alarms before the attack's start (all, without one)

  bool operator==(const Detection&) const = default;
};

// The q-quantile of v, interpolated linearly between the nearest two of its sorted values, 0 when
// empty: the result's solver median and p90, a campaign's delay median and p90, the benches'.
double percentile(std::vector<double> v, double q);

// The start of the run's earliest value attack (the earliest channel effect's when it has none);
// none without attacks.
std::optional<double> first_attack(const engine::RunConfig& run);
// t is before the attack (every t of a run without one).
inline bool before_attack(const std::optional<double>& first_attack, double t) {
  return !first_attack || t < *first_attack - engine::kTimeTolerance;
}

// The one rule every count of alarms follows: an alarm at or after the earliest attack's start
// (within engine::kTimeTolerance) detects it, the first such giving the delay (to 1e-9 s); any
// other alarm is a false one.
struct AlarmTally {
  AlarmTally() = default;
  explicit AlarmTally(std::optional<double> first) : first_attack(first) {}

  std::optional<double> first_attack;
  std::optional<double> first_alarm;
  std::optional<double> detected_at;  // the first alarm at or after the attack
  long false_alarms = 0;

  void alarm(double t);
  bool before_attack(double t) const { return api::before_attack(first_attack, t); }
  Detection detection() const;
};

struct SolverStats {
  double median_ms = 0.0, p90_ms = 0.0, max_ms = 0.0;  // wall clock
  double mean_iterations = 0.0;
  long failures = 0, slack_active_steps = 0;
};

// A result's numbers, typed: what the result document says of the run, for callers that act on
// it (a campaign's record, the exit status of `tubeguard run`).
struct RunOutcome {
  long steps = 0;
  std::optional<std::string> failure;  // why the run ended early
  std::optional<Overflow> overflow;
  std::vector<double> max_true_level;  // per state (0 before the first step)
  SolverStats solver;
  Detection primary;                 // the primary detector's alarms
  std::vector<Detection> detectors;  // each watching detector's
  bool ok = true;                    // every expectation met
};

struct RunResult {
  RunOutcome outcome;
  nlohmann::json document;  // the contract's result
};

class ResultBuilder {
 public:
  ResultBuilder(const Scenario& scenario, const engine::Plant& plant);

  void add(const engine::Sample& s);
  // The run stopped before its end for `why`: the result says so ("failure", and a failed
  // check "run") and is not ok. The first reason is kept.
  void fail(const std::string& why);

  const std::vector<Alarm>& alarms() const { return alarms_; }
  long steps() const { return steps_; }
  // Evaluates the expectations against what was added so far, plus two checks of the run
  // itself: "solver" fails when every solve failed, "run" when the run failed.
  nlohmann::json expectations() const;
  RunResult result() const;
  nlohmann::json to_json() const { return result().document; }
  bool ok() const;

  // Everything added so far but the solve times (wall-clock numbers, not a function of the
  // document): a builder restored from it goes on as the saved one would, but its solver
  // median_ms, p90_ms and max_ms count only the solves added after restore().
  void save(engine::ByteWriter& w) const;
  void restore(engine::ByteReader& r);

 private:
  // The expectations on the alarms, then on the largest values seen (in expectations' order).
  void check_alarms(nlohmann::json& out) const;
  void check_extremes(nlohmann::json& out) const;
  void add_detectors(const engine::Sample& s);
  void add_response(const engine::Sample& s);
  void add_channels(const engine::Sample& s);
  nlohmann::json detectors_json() const;
  RunOutcome outcome(bool ok) const;
  nlohmann::json document(const RunOutcome& o, nlohmann::json expect) const;

  const Scenario& scenario_;
  std::optional<double> first_attack_;
  long steps_ = 0;
  std::vector<Alarm> alarms_;
  AlarmTally primary_;  // of alarms_
  std::vector<double> max_level_, limit_;
  std::optional<Overflow> overflow_;
  std::vector<double> solve_ms_;
  long iterations_ = 0, failures_ = 0, slack_active_ = 0;
  double tracking_error_ = 0.0;  // max |h - setpoint| after expect.max_tracking_error.after
  int tracked_state_ = 0;        // the state that output (its component) measures, -1: computed
  const engine::Plant* plant_;   // of the computed one
  bool tracking_seen_ = false;
  double max_residual_ = 0.0;  // after expect.max_residual's start
  std::optional<double> max_residual_t_;
  std::optional<std::string> failure_;
  // What each watching detector raised.
  struct Watch {
    std::vector<Alarm> alarms;  // the first limits::max_detector_alarms
    long count = 0;
    std::optional<Alarm> first;
    AlarmTally tally;
  };
  std::vector<Watch> watch_;
  // The response: steps run from the model, how many times it engaged, and when first.
  long response_steps_ = 0, response_episodes_ = 0;
  bool last_response_ = false;
  // The channels' steps: without a packet, and with a late one (sensor, then actuator path).
  long sensor_lost_ = 0, sensor_late_ = 0, actuator_lost_ = 0, actuator_late_ = 0;
  std::optional<double> first_response_;
};

}  // namespace tubeguard::api
