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

struct Overflow {
  double t;
  long k;
  int component;
  double level;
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
  nlohmann::json to_json() const;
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
  nlohmann::json detectors_json() const;

  const Scenario& scenario_;
  std::optional<double> first_attack_;
  long steps_ = 0;
  std::vector<Alarm> alarms_;
  std::vector<double> max_level_, limit_;
  std::optional<Overflow> overflow_;
  std::vector<double> solve_ms_;
  long iterations_ = 0, failures_ = 0, slack_active_ = 0;
  double tracking_error_ = 0.0;  // max |h - setpoint| after expect.max_tracking_error.after
  int tracked_state_ = 0;        // the state that output (its component) measures
  bool tracking_seen_ = false;
  double max_residual_ = 0.0;  // after expect.max_residual's start
  std::optional<double> max_residual_t_;
  std::optional<std::string> failure_;
  // What each watching detector raised.
  struct Watch {
    std::vector<Alarm> alarms;  // the first limits::max_detector_alarms
    long count = 0, false_alarms = 0;
    std::optional<Alarm> first;
    std::optional<double> first_after_attack;
  };
  std::vector<Watch> watch_;
  // The response: steps run from the model, how many times it engaged, and when first.
  long response_steps_ = 0, response_episodes_ = 0;
  bool last_response_ = false;
  std::optional<double> first_response_;
};

}  // namespace tubeguard::api
