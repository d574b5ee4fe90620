// The result of a run (contract: "Result"), built up sample by sample so that a live session
// can report its result so far.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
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

  const std::vector<Alarm>& alarms() const { return alarms_; }
  long steps() const { return steps_; }
  // Evaluates the expectations against what was added so far.
  nlohmann::json expectations() const;
  nlohmann::json to_json() const;
  bool ok() const;

 private:
  const Scenario& scenario_;
  std::optional<double> first_attack_;
  long steps_ = 0;
  std::vector<Alarm> alarms_;
  std::vector<double> max_level_, limit_;
  std::optional<Overflow> overflow_;
  std::vector<double> solve_ms_;
  long iterations_ = 0, failures_ = 0, slack_active_ = 0;
  double tracking_error_ = 0.0;  // max |h - setpoint| after expect.max_tracking_error.after
  bool tracking_seen_ = false;
  double max_residual_ = 0.0;  // after expect.max_residual's start
  std::optional<double> max_residual_t_;
};

}  // namespace tubeguard::api
