// The scenario document of the contract (api/CONTRACT.md) as engine types.
//
// Parsing validates everything once; an invalid document raises ScenarioError, whose path
// names the offending field in JSON terms ("controller.horizon", "attacks[0].profile.slope").
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "api/error.hpp"
#include "api/external.hpp"
#include "engine/config.hpp"
#include "engine/model.hpp"

namespace tubeguard::api {

// what() is "path: message" (the message alone when the path is empty).
class ScenarioError : public Error {
 public:
  ScenarioError(const std::string& path, const std::string& message)
      : Error(ErrorKind::invalid, path, message, path.empty() ? message : path + ": " + message) {}
};

struct TrackingExpect {
  double after = 0.0;
  double value = 0.0;
  int component = 1;  // 0-based output; the plant's tracked output by default
};

// The checks of one detector's alarms.
struct AlarmExpect {
  std::optional<double> no_alarm_before;
  std::optional<std::pair<double, double>> alarm_between;
  std::optional<bool> no_alarm;
};

// Each present key is one check of the result.
struct Expect : AlarmExpect {
  std::optional<double> max_true_level;
  std::optional<bool> overflow;
  std::optional<TrackingExpect> max_tracking_error;
  // Extension: every residual r_k for t >= after stays <= value (the tube holds).
  std::optional<std::pair<double, double>> max_residual;  // (after, value)
  // Extension: the response never engaged (true) / engaged at least once (false).
  std::optional<bool> no_response;
  // Extension: the alarm checks of watching detectors, by name (in the order of detectors).
  std::vector<std::pair<std::string, AlarmExpect>> detectors;
};

// How fast a live session steps: a real-time factor (1 = one step per dt of wall time),
// as fast as possible, or only on explicit step commands.
struct Pace {
  enum Kind { realtime, max, manual } kind = realtime;
  double factor = 1.0;
};

// A plant's names and units, from its model, for what is drawn and described (the CSV keeps
// its numbered columns).
struct Label {
  std::string name, unit;
};
struct PlantLabels {
  std::vector<Label> states, outputs, inputs;
  std::vector<double> limits;  // per state: the safety limit (inf: none)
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
  std::vector<int> measured;          // the state each output reads
  PlantLabels labels;
  // plant.external: the plant is outside the process (a live session only).
  std::optional<ExternalConfig> external;
  // plant.recorded: the plant is a record's measurements, replayed (a run to completion).
  std::shared_ptr<const Record> recorded;
};

struct ParseOptions {
  bool require_duration = true;
  bool allow_pace = false;      // live sessions take a top-level "pace"
  bool allow_external = false;  // and may have a plant outside the process
  // Upper bound on steps, so that a hostile document cannot ask for a run without end.
  long max_steps = 10'000'000;
  // Upper bound on controller.horizon.
  int max_horizon = 500;
  // Upper bound on horizon x steps of a run to completion, the work it asks for (0: none).
  double max_work = 0.0;
};

// The finite ranges of the document's numbers (and of live commands): every number of a run
// stays finite within them, whatever the document asks. Units are the plant's own.
namespace limits {
// x0, setpoint, u_bounds and y_bounds, plant parameters, bias value, ramp limit, sine amplitude
// and phase, series values, expect.max_true_level: |v| <= magnitude. Ramp slope: per second.
inline constexpr double magnitude = 1e6;
// noise.sensor_std, detector.delta, expect tolerances: 0 <= v <= magnitude.
// Q, R, terminal_weight: 0 <= w <= weight; penalties and detector.threshold: 0 < w <= weight.
inline constexpr double weight = 1e12;
// controller.tube.radius.
inline constexpr double min_radius = 1e-9;
// Scale factor: |factor| <= max_factor.
inline constexpr double max_factor = 1e3;
// Sine period, in seconds.
inline constexpr double min_period = 1e-6;
inline constexpr double max_period = 1e9;
// Every time point (attack start and end, replay window, event at, expectation times), in
// seconds: 0 <= t <= max_time.
inline constexpr double max_time = 1e9;
// Solver settings: tol in (0, max_tol], mu_init in (0, max_mu_init].
inline constexpr double max_tol = 1.0;
inline constexpr double max_mu_init = 1e3;
// Watching detectors per scenario, and a chi2 detector's window in steps.
inline constexpr std::size_t max_detectors = 16;
inline constexpr long max_window = 10000;
// Alarms a result lists per watching detector (all are counted).
inline constexpr std::size_t max_detector_alarms = 1000;
// A campaign grid value, as JSON text (each is written into its runs' rows and summaries).
inline constexpr std::size_t max_grid_value_bytes = 1024;
}  // namespace limits

// Parses and validates a document; throws ScenarioError.
Scenario parse_scenario(const nlohmann::json& doc, const ParseOptions& options = {});
// Parses JSON text first, strictly (api/json_text.hpp: syntax errors are ScenarioErrors with an
// empty path, a repeated key names its path).
Scenario parse_scenario_text(std::string_view text, const ParseOptions& options = {});

// One attack object ({channel, index, start, end, profile}) of a plant of ny outputs (a sensor's
// index) and nu inputs (an actuator's); `path` prefixes error paths.
engine::AttackConfig parse_attack(const nlohmann::json& v, const std::string& path, int ny, int nu);
Pace parse_pace(const nlohmann::json& v, const std::string& path);
nlohmann::json pace_json(const Pace& pace);

// The names of detector types and residuals in the document.
const char* detector_type_name(engine::DetectorSpec::Type t);
const char* detector_residual_name(engine::DetectorSpec::Residual r);
// The name of a solver method in the document (controller.solver.method).
const char* solver_method_name(engine::SolverConfig::Method m);

// The names of the parameters that events (and the live API) may set.
std::vector<std::string> settable_parameters();
// Parses one parameter change ("controller.tube.radius": 0.02) for a plant of ny outputs.
engine::Setting parse_setting(const std::string& name, const nlohmann::json& value,
                              const std::string& path, int ny);

}  // namespace tubeguard::api
