#include "campaign/campaign.hpp"

#include <algorithm>
#include <optional>
#include <set>

#include "api/csv.hpp"
#include "api/json_text.hpp"
#include "api/validate.hpp"
#include "campaign/json_path.hpp"
#include "engine/model.hpp"

namespace tubeguard::campaign {

using api::Scenario;
using api::ScenarioError;
using api::validate::fail;
using api::validate::integer;
using api::validate::object;
using nlohmann::json;
namespace limits = api::limits;

namespace {

std::string quoted(const std::string& s) { return "\"" + api::safe_excerpt(s, 120) + "\""; }

std::string axis_path(const std::string& path) { return "grid[" + quoted(path) + "]"; }

// Whether a merge patch sets (or removes) the field at `path` or one around it.
bool patch_touches(const json& patch, const std::string& path) {
  const std::string top = path.substr(0, path.find_first_of(".["));
  return patch.is_object() && patch.contains(top);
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
          integer((*v)[i], "seeds[" + std::to_string(i) + "]", 0, kMaxSeed)));
    return seeds;
  }
  if (!v->is_object()) fail("seeds", "must be {\"from\": N, \"count\": M} or a list of seeds");
  const json& o = object(*v, "seeds", {"from", "count"});
  if (!o.contains("from")) fail("seeds.from", "is required");
  if (!o.contains("count")) fail("seeds.count", "is required");
  const long from = integer(o["from"], "seeds.from", 0, kMaxSeed);
  const long count = integer(o["count"], "seeds.count", 1, max_runs);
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
    if (path != kPatchAxis) split_path(path, where);
    if (path == "noise.seed") fail(where, "seeds are set by \"seeds\", not the grid");
    if (path == "name") fail(where, "the runs' names are the campaign's");
    if (!values.is_array() || values.empty() || values.size() > 1000)
      fail(where, "must be a list of 1 to 1000 values");
    // Every value is written into each of its runs' rows and its points' summaries.
    for (std::size_t i = 0; i < values.size(); ++i) {
      if (path == kPatchAxis && !values[i].is_object())
        fail(where + "[" + std::to_string(i) + "]",
             "must be a JSON merge patch of the scenario (an object)");
      if (values[i].dump().size() > limits::max_grid_value_bytes)
        fail(where + "[" + std::to_string(i) + "]",
             "is longer than " + std::to_string(limits::max_grid_value_bytes) + " bytes as JSON");
    }
    grid.push_back({path, std::vector<json>(values.begin(), values.end())});
  }
  return grid;
}

// What validating every grid point found that the rest of the parse needs.
struct PointFacts {
  double total_steps = 0.0;    // of every run
  double sample_values = 0.0;  // in every run's samples CSV
  SweepBounds sweeps;
};

void add_triggers(const engine::RunConfig& run, std::set<std::string>& out) {
  if (run.response.mode == engine::ResponseConfig::Mode::none) return;
  if (run.response.trigger_primary) out.insert("primary");
  for (int i : run.response.trigger_detectors)
    out.insert(run.detectors[static_cast<std::size_t>(i)].name);
}

// The columns of a point's samples CSV (api/csv.hpp).
long csv_columns(const Scenario& s) {
  const std::string h =
      api::csv_header(engine::dims(*s.run.plant.compiled), api::detector_names(s.run));
  return static_cast<long>(std::count(h.begin(), h.end(), ',')) + 1;
}

bool sets_detector(const engine::RunConfig& run) {
  for (const auto& e : run.events)
    for (const auto& s : e.set)
      if (s.param == engine::Param::detector_delta || s.param == engine::Param::detector_threshold)
        return true;
  return false;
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
    if (path == kPatchAxis && patch_touches(values[a], e.path()))
      fail(axis_path(path) + "[" + std::to_string(at[a]) + "]", e.what());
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
  // The whole-scenario patches first, so that the other axes set fields of the patched document.
  for (std::size_t a = 0; a < c.grid.size(); ++a)
    if (c.grid[a].path == kPatchAxis) doc.merge_patch(values[a]);
  for (std::size_t a = 0; a < c.grid.size(); ++a)
    if (c.grid[a].path != kPatchAxis)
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
    return api::parse_scenario(c.base, options.scenario);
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
      point.emplace(api::parse_scenario(doc, options.scenario));
    } catch (const ScenarioError& e) {
      point_error(c, p, e);
    }
    facts.total_steps += static_cast<double>(point->steps) * static_cast<double>(c.seeds.size());
    c.process_exclusive |= point->run.controller.solver.process_exclusive();
    add_triggers(point->run, facts.sweeps.triggers);
    facts.sweeps.events_set_detector |= sets_detector(point->run);
    // The sweeps are the base's detectors' settings: a point may change the plant, not them.
    if (point->run.detectors.size() != base.run.detectors.size() ||
        api::detector_names(point->run) != api::detector_names(base.run))
      fail(c.grid.empty() ? "grid" : axis_path(c.grid.front().path),
           "every grid point must keep the base's detectors (their names and types)");
    for (std::size_t d = 0; d < base.run.detectors.size(); ++d)
      if (point->run.detectors[d].type != base.run.detectors[d].type)
        fail(axis_path(c.grid.front().path),
             "every grid point must keep the base's detectors (their names and types)");
    c.nx = std::max(c.nx, static_cast<int>(point->run.plant.x0.size()));
    facts.sample_values += static_cast<double>(point->steps) * static_cast<double>(c.seeds.size()) *
                           static_cast<double>(csv_columns(*point));
  }
  if (options.max_total_steps > 0 &&
      facts.total_steps > static_cast<double>(options.max_total_steps))
    fail("seeds", "asks for " + std::to_string(static_cast<long long>(facts.total_steps)) +
                      " steps in all, more than " + std::to_string(options.max_total_steps));
  return facts;
}

}  // namespace

Campaign parse_campaign(const json& doc, const CampaignOptions& options) {
  const json& o = object(doc, "", {"name", "description", "base", "grid", "seeds", "sweeps"});
  Campaign c;
  if (!o.contains("name") || !o["name"].is_string() || o["name"].get<std::string>().empty() ||
      api::utf8_length(o["name"].get<std::string>()) > 200)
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
  c.sample_values = points.sample_values;
  c.detectors = api::detector_names(base.run);
  c.steps_per_run = base.steps;
  c.settings = parse_settings(o.contains("sweeps") ? &o["sweeps"] : nullptr, base, points.sweeps,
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
  return parse_campaign(api::parse_json_text(text), options);
}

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

}  // namespace tubeguard::campaign
