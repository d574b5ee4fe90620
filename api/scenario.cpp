#include "api/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <utility>

#include "api/json_text.hpp"
#include "api/model_document.hpp"
#include "api/models.hpp"
#include "api/scenario_sections.hpp"
#include "api/validate.hpp"

namespace tubeguard::api {

using nlohmann::json;
namespace eng = tubeguard::engine;
using namespace validate;

namespace {

// A count, in full digits when it is a whole number that fits.
std::string count(double v) {
  if (v == std::floor(v) && v < 9e15) return std::to_string(static_cast<long long>(v));
  return fmt(v);
}

// The model a document runs, and its sizes.
struct Model {
  Model() = default;
  explicit Model(const eng::CompiledModel& c)
      : spec(&eng::spec(c)), nx(eng::dims(c).nx), ny(eng::dims(c).ny), nu(eng::dims(c).nu) {}
  const eng::ModelSpec* spec = nullptr;
  int nx = 0, ny = 0, nu = 0;
};

// The model of the document: a built-in model's name, or a model document (api/models.hpp).
std::shared_ptr<const eng::CompiledModel> plant_model(const json* m, std::string& name) {
  if (m && m->is_object()) {
    auto compiled = load_model_document(*m, "plant.model");
    name = eng::spec(*compiled).name;
    return compiled;
  }
  if (m) name = string(*m, "plant.model");
  if (const BuiltinModel* b = find_model(name)) return b->compiled;
  std::string known;
  for (const auto* b : all_models()) known += (known.empty() ? "" : ", ") + b->name;
  fail("plant.model",
       "unknown model " + in_quotes(name) + " (known: " + known + "), or give a model document");
}

// Every parameter of the model: its value in the model, or the one `params` gives it.
std::vector<double> plant_params(const json* params, const eng::ModelSpec& model) {
  std::vector<double> out;
  out.reserve(model.params.size());
  for (const auto& p : model.params) out.push_back(p.value);
  if (!params) return out;
  if (!params->is_object())
    fail("plant.params", std::string("must be an object, not ") + type_name(*params));
  for (const auto& [key, value] : params->items()) {
    std::size_t i = 0;
    while (i < model.params.size() && model.params[i].name != key) ++i;
    const std::string path = "plant.params." + echo(key);
    if (i == model.params.size()) fail(path, "unknown key");
    const eng::ModelParam& p = model.params[i];
    out[i] = p.positive ? positive_magnitude(value, path) : magnitude(value, path);
    if (out[i] > p.range.hi) fail(path, "must be <= " + fmt(p.range.hi));
    if (out[i] < p.range.lo) fail(path, "must be >= " + fmt(p.range.lo));
  }
  return out;
}

void parse_plant(const json* v, Scenario& s, Model& model, const ParseOptions& options) {
  eng::PlantConfig& p = s.run.plant;
  static const json empty = json::object();
  const json& o =
      object(v ? *v : empty, "plant", {"model", "params", "dt", "x0", "external", "recorded"});
  p.compiled = plant_model(field(o, "model"), p.model);
  model = Model(*p.compiled);
  const eng::ModelSpec& m = *model.spec;
  p.params = plant_params(field(o, "params"), m);
  p.dt = m.dt;
  if (const json* dt = field(o, "dt")) p.dt = positive(*dt, "plant.dt");
  if (p.dt < 1e-6 || p.dt > 3600.0) fail("plant.dt", "must be between 1e-6 and 3600");
  p.x0.resize(model.nx);
  for (int i = 0; i < model.nx; ++i) p.x0[i] = m.states[static_cast<std::size_t>(i)].x0;
  if (const json* x0 = field(o, "x0")) p.x0 = vec(*x0, "plant.x0", model.nx, magnitude);
  for (int i = 0; i < model.ny; ++i) s.measured.push_back(eng::measured(*p.compiled, i));
  for (const eng::ModelState& x : m.states) {
    s.labels.states.push_back({x.name, x.unit});
    s.labels.limits.push_back(x.limit);
  }
  for (const eng::ModelOutput& y : m.outputs) s.labels.outputs.push_back({y.name, y.unit});
  for (const eng::ModelInput& u : m.inputs) s.labels.inputs.push_back({u.name, u.unit});
  const json* external = field(o, "external");
  const json* recorded = field(o, "recorded");
  if (external && recorded) fail("plant.recorded", "a plant is external or recorded, not both");
  if (external) {
    if (!options.allow_external)
      fail("plant.external",
           "an external plant is a live session's (POST /v1/sessions of tubeguard serve); its "
           "record replays with tubeguard replay");
    s.external = parse_external(*external, "plant.external", p.dt, model.ny, model.nu);
  }
  if (recorded) {
    if (recorded->is_string())
      fail("plant.recorded", "a record file is read by the command line; here give the record");
    s.recorded = std::make_shared<const Record>(
        parse_record(*recorded, "plant.recorded", model.nx, model.ny, model.nu));
  }
}

void parse_tube(const json& v, eng::TubeConfig& t) {
  const json& o = object(v, "controller.tube", {"enabled", "radius", "norm", "soft_penalty"});
  if (const json* e = field(o, "enabled")) t.enabled = boolean(*e, "controller.tube.enabled");
  if (const json* r = field(o, "radius")) t.radius = radius(*r, "controller.tube.radius");
  if (const json* n = field(o, "norm")) {
    const std::string norm = string(*n, "controller.tube.norm");
    if (norm == "l2") {
      t.norm = eng::TubeNorm::l2;
    } else if (norm == "linf") {
      t.norm = eng::TubeNorm::linf;
    } else {
      fail("controller.tube.norm", "must be \"l2\" or \"linf\", not " + in_quotes(norm));
    }
  }
  if (const json* p = field(o, "soft_penalty"))
    t.soft_penalty = penalty(*p, "controller.tube.soft_penalty");
}

constexpr std::pair<const char*, eng::SolverConfig::Method> kSolverMethods[] = {
    {"ipopt", eng::SolverConfig::Method::ipopt},
    {"stagewise", eng::SolverConfig::Method::stagewise}};

void parse_solver(const json& v, eng::SolverConfig& c) {
  const json& o = object(
      v, "controller.solver",
      {"method", "max_iter", "tol", "max_cpu_time", "mu_init", "warm_start", "linear_solver"});
  if (const json* x = field(o, "method")) {
    const std::string name = string(*x, "controller.solver.method");
    const auto* m = std::find_if(std::begin(kSolverMethods), std::end(kSolverMethods),
                                 [&](const auto& row) { return name == row.first; });
    if (m == std::end(kSolverMethods)) {
      std::string names;
      for (const auto& [known, method] : kSolverMethods)
        names += (names.empty() ? "\"" : " or \"") + std::string(known) + "\"";
      fail("controller.solver.method", "must be " + names + ", not " + in_quotes(name));
    }
    c.method = m->second;
  }
  if (const json* x = field(o, "max_iter"))
    c.max_iter = static_cast<int>(integer(*x, "controller.solver.max_iter", 1, 10000));
  if (const json* x = field(o, "tol"))
    c.tol = at_most(positive(*x, "controller.solver.tol"), "controller.solver.tol", limits::max_tol,
                    "1");
  if (const json* x = field(o, "max_cpu_time")) {
    c.max_cpu_time = positive(*x, "controller.solver.max_cpu_time");
    if (c.max_cpu_time > 3600.0) fail("controller.solver.max_cpu_time", "must be <= 3600");
  }
  if (const json* x = field(o, "mu_init"))
    c.mu_init = at_most(positive(*x, "controller.solver.mu_init"), "controller.solver.mu_init",
                        limits::max_mu_init, "1e3");
  if (const json* x = field(o, "warm_start"))
    c.warm_start = boolean(*x, "controller.solver.warm_start");
  if (const json* x = field(o, "linear_solver")) {
    const std::string name = string(*x, "controller.solver.linear_solver");
    if (name != "ldl" && name != "mumps")
      fail("controller.solver.linear_solver",
           "must be \"ldl\" or \"mumps\", not " + in_quotes(name));
    c.linear_solver =
        name == "ldl" ? eng::SolverConfig::Linear::ldl : eng::SolverConfig::Linear::mumps;
  }
}

void parse_estimator(const json& v, eng::EstimatorConfig& e, const Model& d) {
  const std::string path = "controller.estimator";
  const json& o = object(v, path, {"type", "process_std", "sensor_std"});
  if (const json* t = field(o, "type")) {
    const std::string type = string(*t, path + ".type");
    if (type == "open_loop") {
      e.type = eng::EstimatorConfig::Type::open_loop;
    } else if (type == "ekf") {
      e.type = eng::EstimatorConfig::Type::ekf;
    } else {
      fail(path + ".type", "must be \"open_loop\" or \"ekf\", not " + in_quotes(type));
    }
  }
  const bool ekf = e.type == eng::EstimatorConfig::Type::ekf;
  for (const char* key : {"process_std", "sensor_std"})
    if (!ekf && field(o, key)) fail(path + "." + key, "applies to the \"ekf\" estimator only");
  if (const json* x = field(o, "process_std"))
    e.process_std = vec(*x, path + ".process_std", d.nx, positive_magnitude);
  if (const json* x = field(o, "sensor_std"))
    e.sensor_std = vec(*x, path + ".sensor_std", d.ny, positive_magnitude);
}

void parse_controller(const json* v, Scenario& s, const Model& d, const ParseOptions& options) {
  eng::ControllerConfig& c = s.run.controller;
  c.setpoint.resize(d.ny);
  c.Q = eng::Vec::Constant(d.ny, 1.0);
  c.R.resize(d.nu);
  c.u_bounds.clear();
  c.y_bounds.clear();
  for (int i = 0; i < d.ny; ++i) {
    const eng::ModelOutput& out = d.spec->outputs[static_cast<std::size_t>(i)];
    c.setpoint[i] = out.setpoint;
    c.y_bounds.push_back(out.bounds);
  }
  for (int j = 0; j < d.nu; ++j) {
    const eng::ModelInput& in = d.spec->inputs[static_cast<std::size_t>(j)];
    c.R[j] = in.weight;
    c.u_bounds.push_back(in.bounds);
  }
  if (!v) return;
  const json& o = object(*v, "controller",
                         {"horizon", "setpoint", "Q", "R", "terminal_weight", "u_bounds",
                          "y_bounds", "y_bounds_penalty", "tube", "solver", "estimator"});
  if (const json* x = field(o, "horizon"))
    c.horizon = static_cast<int>(integer(*x, "controller.horizon", 2, options.max_horizon));
  if (const json* x = field(o, "setpoint"))
    c.setpoint = vec(*x, "controller.setpoint", d.ny, magnitude);
  if (const json* x = field(o, "Q")) c.Q = vec(*x, "controller.Q", d.ny, weight);
  if (const json* x = field(o, "R")) c.R = vec(*x, "controller.R", d.nu, weight);
  if (const json* x = field(o, "terminal_weight"))
    c.terminal_weight = weight(*x, "controller.terminal_weight");
  if (const json* x = field(o, "u_bounds")) c.u_bounds = intervals(*x, "controller.u_bounds", d.nu);
  if (const json* x = field(o, "y_bounds")) c.y_bounds = intervals(*x, "controller.y_bounds", d.ny);
  if (const json* x = field(o, "y_bounds_penalty"))
    c.y_bounds_penalty = penalty(*x, "controller.y_bounds_penalty");
  if (const json* x = field(o, "tube")) parse_tube(*x, c.tube);
  if (const json* x = field(o, "solver")) parse_solver(*x, c.solver);
  if (const json* x = field(o, "estimator")) parse_estimator(*x, c.estimator, d);
}

void parse_detector(const json* v, Scenario& s) {
  if (!v) return;
  const json& o = object(*v, "detector", {"type", "delta", "threshold"});
  if (const json* t = field(o, "type")) {
    const std::string type = string(*t, "detector.type");
    if (type != "cusum") fail("detector.type", "must be \"cusum\", not " + in_quotes(type));
  }
  if (const json* x = field(o, "delta"))
    s.run.detector.delta = nonnegative_magnitude(*x, "detector.delta");
  if (const json* x = field(o, "threshold"))
    s.run.detector.threshold = positive_weight(*x, "detector.threshold");
}

// response.trigger: names of detectors, "primary" (the scenario's `detector`) or watching ones.
void parse_trigger(const json& v, Scenario& s) {
  const std::string path = "response.trigger";
  if (!v.is_array() || v.empty())
    fail(path, std::string("must be a non-empty array of detector names, not ") +
                   (v.is_array() ? "an empty array" : type_name(v)));
  eng::ResponseConfig& r = s.run.response;
  r.trigger_primary = false;
  std::set<std::string> seen;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::string p = at(path, i);
    const std::string name = string(v[i], p);
    if (!seen.insert(name).second) fail(p, "repeats " + in_quotes(name));
    const auto& ds = s.run.detectors;
    const auto it = std::find_if(ds.begin(), ds.end(),
                                 [&](const eng::DetectorSpec& d) { return d.name == name; });
    if (name == "primary" && it != ds.end())
      fail(p, "\"primary\" names both the scenario's detector and a watching detector");
    if (name == "primary") {
      r.trigger_primary = true;
    } else if (it != ds.end()) {
      r.trigger_detectors.push_back(static_cast<int>(it - ds.begin()));
    } else {
      fail(p, "no such detector: " + in_quotes(name) +
                  " (\"primary\" or the name of one of \"detectors\")");
    }
  }
}

void parse_response(const json* v, Scenario& s) {
  if (!v) return;
  const json& o = object(*v, "response", {"mode", "trigger", "release", "tolerance", "hold"});
  eng::ResponseConfig& r = s.run.response;
  if (const json* x = field(o, "trigger")) parse_trigger(*x, s);
  if (const json* x = field(o, "mode")) {
    const std::string mode = string(*x, "response.mode");
    if (mode == "none") {
      r.mode = eng::ResponseConfig::Mode::none;
    } else if (mode == "model") {
      r.mode = eng::ResponseConfig::Mode::model;
    } else {
      fail("response.mode", "must be \"none\" or \"model\", not " + in_quotes(mode));
    }
  }
  if (const json* x = field(o, "release")) {
    const std::string release = string(*x, "response.release");
    if (release != "auto" && release != "manual")
      fail("response.release", "must be \"auto\" or \"manual\", not " + in_quotes(release));
    r.auto_release = release == "auto";
  }
  if (const json* x = field(o, "tolerance"))
    r.tolerance = nonnegative_magnitude(*x, "response.tolerance");
  if (const json* x = field(o, "hold")) r.hold = time_point(*x, "response.hold");
  if (!r.auto_release) {
    if (field(o, "tolerance")) fail("response.tolerance", "applies to the auto release only");
    if (field(o, "hold")) fail("response.hold", "applies to the auto release only");
  }
}

void parse_noise(const json* v, Scenario& s, int ny) {
  s.run.noise.sensor_std = eng::Vec::Zero(ny);
  if (!v) return;
  const json& o = object(*v, "noise", {"sensor_std", "seed"});
  if (const json* x = field(o, "sensor_std"))
    s.run.noise.sensor_std = vec(*x, "noise.sensor_std", ny, nonnegative_magnitude);
  if (const json* x = field(o, "seed")) {
    if (x->is_number_unsigned()) {
      s.run.noise.seed = x->get<std::uint64_t>();
    } else {
      s.run.noise.seed = static_cast<std::uint64_t>(integer(*x, "noise.seed", 0, 1L << 53));
    }
  }
}

void parse_events(const json* v, Scenario& s, int ny) {
  if (!v) return;
  if (!v->is_array()) fail("events", std::string("must be an array, not ") + type_name(*v));
  for (std::size_t i = 0; i < v->size(); ++i) {
    const std::string path = at("events", i);
    const json& o = object((*v)[i], path, {"at", "set"});
    eng::EventConfig e;
    e.at = time_point(required(o, path, "at"), join(path, "at"));
    const json& set = required(o, path, "set");
    if (!set.is_object() || set.empty())
      fail(join(path, "set"), "must be a non-empty object of parameter: value");
    for (const auto& [key, value] : set.items())
      e.set.push_back(parse_setting(key, value, join(join(path, "set"), echo(key)), ny));
    s.run.events.push_back(std::move(e));
  }
}

// no_alarm_before, alarm_between and no_alarm of `o` (whose path is `path`) into e.
void parse_alarm_expect(const json& o, const std::string& path, AlarmExpect& e) {
  if (const json* x = field(o, "no_alarm_before"))
    e.no_alarm_before = time_point(*x, join(path, "no_alarm_before"));
  if (const json* x = field(o, "alarm_between")) {
    const std::string p = join(path, "alarm_between");
    if (!x->is_array() || x->size() != 2) fail(p, "must be a pair [t0, t1]");
    const double t0 = time_point((*x)[0], at(p, 0));
    const double t1 = time_point((*x)[1], at(p, 1));
    if (!(t0 <= t1)) fail(p, "t0 must be <= t1");
    e.alarm_between = {t0, t1};
  }
  if (const json* x = field(o, "no_alarm")) e.no_alarm = boolean(*x, join(path, "no_alarm"));
}

// expect.detectors: the alarm checks of each watching detector, by name.
void parse_expect_detectors(const json& v, Scenario& s) {
  const json* x = &v;
  Expect& e = s.expect;
  const std::string path = "expect.detectors";
  if (!x->is_object())
    fail(path, std::string("must be an object of detector name: checks, not ") + type_name(*x));
  for (const auto& [name, checks] : x->items()) {
    const std::string p = join(path, echo(name));
    bool known = false;
    for (const auto& spec : s.run.detectors) known = known || spec.name == name;
    if (!known) fail(p, "names no detector of \"detectors\"");
    AlarmExpect a;
    parse_alarm_expect(object(checks, p, {"no_alarm_before", "alarm_between", "no_alarm"}), p, a);
    e.detectors.emplace_back(name, a);
  }
}

void parse_expect(const json* v, Scenario& s, const Model& d) {
  if (!v) return;
  const json& o =
      object(*v, "expect",
             {"no_alarm_before", "alarm_between", "no_alarm", "max_true_level", "overflow",
              "max_tracking_error", "max_residual", "no_response", "detectors"});
  Expect& e = s.expect;
  parse_alarm_expect(o, "expect", e);
  if (const json* x = field(o, "detectors")) parse_expect_detectors(*x, s);

  if (const json* x = field(o, "max_true_level"))
    e.max_true_level = magnitude(*x, "expect.max_true_level");
  if (const json* x = field(o, "overflow")) e.overflow = boolean(*x, "expect.overflow");
  if (const json* x = field(o, "no_response")) e.no_response = boolean(*x, "expect.no_response");
  if (const json* x = field(o, "max_tracking_error")) {
    const std::string path = "expect.max_tracking_error";
    const json& m = object(*x, path, {"after", "value", "component"});
    TrackingExpect t;
    t.component = d.spec->tracked_output;
    const json* after = field(m, "after");
    const json* value = field(m, "value");
    if (!after) fail(path + ".after", "is required");
    if (!value) fail(path + ".value", "is required");
    t.after = time_point(*after, path + ".after");
    t.value = nonnegative_magnitude(*value, path + ".value");
    if (const json* c = field(m, "component"))
      t.component = static_cast<int>(integer(*c, path + ".component", 0, d.ny - 1));
    e.max_tracking_error = t;
  }
  if (const json* x = field(o, "max_residual")) {
    const std::string path = "expect.max_residual";
    const json& m = object(*x, path, {"after", "value"});
    const json* value = field(m, "value");
    if (!value) fail(path + ".value", "is required");
    const json* after = field(m, "after");
    e.max_residual = {after ? time_point(*after, path + ".after") : 0.0,
                      nonnegative_magnitude(*value, path + ".value")};
  }
}

void add_warnings(Scenario& s, int ny) {
  const auto& tube = s.run.controller.tube;
  const double delta = s.run.detector.delta;
  if (!tube.enabled) return;
  // While the tube binds, r_k sits at the tube's edge: a smaller delta lets S grow without end.
  const double edge = tube.norm == eng::TubeNorm::l2 ? tube.radius : std::sqrt(ny) * tube.radius;
  if (delta < edge - 1e-15)
    s.warnings.push_back("detector.delta (" + fmt(delta) + ") is below the tube's edge (" +
                         fmt(edge) + "): false alarms are certain whenever the tube binds");
}

using NumberCheck = double (*)(const json&, const std::string&);

// The check of a number of domain d (a flag is no number: null).
NumberCheck number_check(eng::Domain d) {
  // In the order of eng::Domain.
  static constexpr NumberCheck checks[] = {
      nullptr, radius, magnitude, nonnegative_magnitude, weight, positive_weight};
  return checks[static_cast<int>(d)];
}

}  // namespace

const char* solver_method_name(eng::SolverConfig::Method m) {
  for (const auto& [name, method] : kSolverMethods)
    if (method == m) return name;
  return "unknown";
}

std::vector<std::string> settable_parameters() {
  std::vector<std::string> names;
  for (const eng::ParamSpec& p : eng::settable_params) names.emplace_back(p.name);
  return names;
}

eng::Setting parse_setting(const std::string& name, const json& value, const std::string& path,
                           int ny) {
  for (const eng::ParamSpec& p : eng::settable_params) {
    if (name != p.name) continue;
    const NumberCheck check = number_check(p.domain);
    if (!check) return {p.param, boolean(value, path)};
    if (p.per_output) return {p.param, vec(value, path, ny, check)};
    return {p.param, check(value, path)};
  }
  std::string known;
  for (const auto& p : settable_parameters()) known += (known.empty() ? "" : ", ") + p;
  fail(path, "unknown parameter (settable: " + known + ")");
}

Scenario parse_scenario(const json& doc, const ParseOptions& options) {
  const json& o = object(doc, "",
                         {"name", "description", "plant", "controller", "detector", "detectors",
                          "response", "noise", "attacks", "events", "duration", "expect", "pace"});
  if (o.contains("pace") && !options.allow_pace) fail("pace", "unknown key");
  Scenario s;
  s.name = string(required(o, "", "name"), "name");
  if (s.name.empty()) fail("name", "must not be empty");
  if (s.name.size() > 200) fail("name", "must be at most 200 characters");
  if (const json* d = field(o, "description")) s.description = string(*d, "description");

  Model model;
  parse_plant(field(o, "plant"), s, model, options);
  parse_controller(field(o, "controller"), s, model, options);
  parse_detector(field(o, "detector"), s);
  parse_noise(field(o, "noise"), s, model.ny);
  parse_detectors(field(o, "detectors"), s, model.nx, model.ny);
  parse_response(field(o, "response"), s);
  parse_attacks(field(o, "attacks"), s, model.ny, model.nu);
  parse_events(field(o, "events"), s, model.ny);
  parse_expect(field(o, "expect"), s, model);

  const json* duration = field(o, "duration");
  if (s.recorded && !duration) {
    s.steps = static_cast<long>(s.recorded->exchanges.size());
    if (s.steps > options.max_steps)
      fail("plant.recorded.exchanges", "holds " + std::to_string(s.steps) + " steps; at most " +
                                           std::to_string(options.max_steps) + " are allowed");
    s.duration = static_cast<double>(s.steps) * s.run.plant.dt;
  }
  if (!duration && options.require_duration && !s.recorded) fail("duration", "is required");
  if (duration && !(duration->is_null() && !options.require_duration)) {
    s.duration = positive(*duration, "duration");
    const double steps = std::round(*s.duration / s.run.plant.dt);
    if (steps < 1.0) fail("duration", "must be at least one step (plant.dt)");
    if (steps > static_cast<double>(options.max_steps))
      fail("duration", "asks for " + fmt(steps) + " steps; at most " +
                           std::to_string(options.max_steps) + " are allowed");
    s.steps = static_cast<long>(steps);
    if (s.recorded && s.steps > static_cast<long>(s.recorded->exchanges.size()))
      fail("duration", "asks for " + std::to_string(s.steps) + " steps; the record holds " +
                           std::to_string(s.recorded->exchanges.size()));
  }
  const double work = static_cast<double>(s.run.controller.horizon) * static_cast<double>(s.steps);
  if (options.max_work > 0.0 && work > options.max_work)
    fail("duration", "asks for " + std::to_string(s.run.controller.horizon) + " \u00d7 " +
                         std::to_string(s.steps) + " horizon-steps; this server allows " +
                         count(options.max_work));
  if (const json* pace = field(o, "pace")) s.pace = parse_pace(*pace, "pace");
  add_warnings(s, model.ny);
  return s;
}

Pace parse_pace(const json& v, const std::string& path) {
  if (v.is_string()) {
    const std::string p = v.get<std::string>();
    if (p == "max") return {Pace::max, 0.0};
    if (p == "manual") return {Pace::manual, 0.0};
    fail(path, "must be a real-time factor (> 0), \"max\" or \"manual\", not " + in_quotes(p));
  }
  const double f = positive(v, path);
  if (f > 1e6) fail(path, "must be <= 1e6 (use \"max\" for as fast as possible)");
  return {Pace::realtime, f};
}

nlohmann::json pace_json(const Pace& p) {
  switch (p.kind) {
    case Pace::max:
      return "max";
    case Pace::manual:
      return "manual";
    case Pace::realtime:
      break;
  }
  return p.factor;
}

Scenario parse_scenario_text(std::string_view text, const ParseOptions& options) {
  return parse_scenario(parse_json_text(text), options);
}

}  // namespace tubeguard::api
