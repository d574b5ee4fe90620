// The scenario document of the contract (shared/contract/scenario.md) as engine types.
//
// Parsing validates everything once; an invalid document raises ScenarioError, whose path
// names the offending field in JSON terms ("controller.horizon", "attacks[0].profile.slope").
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "engine/config.hpp"
#include "engine/plant.hpp"

namespace tubeguard::api {

class ScenarioError : public std::runtime_error {
 public:
  ScenarioError(std::string path, std::string message)
      : std::runtime_error(path.empty() ? message : path + ": " + message),
        path_(std::move(path)),
        message_(std::move(message)) {}
  const std::string& path() const { return path_; }
  const std::string& message() const { return message_; }

 private:
  std::string path_, message_;
};

struct TrackingExpect {
  double after = 0.0;
  double value = 0.0;
  int component = 1;  // 0-based output; the plant's tracked output by default
};

// Each present key is one check of the result.
struct Expect {
  std::optional<double> no_alarm_before;
  std::optional<std::pair<double, double>> alarm_between;
  std::optional<bool> no_alarm;
  std::optional<double> max_true_level;
  std::optional<bool> overflow;
  std::optional<TrackingExpect> max_tracking_error;
  // Extension: every residual r_k for t >= after stays <= value (the tube holds).
  std::optional<std::pair<double, double>> max_residual;  // (after, value)
};

// How fast a live session steps: a real-time factor (1 = one step per dt of wall time),
// as fast as possible, or only on explicit step commands.
struct Pace {
  enum Kind { realtime, max, manual } kind = realtime;
  double factor = 1.0;
};

struct Scenario {
  std::string name;
  std::string description;
  engine::RunConfig run;
  std::optional<double> duration;  // required for a run to completion
  long steps = 0;                  // duration / dt, rounded to nearest (0 if open-ended)
  Expect expect;
  std::vector<std::string> warnings;  // valid but suspicious settings
  Pace pace;                          // live sessions only
};

struct ParseOptions {
  bool require_duration = true;
  bool allow_pace = false;  // live sessions take a top-level "pace"
  // Upper bound on steps, so that a hostile document cannot ask for a run without end.
  long max_steps = 10'000'000;
};

// Parses and validates a document; throws ScenarioError.
Scenario parse_scenario(const nlohmann::json& doc, const ParseOptions& options = {});
// Parses JSON text first (syntax errors are ScenarioErrors with an empty path).
Scenario parse_scenario_text(const std::string& text, const ParseOptions& options = {});

// One attack object ({channel, index, start, end, profile}); `path` prefixes error paths.
engine::AttackConfig parse_attack(const nlohmann::json& v, const std::string& path, int nx, int nu);
Pace parse_pace(const nlohmann::json& v, const std::string& path);
nlohmann::json pace_json(const Pace& pace);

// The names of the parameters that events (and the live API) may set.
std::vector<std::string> settable_parameters();
// Parses one parameter change ("controller.tube.radius": 0.02) for a plant of nx outputs.
engine::Setting parse_setting(const std::string& name, const nlohmann::json& value,
                              const std::string& path, int nx);

}  // namespace tubeguard::api
