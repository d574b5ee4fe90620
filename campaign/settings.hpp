// The detector settings a campaign reports on: each detector as the scenario configures it, then
// the combinations of its sweep ("sweeps": {detector: {parameter: [values]}}).
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "api/scenario.hpp"
#include "engine/config.hpp"

namespace tubeguard::campaign {

// One detector setting whose alarms every run reports: a detector as the scenario configures it,
// or one combination of a sweep of its parameters.
struct DetectorSetting {
  std::string label;     // "primary", "primary#2", NAME, "NAME#3" (#k: the k-th swept setting)
  std::string detector;  // "primary" (the scenario's `detector`) or a watching detector's name
  int watch = -1;        // index into RunConfig::detectors; -1 for the primary detector
  std::vector<std::pair<std::string, double>> params;  // the swept values; empty as configured
  engine::DetectorSpec spec;  // the whole setting (the primary: engine::primary_detector)
};

// What every grid point's scenario says that limits the sweeps.
struct SweepBounds {
  // The detectors whose alarms some point's response follows: "primary" (the scenario's own)
  // or a watching detector's name.
  std::set<std::string> triggers;
  bool events_set_detector = false;  // some point's events change the primary detector
};

// The configured detectors of `base`, each followed by its sweep's settings; throws
// ScenarioError naming the field ("sweeps.primary.delta").
std::vector<DetectorSetting> parse_settings(const nlohmann::json* sweeps, const api::Scenario& base,
                                            const SweepBounds& bounds, std::size_t max_settings);

// Sets a swept parameter ("delta", "threshold", "window", "lambda") of a detector.
void apply_param(engine::DetectorSpec& spec, const std::string& key, double v);

}  // namespace tubeguard::campaign
