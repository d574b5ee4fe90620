#include "api/campaign.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "api/json_text.hpp"
#include "api/result.hpp"
#include "engine/detector.hpp"
#include "engine/session.hpp"

namespace tubeguard::api {

using engine::kTimeTolerance;
using nlohmann::json;

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& message) {
  throw ScenarioError(path, message);
}

std::string quoted(const std::string& s) { return "\"" + safe_excerpt(s, 120) + "\""; }

std::string axis_path(const std::string& path) { return "grid[" + quoted(path) + "]"; }

// ---- JSON paths of scenario fields ------------------------------------------------------------

struct Step {
  std::string key;  // empty for an index
  std::size_t index = 0;
};

// "attacks[0].profile.slope" -> attacks, [0], profile, slope; nothing else is a path.
std::vector<Step> split_path(const std::string& path, const std::string& where) {
  std::vector<Step> steps;
  std::size_t i = 0;
  const auto bad = [&](const char* why) { fail(where, std::string("not a field path: ") + why); };
  if (path.empty() || utf8_length(path) > 200) bad("empty or longer than 200 characters");
  while (i < path.size()) {
    std::size_t j = i;
    while (j < path.size() && (std::isalnum(static_cast<unsigned char>(path[j])) || path[j] == '_'))
      ++j;
    if (j == i) bad("a key must be letters, digits and _");
    steps.push_back({path.substr(i, j - i), 0});
    i = j;
    while (i < path.size() && path[i] == '[') {
      std::size_t n = 0;
      const auto r = std::from_chars(path.data() + i + 1, path.data() + path.size(), n);
      if (r.ec != std::errc() || r.ptr == path.data() + path.size() || *r.ptr != ']' || n > 9999)
        bad("an index is [digits]");
      steps.push_back({"", n});
      i = static_cast<std::size_t>(r.ptr - path.data()) + 1;
    }
    if (i < path.size()) {
      if (path[i] != '.' || i + 1 == path.size()) bad("keys are joined by '.'");
      ++i;
    }
  }
  return steps;
}

std::string joined(const std::string& a, const char* sep, const std::string& b) {
  std::string out = a;
  if (!out.empty()) out += sep;
  out += b;
  return out;
}

// One step of set_path into an object: its member `key`, made when the base leaves out an
// object on the way ({} means its defaults).
json* member(json* at, const std::string& key, bool make, std::string& walked,
             const std::string& where) {
  if (!at->is_object()) fail(where, (walked.empty() ? "the base" : walked) + " is not an object");
  walked = joined(walked, ".", key);
  if (make && !at->contains(key)) (*at)[key] = json::object();
  return &(*at)[key];
}

// Sets the field at `steps` of doc to v: every object and array on the way must exist, the last
// key may be new (a field the base leaves at its default).
void set_path(json& doc, const std::vector<Step>& steps, const json& v, const std::string& where) {
  json* at = &doc;
  std::string walked;
  for (std::size_t s = 0; s < steps.size(); ++s) {
    const Step& st = steps[s];
    const bool last = s + 1 == steps.size();
    if (!st.key.empty()) {
      // An array on the way must be in the base: its elements' shape is the document's.
      const bool next_is_index = !last && steps[s + 1].key.empty();
      if (next_is_index && at->is_object() && !at->contains(st.key))
        fail(where, joined(walked, ".", st.key) + " is not in the base scenario");
      at = member(at, st.key, !last, walked, where);
      continue;
    }
    walked += "[";
    walked += std::to_string(st.index);
    walked += "]";
    if (!at->is_array() || st.index >= at->size())
      fail(where, walked + " is not in the base scenario");
    at = &(*at)[st.index];
  }
  *at = v;
}

// ---- the document -----------------------------------------------------------------------------

const json& object_of(const json& v, const std::string& path,
                      std::initializer_list<const char*> keys) {
  if (!v.is_object()) fail(path, "must be an object");
  for (const auto& item : v.items()) {
    const std::string& k = item.key();
    if (std::none_of(keys.begin(), keys.end(), [&k](const char* x) { return k == x; }))
      fail(joined(path, ".", k), "unknown key");
  }
  return v;
}

long integer_in(const json& v, const std::string& path, long lo, long hi) {
  if (!v.is_number_integer() && !v.is_number_unsigned())
    fail(path, "must be an integer from " + std::to_string(lo) + " to " + std::to_string(hi));
  if (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(hi))
    fail(path, "must be at most " + std::to_string(hi));
  const long n = v.get<long>();
  if (n < lo || n > hi)
    fail(path, "must be an integer from " + std::to_string(lo) + " to " + std::to_string(hi));
  return n;
}

constexpr long kMaxSeed = 1L << 53;

std::vector<std::uint64_t> parse_seeds(const json* v, long max_runs) {
  if (!v) return {0};
  std::vector<std::uint64_t> seeds;
  if (v->is_array()) {
    if (v->empty() || static_cast<long>(v->size()) > max_runs)
      fail("seeds", "must list from 1 to " + std::to_string(max_runs) + " seeds");
    for (std::size_t i = 0; i < v->size(); ++i)
      seeds.push_back(static_cast<std::uint64_t>(
          integer_in((*v)[i], "seeds[" + std::to_string(i) + "]", 0, kMaxSeed)));
    return seeds;
  }
  if (!v->is_object()) fail("seeds", "must be {\"from\": N, \"count\": M} or a list of seeds");
  const json& o = object_of(*v, "seeds", {"from", "count"});
  if (!o.contains("from")) fail("seeds.from", "is required");
  if (!o.contains("count")) fail("seeds.count", "is required");
  const long from = integer_in(o["from"], "seeds.from", 0, kMaxSeed);
  const long count = integer_in(o["count"], "seeds.count", 1, max_runs);
  if (from + count - 1 > kMaxSeed) fail("seeds.count", "runs past the largest seed, 2^53");
  for (long i = 0; i < count; ++i) seeds.push_back(static_cast<std::uint64_t>(from + i));
  return seeds;
}

std::vector<CampaignAxis> parse_grid(const json* v) {
  std::vector<CampaignAxis> grid;
  if (!v) return grid;
  if (!v->is_object()) fail("grid", "must be an object of \"field.path\": [values]");
  if (v->size() > 8) fail("grid", "may have at most 8 axes");
  for (const auto& [path, values] : v->items()) {
    const std::string where = axis_path(path);
    split_path(path, where);
    if (path == "noise.seed") fail(where, "seeds are set by \"seeds\", not the grid");
    if (path == "name") fail(where, "the runs' names are the campaign's");
    if (!values.is_array() || values.empty() || values.size() > 1000)
      fail(where, "must be a list of 1 to 1000 values");
    // Every value is written into each of its runs' rows and its points' summaries.
    for (std::size_t i = 0; i < values.size(); ++i)
      if (values[i].dump().size() > limits::max_grid_value_bytes)
        fail(where + "[" + std::to_string(i) + "]",
             "is longer than " + std::to_string(limits::max_grid_value_bytes) + " bytes as JSON");
    grid.push_back({path, std::vector<json>(values.begin(), values.end())});
  }
  return grid;
}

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

void apply_param(engine::DetectorSpec& spec, const std::string& key, double v) {
  if (key == "delta") spec.delta = v;
  if (key == "threshold") spec.threshold = v;
  if (key == "window") spec.window = static_cast<int>(v);
  if (key == "lambda") spec.lambda = v;
}

// The settings of one detector's sweep: the product of its lists, the last key fastest.
void add_sweep(std::vector<DetectorSetting>& out, const DetectorSetting& base, const json& sweep,
               const std::string& path) {
  if (!sweep.is_object() || sweep.empty()) fail(path, "must be an object of parameter: [values]");
  const std::vector<SweepKey> keys = sweep_keys(base);
  std::vector<std::pair<std::string, std::vector<double>>> lists;
  for (const auto& [key, values] : sweep.items()) {
    const auto k = std::find_if(keys.begin(), keys.end(),
                                [&key = key](const SweepKey& s) { return key == s.name; });
    std::string allowed;
    for (const SweepKey& s : keys) allowed = joined(allowed, ", ", s.name);
    const std::string at = joined(path, ".", key);
    if (k == keys.end())
      fail(at, "is not a parameter of this detector (" + allowed + " may be swept)");
    if (!values.is_array() || values.empty() || values.size() > 256)
      fail(at, "must be a list of 1 to 256 numbers");
    std::vector<double> xs;
    for (std::size_t i = 0; i < values.size(); ++i)
      xs.push_back(sweep_value(values[i], *k, at + "[" + std::to_string(i) + "]"));
    lists.emplace_back(key, std::move(xs));
  }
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

DetectorSetting primary_setting(const engine::RunConfig& run) {
  DetectorSetting p;
  p.label = p.detector = "primary";
  p.spec.name = "primary";
  p.spec.type = engine::DetectorSpec::Type::cusum;
  p.spec.residual = engine::DetectorSpec::Residual::tube;
  p.spec.delta = run.detector.delta;
  p.spec.threshold = run.detector.threshold;
  return p;
}

// What validating every grid point found that the rest of the parse needs.
struct PointFacts {
  double total_steps = 0.0;  // of every run
  // The detectors whose alarms some point's response follows: "primary" (the scenario's own)
  // or a watching detector's name.
  std::set<std::string> triggers;
  bool sets_detector = false;  // some point's events change the primary detector
};

void add_triggers(const engine::RunConfig& run, std::set<std::string>& out) {
  if (run.response.mode == engine::ResponseConfig::Mode::none) return;
  if (run.response.trigger_primary) out.insert("primary");
  for (int i : run.response.trigger_detectors)
    out.insert(run.detectors[static_cast<std::size_t>(i)].name);
}

bool sets_detector(const engine::RunConfig& run) {
  for (const auto& e : run.events)
    for (const auto& s : e.set)
      if (s.param == engine::Param::detector_delta || s.param == engine::Param::detector_threshold)
        return true;
  return false;
}

// The configured detectors, each followed by its sweep's settings.
std::vector<DetectorSetting> parse_settings(const json* sweeps, const Scenario& base,
                                            const PointFacts& points, std::size_t max_settings) {
  std::vector<DetectorSetting> configured{primary_setting(base.run)};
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
  if (sweeps && !sweeps->is_object())
    fail("sweeps", "must be an object of detector: {parameter: [values]}");
  if (sweeps)
    for (const auto& [name, _] : sweeps->items()) {
      if (std::none_of(configured.begin(), configured.end(),
                       [&name = name](const DetectorSetting& s) { return s.detector == name; }))
        fail("sweeps." + name, "no such detector (\"primary\" or a name of the base's detectors)");
    }
  if (sweeps)
    for (const auto& [name, _] : sweeps->items())
      if (points.triggers.count(name))
        fail("sweeps." + name,
             (name == "primary" ? std::string("the primary detector") : "the detector " + name) +
                 " drives the response (response.trigger): its alarms feed back into the loop, "
                 "so its parameters cannot be swept on recorded residuals");
  if (sweeps && sweeps->contains("primary") && points.sets_detector)
    fail("sweeps.primary", "the scenario's events change the detector's parameters");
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

// What a bad point's scenario error names: the axis whose value it is about, else the base.
[[noreturn]] void point_error(const Campaign& c, long p, const ScenarioError& e) {
  const std::vector<json> values = c.point_values(p);
  std::size_t rest = static_cast<std::size_t>(p);
  std::vector<std::size_t> at(c.grid.size());
  for (std::size_t a = c.grid.size(); a-- > 0;) {
    at[a] = rest % c.grid[a].values.size();
    rest /= c.grid[a].values.size();
  }
  for (std::size_t a = 0; a < c.grid.size(); ++a) {
    const std::string& path = c.grid[a].path;
    if (e.path() == path || e.path().rfind(path + ".", 0) == 0 ||
        e.path().rfind(path + "[", 0) == 0)
      fail(axis_path(path) + "[" + std::to_string(at[a]) + "]", e.what());
  }
  if (c.grid.empty()) fail(e.path().empty() ? "base" : "base." + e.path(), e.message());
  fail(e.path().empty() ? "base" : "base." + e.path(),
       e.message() + " (at grid point " + std::to_string(p) + ")");
}

json point_document(const Campaign& c, long p) {
  json doc = c.base;
  const std::vector<json> values = c.point_values(p);
  for (std::size_t a = 0; a < c.grid.size(); ++a)
    set_path(doc, split_path(c.grid[a].path, axis_path(c.grid[a].path)), values[a],
             axis_path(c.grid[a].path));
  return doc;
}

}  // namespace

long Campaign::points() const {
  long n = 1;
  for (const auto& a : grid) n *= static_cast<long>(a.values.size());
  return n;
}

std::vector<json> Campaign::point_values(long p) const {
  std::vector<json> v(grid.size());
  for (std::size_t a = grid.size(); a-- > 0;) {
    const auto n = static_cast<long>(grid[a].values.size());
    v[a] = grid[a].values[static_cast<std::size_t>(p % n)];
    p /= n;
  }
  return v;
}

json run_document(const Campaign& c, long index) {
  json doc = point_document(c, c.point_of(index));
  if (!doc.contains("noise") || !doc["noise"].is_object()) doc["noise"] = json::object();
  doc["noise"]["seed"] = c.seed_of(index);
  return doc;
}

namespace {

json read_base(const json& o, const CampaignOptions& options) {
  if (!o.contains("base")) fail("base", "is required: a scenario, or the path of one");
  const json& b = o["base"];
  if (b.is_string()) {
    if (!options.load_base) fail("base", "must be a scenario object here, not a path");
    json loaded = options.load_base(b.get<std::string>());
    if (!loaded.is_object()) fail("base", "must be a scenario object");
    return loaded;
  }
  if (!b.is_object()) fail("base", "must be a scenario object");
  return b;
}

Scenario parse_base(const Campaign& c, const CampaignOptions& options) {
  try {
    return parse_scenario(c.base, options.scenario);
  } catch (const ScenarioError& e) {
    fail(e.path().empty() ? "base" : "base." + e.path(), e.message());
  }
}

// Every point's scenario, checked before anything runs (the seeds change nothing but noise);
// returns the steps of every run together.
PointFacts check_points(Campaign& c, const Scenario& base, const CampaignOptions& options) {
  // Each point's scenario is parsed from its own copy of the base: bound that work (and the
  // memory it passes through) by the base's size, not the points' count alone.
  const double base_bytes = static_cast<double>(c.base.dump().size());
  if (options.max_validation_bytes > 0 &&
      base_bytes * static_cast<double>(c.points()) > options.max_validation_bytes)
    fail(c.grid.empty() ? "base" : "grid",
         std::to_string(c.points()) + " grid points over a base of " +
             std::to_string(static_cast<long long>(base_bytes)) + " bytes: more than " +
             std::to_string(static_cast<long long>(options.max_validation_bytes)) +
             " bytes of scenarios to check (fewer points, or a smaller base)");
  PointFacts facts;
  for (long p = 0; p < c.points(); ++p) {
    const json doc = point_document(c, p);  // a path not in the base names its axis
    std::optional<Scenario> point;
    try {
      point.emplace(parse_scenario(doc, options.scenario));
    } catch (const ScenarioError& e) {
      point_error(c, p, e);
    }
    facts.total_steps += static_cast<double>(point->steps) * static_cast<double>(c.seeds.size());
    c.process_exclusive |= point->run.controller.solver.process_exclusive();
    add_triggers(point->run, facts.triggers);
    facts.sets_detector |= sets_detector(point->run);
    if (point->run.plant.model != base.run.plant.model ||
        point->run.detectors.size() != base.run.detectors.size())
      fail(c.grid.empty() ? "grid" : axis_path(c.grid.front().path),
           "every grid point must keep the base's plant and detectors");
  }
  if (options.max_total_steps > 0 &&
      facts.total_steps > static_cast<double>(options.max_total_steps))
    fail("seeds", "asks for " + std::to_string(static_cast<long long>(facts.total_steps)) +
                      " steps in all, more than " + std::to_string(options.max_total_steps));
  return facts;
}

}  // namespace

Campaign parse_campaign(const json& doc, const CampaignOptions& options) {
  const json& o = object_of(doc, "", {"name", "description", "base", "grid", "seeds", "sweeps"});
  Campaign c;
  if (!o.contains("name") || !o["name"].is_string() || o["name"].get<std::string>().empty() ||
      utf8_length(o["name"].get<std::string>()) > 200)
    fail("name", "is required: a string of 1 to 200 characters");
  c.name = o["name"].get<std::string>();
  c.base = read_base(o, options);
  c.grid = parse_grid(o.contains("grid") ? &o["grid"] : nullptr);
  c.seeds = parse_seeds(o.contains("seeds") ? &o["seeds"] : nullptr, options.max_runs);
  double runs = static_cast<double>(c.seeds.size());
  for (const auto& a : c.grid) runs *= static_cast<double>(a.values.size());
  if (runs > static_cast<double>(options.max_runs))
    fail(o.contains("grid") ? "grid" : "seeds",
         "asks for " + std::to_string(static_cast<long long>(runs)) + " runs, more than " +
             std::to_string(options.max_runs));
  const Scenario base = parse_base(c, options);
  const PointFacts points = check_points(c, base, options);
  c.total_steps = static_cast<long>(points.total_steps);
  c.steps_per_run = base.steps;
  c.nx = static_cast<int>(base.run.plant.x0.size());
  c.settings = parse_settings(o.contains("sweeps") ? &o["sweeps"] : nullptr, base, points,
                              options.max_settings);
  if (options.max_output_bytes > 0 && output_bytes(c) > options.max_output_bytes)
    fail(o.contains("sweeps") ? "sweeps" : (o.contains("grid") ? "grid" : "seeds"),
         std::to_string(c.runs()) + " runs of " + std::to_string(c.settings.size()) +
             " detector settings would write up to " +
             std::to_string(static_cast<long long>(output_bytes(c) / 1e6)) +
             " MB of outputs, more than " +
             std::to_string(static_cast<long long>(options.max_output_bytes / 1e6)) +
             " MB (fewer runs, points or settings)");
  c.document = o;
  c.document["base"] = c.base;
  return c;
}

Campaign parse_campaign_text(std::string_view text, const CampaignOptions& options) {
  return parse_campaign(parse_json_text(text), options);
}

// ---- what a campaign writes -------------------------------------------------------------------

double output_bytes(const Campaign& c) {
  // Each number as written takes at most kNumber characters with its separator and, in the
  // indented summary.json, its line's indentation and key; a value in a CSV cell at most twice
  // its JSON (quotes doubled).
  constexpr double kNumber = 26.0, kJsonField = 64.0;
  double values = 0.0, paths = 0.0;
  for (const auto& a : c.grid) {
    std::size_t widest = 0;
    for (const json& v : a.values) widest = std::max(widest, v.dump().size());
    values += 2.0 * static_cast<double>(widest) + 3.0;
    paths += static_cast<double>(a.path.size()) + 1.0;
  }
  double labels = 0.0, params = 0.0;
  for (const DetectorSetting& d : c.settings) {
    labels += static_cast<double>(d.label.size() + d.detector.size());
    params += static_cast<double>(d.params.size());
  }
  const auto runs = static_cast<double>(c.runs()), points = static_cast<double>(c.points());
  const auto settings = static_cast<double>(c.settings.size());
  const double nx = c.nx;
  // runs.csv (header and rows), and each run's record file.
  const double runs_csv = paths + 3.0 * labels + 48.0 * settings + 16.0 * nx + 200.0 +
                          runs * (values + (3.0 * settings + nx + 8.0) * kNumber);
  const double records = runs * ((3.0 * settings + nx + 12.0) * kJsonField);
  // summary.csv: a row per point and setting; summary.json: each setting's fields, and the
  // delays of its runs.
  const double summary_csv =
      400.0 + paths +
      points * (settings * (values + 30.0 * kNumber) + 2.0 * labels + params * kJsonField);
  const double summary_json =
      200.0 + paths + points * (values + 12.0 * kJsonField) +
      points * (settings * 24.0 * kJsonField + 2.0 * labels + params * kJsonField) +
      runs * settings * kJsonField;
  return runs_csv + records + summary_csv + summary_json;
}

// ---- one run ----------------------------------------------------------------------------------

namespace {

// The alarms of one detector setting, counted as the result counts a detector's.
struct Tally {
  std::optional<double> first_attack;
  Detection d;
  void alarm(double t) {
    if (!d.first_alarm) d.first_alarm = t;
    if (first_attack && t >= *first_attack - kTimeTolerance) {
      if (!d.delay) d.delay = std::round((t - *first_attack) * 1e9) / 1e9;
    } else {
      ++d.false_alarms;
    }
  }
};

// A swept setting's own statistic, fed what the configured one read.
struct Sweeper {
  std::size_t setting;
  int watch;
  std::optional<engine::Cusum> cusum;          // the primary's
  std::optional<engine::Statistic> statistic;  // a watching detector's
};

std::vector<Sweeper> sweepers(const Campaign& c, const Scenario& s) {
  std::vector<Sweeper> out;
  for (std::size_t i = 0; i < c.settings.size(); ++i) {
    const DetectorSetting& d = c.settings[i];
    if (d.params.empty()) continue;
    Sweeper w{i, d.watch, std::nullopt, std::nullopt};
    if (d.watch < 0) {
      engine::DetectorConfig cfg = s.run.detector;
      for (const auto& [key, v] : d.params) (key == "delta" ? cfg.delta : cfg.threshold) = v;
      w.cusum.emplace(cfg);
    } else {
      // The point's own spec (the grid may change it), with the swept values over it.
      engine::DetectorSpec spec = s.run.detectors[static_cast<std::size_t>(d.watch)];
      for (const auto& [key, v] : d.params) apply_param(spec, key, v);
      w.statistic.emplace(spec);
    }
    out.push_back(std::move(w));
  }
  return out;
}

}  // namespace

namespace {

// What a run's record counts, sample by sample: every setting's alarms, the attack-free steps
// and the tracking cost.
class Observer {
 public:
  Observer(const Campaign& c, const Scenario& s) : sweeps_(sweepers(c, s)), dt_(s.run.plant.dt) {
    const std::unique_ptr<engine::Plant> plant = engine::make_plant(s.run.plant);
    for (int i = 0; i < plant->ny(); ++i) measured_.push_back(plant->measured(i));
    for (const auto& a : s.run.attacks)
      first_attack_ = first_attack_ ? std::min(*first_attack_, a.start) : a.start;
    tallies_.assign(c.settings.size(), Tally{first_attack_, {}});
    for (std::size_t i = 0; i < c.settings.size(); ++i)
      if (c.settings[i].params.empty()) configured_.push_back(i);
  }

  void add(const engine::Sample& x) {
    if (!first_attack_ || x.t < *first_attack_ - kTimeTolerance) ++free_steps_;
    if (x.alarm) tallies_[configured_[0]].alarm(x.t);
    for (std::size_t i = 0; i < x.detectors.size(); ++i)
      if (x.detectors[i].alarm) tallies_[configured_[i + 1]].alarm(x.t);
    for (Sweeper& w : sweeps_) {
      const bool alarm =
          w.cusum ? w.cusum->update(x.residual).alarm
                  : w.statistic->update(x.detectors[static_cast<std::size_t>(w.watch)].input).alarm;
      if (alarm) tallies_[w.setting].alarm(x.t);
    }
    // What the plant did, not what the (attacked) sensors said.
    for (std::size_t i = 0; i < measured_.size(); ++i) {
      const double e = x.x[measured_[i]] - x.setpoint[static_cast<int>(i)];
      iae_ += std::abs(e) * dt_;
      ise_ += e * e * dt_;
    }
  }

  void fill(RunRecord& r, long steps) const {
    for (const Tally& t : tallies_) r.detections.push_back(t.d);
    r.attack_free_s = static_cast<double>(free_steps_) * dt_;
    r.attacked =
        first_attack_ && *first_attack_ < static_cast<double>(steps) * dt_ - kTimeTolerance;
    r.iae = iae_;
    r.ise = ise_;
  }

 private:
  std::optional<double> first_attack_;
  std::vector<Tally> tallies_;
  std::vector<Sweeper> sweeps_;
  std::vector<std::size_t> configured_;  // the settings of the primary and each watching one
  std::vector<int> measured_;            // the state each output measures
  double dt_;
  long free_steps_ = 0;
  double iae_ = 0.0, ise_ = 0.0;
};

}  // namespace

RunRecord run_campaign_run(const Campaign& c, long index, const RunHooks& hooks) {
  Scenario s = parse_scenario(run_document(c, index));
  engine::SolverConfig& solver = s.run.controller.solver;
  if (c.max_solve_seconds > 0.0)
    solver.max_cpu_time = std::min(solver.max_cpu_time, c.max_solve_seconds);
  if (c.max_solve_iterations > 0)
    solver.max_iter = std::min(solver.max_iter, c.max_solve_iterations);
  // The loop of `tubeguard run` itself, the record's counts taken from its samples.
  Observer observer(c, s);
  RunHooks run_hooks = hooks;
  run_hooks.sample = [&observer](const engine::Sample& x) { observer.add(x); };
  const json res = run_scenario(s, run_hooks);
  RunRecord r;
  r.index = index;
  r.seed = c.seed_of(index);
  if (res.contains("failure")) r.failure = res["failure"].get<std::string>();
  r.steps = res["steps"].get<long>();
  observer.fill(r, s.steps);
  if (!res["overflow"].is_null()) r.overflow_t = res["overflow"]["t"].get<double>();
  r.max_level = res["max_true_level"].get<std::vector<double>>();
  r.solver_failures = res["solver"]["failures"].get<long>();
  r.mean_iterations = res["solver"]["mean_iterations"].get<double>();
  r.median_solve_ms = res["solver"]["median_ms"].get<double>();
  return r;
}

// ---- records ----------------------------------------------------------------------------------

namespace {

json opt(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }
std::optional<double> opt_of(const json& j) {
  return j.is_null() ? std::nullopt : std::optional<double>(j.get<double>());
}

void append_num(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

void append_opt(std::string& out, const std::optional<double>& v) {
  if (v) append_num(out, *v);
}

// A grid value in a CSV cell: its compact JSON, quoted when it holds a comma or a quote.
void append_value(std::string& out, const json& v) {
  if (v.is_number_float()) return append_num(out, v.get<double>());
  const std::string s = v.dump();
  if (s.find_first_of(",\"\n") == std::string::npos) {
    out += s;
    return;
  }
  out += '"';
  for (char ch : s) {
    if (ch == '"') out += '"';
    out += ch;
  }
  out += '"';
}

}  // namespace

json record_json(const RunRecord& r) {
  json d = json::array();
  for (const Detection& x : r.detections)
    d.push_back({opt(x.first_alarm), opt(x.delay), x.false_alarms});
  return {{"index", r.index},
          {"seed", r.seed},
          {"steps", r.steps},
          {"detections", d},
          {"attack_free_s", r.attack_free_s},
          {"attacked", r.attacked},
          {"overflow_t", opt(r.overflow_t)},
          {"max_level", r.max_level},
          {"iae", r.iae},
          {"ise", r.ise},
          {"solver_failures", r.solver_failures},
          {"mean_iterations", r.mean_iterations},
          {"failure", r.failure ? json(*r.failure) : json(nullptr)},
          {"median_solve_ms", r.median_solve_ms}};
}

RunRecord record_from_json(const json& j) {
  RunRecord r;
  r.index = j.at("index").get<long>();
  r.seed = j.at("seed").get<std::uint64_t>();
  r.steps = j.at("steps").get<long>();
  for (const json& d : j.at("detections"))
    r.detections.push_back({opt_of(d.at(0)), opt_of(d.at(1)), d.at(2).get<long>()});
  r.attack_free_s = j.at("attack_free_s").get<double>();
  r.attacked = j.at("attacked").get<bool>();
  r.overflow_t = opt_of(j.at("overflow_t"));
  r.max_level = j.at("max_level").get<std::vector<double>>();
  r.iae = j.at("iae").get<double>();
  r.ise = j.at("ise").get<double>();
  r.solver_failures = j.at("solver_failures").get<long>();
  r.mean_iterations = j.at("mean_iterations").get<double>();
  if (!j.at("failure").is_null()) r.failure = j.at("failure").get<std::string>();
  r.median_solve_ms = j.at("median_solve_ms").get<double>();
  return r;
}

std::string runs_csv_header(const Campaign& c) {
  std::string h = "index";
  for (const auto& a : c.grid) h += "," + a.path;
  h += ",seed";
  for (const auto& s : c.settings)
    for (const char* col : {"_first_alarm", "_delay", "_false_alarms"}) h += "," + s.label + col;
  h += ",attack_free_hours,overflow_t";
  for (int i = 0; i < c.nx; ++i) h += ",max_level" + std::to_string(i + 1);
  h += ",iae,ise,solver_failures,mean_iterations,failed\n";
  return h;
}

std::string runs_csv_row(const Campaign& c, const RunRecord& r) {
  std::string out = std::to_string(r.index);
  for (const json& v : c.point_values(c.point_of(r.index))) {
    out += ',';
    append_value(out, v);
  }
  out += ',' + std::to_string(r.seed);
  for (const Detection& d : r.detections) {
    out += ',';
    append_opt(out, d.first_alarm);
    out += ',';
    append_opt(out, d.delay);
    out += ',' + std::to_string(d.false_alarms);
  }
  out += ',';
  append_num(out, r.attack_free_s / 3600.0);
  out += ',';
  append_opt(out, r.overflow_t);
  out += ',';
  // Each state's highest true level (a run that ended early may have fewer: blank).
  for (int i = 0; i < c.nx; ++i) {
    if (static_cast<std::size_t>(i) < r.max_level.size()) append_num(out, r.max_level[i]);
    out += ',';
  }
  append_num(out, r.iae);
  out += ',';
  append_num(out, r.ise);
  out += ',' + std::to_string(r.solver_failures) + ',';
  append_num(out, r.mean_iterations);
  out += r.failure ? ",1\n" : ",0\n";
  return out;
}

// ---- the summary ------------------------------------------------------------------------------

namespace {

// The regularized lower incomplete gamma function P(a, x), a > 0 (series below a + 1, Lentz's
// continued fraction for Q above).
double gamma_p(double a, double x) {
  if (x <= 0.0) return 0.0;
  const double lg = std::lgamma(a);
  if (x < a + 1.0) {
    double term = 1.0 / a, sum = term;
    for (int n = 1; n < 10000; ++n) {
      term *= x / (a + n);
      sum += term;
      if (std::abs(term) < std::abs(sum) * 1e-16) break;
    }
    return sum * std::exp(-x + a * std::log(x) - lg);
  }
  constexpr double tiny = 1e-300;
  double b = x + 1.0 - a, cc = 1.0 / tiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 10000; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < tiny) d = tiny;
    cc = b + an / cc;
    if (std::abs(cc) < tiny) cc = tiny;
    d = 1.0 / d;
    const double del = d * cc;
    h *= del;
    if (std::abs(del - 1.0) < 1e-16) break;
  }
  return 1.0 - std::exp(-x + a * std::log(x) - lg) * h;
}

// x with P(a, x) = p, by bisection (monotone, and the same steps on every machine).
double gamma_quantile(double a, double p) {
  double lo = 0.0, hi = std::max(1.0, 2.0 * a + 40.0);
  while (gamma_p(a, hi) < p) hi *= 2.0;
  for (int i = 0; i < 200 && hi - lo > 1e-15 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (gamma_p(a, mid) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double percentile_of(const std::vector<double>& sorted, double q) {
  const double pos = q * static_cast<double>(sorted.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (pos - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
}

}  // namespace

std::pair<double, double> poisson_interval(long n) {
  const double lo = n == 0 ? 0.0 : gamma_quantile(static_cast<double>(n), 0.025);
  return {lo, gamma_quantile(static_cast<double>(n) + 1.0, 0.975)};
}

SummaryBuilder::SummaryBuilder(const Campaign& c) : c_(c) {
  acc_.resize(static_cast<std::size_t>(c.points()));
  for (Acc& a : acc_) {
    a.delays.resize(c.settings.size());
    a.attacked.assign(c.settings.size(), 0);
    a.false_alarms.assign(c.settings.size(), 0);
  }
}

void SummaryBuilder::add(const RunRecord& r) {
  if (r.index <= last_) throw std::logic_error("campaign records must come in index order");
  last_ = r.index;
  Acc& a = acc_[static_cast<std::size_t>(c_.point_of(r.index))];
  ++a.runs;
  a.overflows += r.overflow_t ? 1 : 0;
  a.solver_failures += r.solver_failures;
  a.failed += r.failure ? 1 : 0;
  a.iae += r.iae;
  a.ise += r.ise;
  a.free += r.attack_free_s;
  for (std::size_t i = 0; i < c_.settings.size() && i < r.detections.size(); ++i) {
    const Detection& d = r.detections[i];
    a.attacked[i] += r.attacked ? 1 : 0;
    a.false_alarms[i] += d.false_alarms;
    if (r.attacked && d.delay) a.delays[i].emplace_back(r.index, *d.delay);
  }
}

CampaignSummary SummaryBuilder::finish() const {
  CampaignSummary s;
  s.name = c_.name;
  for (const auto& a : c_.grid) s.axes.push_back(a.path);
  for (long p = 0; p < c_.points(); ++p) {
    const Acc& a = acc_[static_cast<std::size_t>(p)];
    PointSummary ps;
    ps.point = p;
    ps.values = c_.point_values(p);
    ps.runs = a.runs;
    ps.overflows = a.overflows;
    ps.solver_failures = a.solver_failures;
    ps.failed_runs = a.failed;
    const double n = a.runs > 0 ? static_cast<double>(a.runs) : 1.0;
    ps.overflow_rate = static_cast<double>(a.overflows) / n;
    ps.iae_mean = a.iae / n;
    ps.ise_mean = a.ise / n;
    s.runs += a.runs;
    for (std::size_t i = 0; i < c_.settings.size(); ++i) {
      const DetectorSetting& d = c_.settings[i];
      SettingSummary x;
      x.label = d.label;
      x.detector = d.detector;
      x.params = d.params;
      x.runs = a.runs;
      x.attacked = a.attacked[i];
      double sum = 0.0;
      for (const auto& [_, v] : a.delays[i]) {
        x.delays.push_back(v);
        sum += v;
      }
      x.detected = static_cast<long>(x.delays.size());
      x.detection_probability =
          x.attacked > 0 ? static_cast<double>(x.detected) / static_cast<double>(x.attacked) : 0.0;
      std::sort(x.delays.begin(), x.delays.end());
      if (!x.delays.empty()) {
        x.delay_mean = sum / static_cast<double>(x.delays.size());
        x.delay_median = percentile_of(x.delays, 0.5);
        x.delay_p90 = percentile_of(x.delays, 0.9);
        x.delay_max = x.delays.back();
      }
      x.false_alarms = a.false_alarms[i];
      x.attack_free_hours = a.free / 3600.0;
      if (x.attack_free_hours > 0.0) {
        const auto [lo, hi] = poisson_interval(x.false_alarms);
        x.false_alarms_per_hour = static_cast<double>(x.false_alarms) / x.attack_free_hours;
        x.fa_rate_lo = lo / x.attack_free_hours;
        x.fa_rate_hi = hi / x.attack_free_hours;
        if (x.false_alarms > 0) x.arl0_s = a.free / static_cast<double>(x.false_alarms);
      }
      ps.settings.push_back(std::move(x));
    }
    s.points.push_back(std::move(ps));
  }
  return s;
}

namespace {

json params_json(const std::vector<std::pair<std::string, double>>& params) {
  json o = json::object();
  for (const auto& [k, v] : params) o[k] = v;
  return o;
}

std::string params_text(const std::vector<std::pair<std::string, double>>& params) {
  std::string out;
  for (const auto& [k, v] : params) {
    if (!out.empty()) out += ';';
    out += k + '=';
    append_num(out, v);
  }
  return out;
}

}  // namespace

namespace {

json point_json(const PointSummary& p) {
  json settings = json::array();
  for (const SettingSummary& x : p.settings)
    settings.push_back({{"label", x.label},
                        {"detector", x.detector},
                        {"params", params_json(x.params)},
                        {"runs", x.runs},
                        {"attacked", x.attacked},
                        {"detected", x.detected},
                        {"detection_probability", x.detection_probability},
                        {"delay",
                         {{"mean", opt(x.delay_mean)},
                          {"median", opt(x.delay_median)},
                          {"p90", opt(x.delay_p90)},
                          {"max", opt(x.delay_max)}}},
                        {"delays", x.delays},
                        {"false_alarms", x.false_alarms},
                        {"attack_free_hours", x.attack_free_hours},
                        {"false_alarms_per_hour", x.false_alarms_per_hour},
                        {"false_alarms_per_hour_95", {x.fa_rate_lo, x.fa_rate_hi}},
                        {"arl0_s", opt(x.arl0_s)}});
  return {{"point", p.point},
          {"values", p.values},
          {"runs", p.runs},
          {"overflows", p.overflows},
          {"overflow_rate", p.overflow_rate},
          {"iae_mean", p.iae_mean},
          {"ise_mean", p.ise_mean},
          {"solver_failures", p.solver_failures},
          {"failed_runs", p.failed_runs},
          {"settings", settings}};
}

json summary_head(const CampaignSummary& s, json points) {
  return {{"name", s.name}, {"axes", s.axes}, {"runs", s.runs}, {"points", std::move(points)}};
}

}  // namespace

json summary_json(const CampaignSummary& s) {
  json points = json::array();
  for (const PointSummary& p : s.points) points.push_back(point_json(p));
  return summary_head(s, std::move(points));
}

std::string summary_json_text(const CampaignSummary& s) {
  // The head with a stand-in for the points, which are dumped one at a time at their depth: a
  // dumped string holds no raw newline, so indenting every line is indenting the value.
  const std::string mark = "\"points\": \"\"";
  std::string head = summary_head(s, "").dump(2);
  const std::size_t at = head.find(mark);
  std::string points = "[]";
  if (!s.points.empty()) {
    points = "[\n";
    for (std::size_t i = 0; i < s.points.size(); ++i) {
      const std::string one = point_json(s.points[i]).dump(2);
      std::size_t from = 0;
      for (std::size_t eol; from <= one.size(); from = eol + 1) {
        eol = one.find('\n', from);
        if (eol == std::string::npos) eol = one.size();
        points += "    ";
        points.append(one, from, eol - from);
        if (eol < one.size()) points += '\n';
      }
      points += i + 1 < s.points.size() ? ",\n" : "\n  ]";
    }
  }
  head.replace(at + mark.size() - 2, 2, points);
  return head + "\n";
}

std::string summary_csv(const CampaignSummary& s) {
  std::string out = "point";
  for (const auto& a : s.axes) out += "," + a;
  out +=
      ",detector,setting,params,runs,attacked,detected,detection_probability,delay_mean,"
      "delay_median,delay_p90,delay_max,false_alarms,attack_free_hours,false_alarms_per_hour,"
      "false_alarms_per_hour_lo,false_alarms_per_hour_hi,arl0_s,overflow_rate,iae_mean,ise_mean,"
      "solver_failures,failed_runs\n";
  for (const PointSummary& p : s.points)
    for (const SettingSummary& x : p.settings) {
      out += std::to_string(p.point);
      for (const json& v : p.values) {
        out += ',';
        append_value(out, v);
      }
      out += ',' + x.detector + ',' + x.label + ',' + params_text(x.params);
      out += ',' + std::to_string(x.runs) + ',' + std::to_string(x.attacked) + ',' +
             std::to_string(x.detected) + ',';
      for (double v : {x.detection_probability}) append_num(out, v);
      for (const auto& v : {x.delay_mean, x.delay_median, x.delay_p90, x.delay_max}) {
        out += ',';
        append_opt(out, v);
      }
      out += ',' + std::to_string(x.false_alarms);
      for (double v : {x.attack_free_hours, x.false_alarms_per_hour, x.fa_rate_lo, x.fa_rate_hi}) {
        out += ',';
        append_num(out, v);
      }
      out += ',';
      append_opt(out, x.arl0_s);
      for (double v : {p.overflow_rate, p.iae_mean, p.ise_mean}) {
        out += ',';
        append_num(out, v);
      }
      out += ',' + std::to_string(p.solver_failures) + ',' + std::to_string(p.failed_runs) + '\n';
    }
  return out;
}

}  // namespace tubeguard::api
