#include "campaign/settings.hpp"

#include <algorithm>
#include <cmath>

#include "api/validate.hpp"
#include "engine/detector.hpp"

namespace tubeguard::campaign {

using api::validate::fail;
using api::validate::join;
using nlohmann::json;
namespace limits = api::limits;

namespace {

// The parameters a sweep may set, for each kind of detector, and their ranges.
struct SweepKey {
  const char* name;
  double lo, hi;
  bool open_lo, integer;
};
constexpr SweepKey kDelta{"delta", 0.0, limits::magnitude, false, false};
constexpr SweepKey kThreshold{"threshold", 0.0, limits::weight, true, false};
constexpr SweepKey kWindow{"window", 1.0, static_cast<double>(limits::max_window), false, true};
constexpr SweepKey kLambda{"lambda", 0.0, 1.0, true, false};

std::vector<SweepKey> sweep_keys(const DetectorSetting& d) {
  using Type = engine::DetectorSpec::Type;
  switch (d.spec.type) {
    case Type::cusum:
      return {kDelta, kThreshold};
    case Type::chi2:
      return {kThreshold, kWindow};
    case Type::ewma:
      return {kLambda, kThreshold};
    case Type::stateless:
      break;
  }
  return {kThreshold};
}

double sweep_value(const json& v, const SweepKey& k, const std::string& path) {
  const std::string range =
      std::string(k.open_lo ? "(" : "[") + std::to_string(k.lo) + ", " + std::to_string(k.hi) + "]";
  if (!v.is_number()) fail(path, "must be a number in " + range);
  const double x = v.get<double>();
  if (!std::isfinite(x) || x > k.hi || x < k.lo || (k.open_lo && x <= k.lo))
    fail(path, "must be in " + range);
  if (k.integer && x != std::floor(x)) fail(path, "must be an integer");
  return x;
}

// The lists of one detector's sweep, in the order of their keys.
std::vector<std::pair<std::string, std::vector<double>>> sweep_lists(const DetectorSetting& base,
                                                                     const json& sweep,
                                                                     const std::string& path) {
  if (!sweep.is_object() || sweep.empty()) fail(path, "must be an object of parameter: [values]");
  const std::vector<SweepKey> keys = sweep_keys(base);
  std::vector<std::pair<std::string, std::vector<double>>> lists;
  for (const auto& [key, values] : sweep.items()) {
    const auto k = std::find_if(keys.begin(), keys.end(),
                                [&key = key](const SweepKey& s) { return key == s.name; });
    std::string allowed;
    for (const SweepKey& s : keys) allowed += (allowed.empty() ? "" : ", ") + std::string(s.name);
    const std::string at = join(path, key);
    if (k == keys.end())
      fail(at, "is not a parameter of this detector (" + allowed + " may be swept)");
    if (!values.is_array() || values.empty() || values.size() > 256)
      fail(at, "must be a list of 1 to 256 numbers");
    std::vector<double> xs;
    for (std::size_t i = 0; i < values.size(); ++i)
      xs.push_back(sweep_value(values[i], *k, at + "[" + std::to_string(i) + "]"));
    lists.emplace_back(key, std::move(xs));
  }
  return lists;
}

// The settings of one detector's sweep: the product of its lists, the last key fastest.
void add_sweep(std::vector<DetectorSetting>& out, const DetectorSetting& base, const json& sweep,
               const std::string& path) {
  const auto lists = sweep_lists(base, sweep, path);
  std::size_t total = 1;
  for (const auto& l : lists) total *= l.second.size();
  if (total > 1024) fail(path, "sweeps more than 1024 settings");
  for (std::size_t n = 0; n < total; ++n) {
    DetectorSetting s = base;
    s.label = base.detector + "#" + std::to_string(n + 1);
    std::size_t rest = n;
    std::vector<std::pair<std::string, double>> params(lists.size());
    for (std::size_t a = lists.size(); a-- > 0;) {
      const auto& [key, xs] = lists[a];
      params[a] = {key, xs[rest % xs.size()]};
      rest /= xs.size();
    }
    for (const auto& [key, v] : params) apply_param(s.spec, key, v);
    s.params = std::move(params);
    out.push_back(std::move(s));
  }
}

std::vector<DetectorSetting> configured_settings(const api::Scenario& base) {
  DetectorSetting primary;
  primary.label = primary.detector = "primary";
  primary.spec = engine::primary_detector(base.run.detector);
  std::vector<DetectorSetting> configured{primary};
  for (std::size_t i = 0; i < base.run.detectors.size(); ++i) {
    const engine::DetectorSpec& d = base.run.detectors[i];
    if (d.name == "primary")
      fail("base.detectors[" + std::to_string(i) + "].name",
           "\"primary\" names the scenario's own detector in a campaign");
    DetectorSetting s;
    s.label = s.detector = d.name;
    s.watch = static_cast<int>(i);
    s.spec = d;
    configured.push_back(std::move(s));
  }
  return configured;
}

// A sweep must name a detector, and one whose alarms do not feed back into the loop.
void check_sweeps(const json& sweeps, const std::vector<DetectorSetting>& configured,
                  const SweepBounds& bounds) {
  if (!sweeps.is_object()) fail("sweeps", "must be an object of detector: {parameter: [values]}");
  for (const auto& [name, _] : sweeps.items()) {
    if (std::none_of(configured.begin(), configured.end(),
                     [&name = name](const DetectorSetting& s) { return s.detector == name; }))
      fail("sweeps." + name, "no such detector (\"primary\" or a name of the base's detectors)");
  }
  for (const auto& [name, _] : sweeps.items())
    if (bounds.triggers.count(name))
      fail("sweeps." + name,
           (name == "primary" ? std::string("the primary detector") : "the detector " + name) +
               " drives the response (response.trigger): its alarms feed back into the loop, "
               "so its parameters cannot be swept on recorded residuals");
  if (sweeps.contains("primary") && bounds.events_set_detector)
    fail("sweeps.primary", "the scenario's events change the detector's parameters");
}

}  // namespace

void apply_param(engine::DetectorSpec& spec, const std::string& key, double v) {
  if (key == "delta") spec.delta = v;
  if (key == "threshold") spec.threshold = v;
  if (key == "window") spec.window = static_cast<int>(v);
  if (key == "lambda") spec.lambda = v;
}

std::vector<DetectorSetting> parse_settings(const json* sweeps, const api::Scenario& base,
                                            const SweepBounds& bounds, std::size_t max_settings) {
  const std::vector<DetectorSetting> configured = configured_settings(base);
  if (sweeps) check_sweeps(*sweeps, configured, bounds);
  std::vector<DetectorSetting> out;
  for (const DetectorSetting& c : configured) {
    out.push_back(c);
    if (sweeps && sweeps->contains(c.detector))
      add_sweep(out, c, (*sweeps)[c.detector], "sweeps." + c.detector);
  }
  if (out.size() > max_settings)
    fail("sweeps", "more than " + std::to_string(max_settings) + " detector settings in all");
  return out;
}

}  // namespace tubeguard::campaign
