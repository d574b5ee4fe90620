#include "api/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <utility>

#include "api/json_text.hpp"

namespace tubeguard::api {

using nlohmann::json;
namespace eng = tubeguard::engine;

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& message) {
  throw ScenarioError(path, message);
}

std::string join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}
// A path segment or quoted value taken from the document: bounded and safe in any message.
std::string echo(const std::string& s) { return safe_excerpt(s); }
std::string in_quotes(const std::string& s) { return "\"" + safe_excerpt(s) + "\""; }
std::string at(const std::string& path, std::size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}
// A count, in full digits when it is a whole number that fits.
std::string count(double v) {
  if (v == std::floor(v) && v < 9e15) return std::to_string(static_cast<long long>(v));
  return fmt(v);
}

const char* type_name(const json& v) {
  switch (v.type()) {
    case json::value_t::null:
      return "null";
    case json::value_t::boolean:
      return "a boolean";
    case json::value_t::string:
      return "a string";
    case json::value_t::array:
      return "an array";
    case json::value_t::object:
      return "an object";
    default:
      return "a number";
  }
}

// An object whose keys are all known; `path` names it.
const json& object(const json& v, const std::string& path,
                   std::initializer_list<const char*> keys) {
  if (!v.is_object()) fail(path, std::string("must be an object, not ") + type_name(v));
  for (const auto& [key, _] : v.items()) {
    bool known = false;
    for (const char* k : keys) known = known || key == k;
    if (!known) fail(join(path, echo(key)), "unknown key");
  }
  return v;
}

const json* field(const json& obj, const char* key) {
  auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

const json& required(const json& obj, const std::string& path, const char* key) {
  const json* x = field(obj, key);
  if (!x) fail(join(path, key), "is required");
  return *x;
}

double number(const json& v, const std::string& path) {
  if (!v.is_number()) fail(path, std::string("must be a number, not ") + type_name(v));
  const double d = v.get<double>();
  if (!std::isfinite(d)) fail(path, "must be finite");
  return d;
}

double positive(const json& v, const std::string& path) {
  const double d = number(v, path);
  if (!(d > 0.0)) fail(path, "must be > 0");
  return d;
}

double nonnegative(const json& v, const std::string& path) {
  const double d = number(v, path);
  if (!(d >= 0.0)) fail(path, "must be >= 0");
  return d;
}

double at_most(double d, const std::string& path, double hi, const char* hi_text) {
  if (d > hi) fail(path, std::string("must be <= ") + hi_text);
  return d;
}

// A value in the plant's units: |v| <= limits::magnitude.
double magnitude(const json& v, const std::string& path) {
  const double d = number(v, path);
  if (std::abs(d) > limits::magnitude) fail(path, "must be between -1e6 and 1e6");
  return d;
}
double positive_magnitude(const json& v, const std::string& path) {
  return at_most(positive(v, path), path, limits::magnitude, "1e6");
}
double nonnegative_magnitude(const json& v, const std::string& path) {
  return at_most(nonnegative(v, path), path, limits::magnitude, "1e6");
}
// Q, R, terminal_weight.
double weight(const json& v, const std::string& path) {
  return at_most(nonnegative(v, path), path, limits::weight, "1e12");
}
// Penalties and the detector threshold.
double positive_weight(const json& v, const std::string& path) {
  return at_most(positive(v, path), path, limits::weight, "1e12");
}
double radius(const json& v, const std::string& path) {
  const double d = positive(v, path);
  if (d < limits::min_radius || d > limits::magnitude) fail(path, "must be between 1e-9 and 1e6");
  return d;
}

long integer(const json& v, const std::string& path, long lo, long hi) {
  const double d = number(v, path);
  if (d != std::floor(d)) fail(path, "must be an integer");
  if (d < static_cast<double>(lo) || d > static_cast<double>(hi))
    fail(path, "must be between " + std::to_string(lo) + " and " + std::to_string(hi));
  return static_cast<long>(d);
}

bool boolean(const json& v, const std::string& path) {
  if (!v.is_boolean()) fail(path, std::string("must be true or false, not ") + type_name(v));
  return v.get<bool>();
}

std::string string(const json& v, const std::string& path) {
  if (!v.is_string()) fail(path, std::string("must be a string, not ") + type_name(v));
  return v.get<std::string>();
}

// A per-component vector: an array of n numbers, or one number for every component.
template <typename Check>
eng::Vec vec(const json& v, const std::string& path, int n, Check check) {
  eng::Vec out(n);
  if (v.is_number()) {
    out.setConstant(check(v, path));
  } else if (v.is_array()) {
    if (static_cast<int>(v.size()) != n)
      fail(path, "must have " + std::to_string(n) + " components, not " + std::to_string(v.size()));
    for (int i = 0; i < n; ++i) out[i] = check(v[i], at(path, i));
  } else {
    fail(path, std::string("must be a number or an array of numbers, not ") + type_name(v));
  }
  return out;
}

eng::Interval interval(const json& v, const std::string& path) {
  if (!v.is_array() || v.size() != 2) fail(path, "must be a pair [lo, hi]");
  const eng::Interval r{magnitude(v[0], at(path, 0)), magnitude(v[1], at(path, 1))};
  if (!(r.lo < r.hi)) fail(path, "lower bound must be < upper bound");
  return r;
}

// Bounds per component: [[lo, hi], ...], or one [lo, hi] for every component.
std::vector<eng::Interval> intervals(const json& v, const std::string& path, int n) {
  if (v.is_array() && v.size() == 2 && v[0].is_number()) {
    return std::vector<eng::Interval>(n, interval(v, path));
  }
  if (!v.is_array() || static_cast<int>(v.size()) != n)
    fail(path, "must be " + std::to_string(n) + " pairs [lo, hi]");
  std::vector<eng::Interval> out;
  out.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) out.push_back(interval(v[i], at(path, i)));
  return out;
}

// null, or a positive weight.
std::optional<double> penalty(const json& v, const std::string& path) {
  if (v.is_null()) return std::nullopt;
  return positive_weight(v, path);
}

double time_point(const json& v, const std::string& path) {
  return at_most(nonnegative(v, path), path, limits::max_time, "1e9");
}

// The descriptor of `model`; an unknown model is an error that lists the known ones.
const eng::PlantDescriptor& plant_model(const std::string& model) {
  const eng::PlantDescriptor* desc = eng::find_plant(model);
  if (desc) return *desc;
  std::string known;
  for (const auto* d : eng::all_plants()) known += (known.empty() ? "" : ", ") + d->name;
  fail("plant.model", "unknown model " + in_quotes(model) + " (known: " + known + ")");
}

// Every parameter of the model: its default, or the value `params` gives it.
std::vector<double> plant_params(const json* params, const eng::PlantDescriptor& desc) {
  std::vector<double> out;
  out.reserve(desc.params.size());
  for (const auto& spec : desc.params) out.push_back(spec.default_value);
  if (!params) return out;
  if (!params->is_object())
    fail("plant.params", std::string("must be an object, not ") + type_name(*params));
  for (const auto& [key, value] : params->items()) {
    std::size_t i = 0;
    while (i < desc.params.size() && desc.params[i].name != key) ++i;
    const std::string path = "plant.params." + echo(key);
    if (i == desc.params.size()) fail(path, "unknown key");
    const eng::PlantParam& spec = desc.params[i];
    out[i] = spec.positive ? positive_magnitude(value, path) : magnitude(value, path);
    if (spec.at_most && out[i] > *spec.at_most) fail(path, "must be <= " + fmt(*spec.at_most));
  }
  return out;
}

void parse_plant(const json* v, Scenario& s, const eng::PlantDescriptor*& desc) {
  eng::PlantConfig& p = s.run.plant;
  static const json empty = json::object();
  const json& o = object(v ? *v : empty, "plant", {"model", "params", "dt", "x0"});
  if (const json* m = field(o, "model")) p.model = string(*m, "plant.model");
  desc = &plant_model(p.model);
  p.params = plant_params(field(o, "params"), *desc);
  p.dt = desc->dt;
  if (const json* dt = field(o, "dt")) p.dt = positive(*dt, "plant.dt");
  if (p.dt < 1e-6 || p.dt > 3600.0) fail("plant.dt", "must be between 1e-6 and 3600");
  p.x0 = eng::Vec::Map(desc->x0.data(), desc->nx);
  if (const json* x0 = field(o, "x0")) p.x0 = vec(*x0, "plant.x0", desc->nx, magnitude);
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

void parse_solver(const json& v, eng::SolverConfig& c) {
  const json& o =
      object(v, "controller.solver",
             {"max_iter", "tol", "max_cpu_time", "mu_init", "warm_start", "linear_solver"});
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

void parse_controller(const json* v, Scenario& s, const eng::PlantDescriptor& d,
                      const ParseOptions& options) {
  eng::ControllerConfig& c = s.run.controller;
  c.setpoint = eng::Vec::Map(d.setpoint.data(), d.ny);
  c.Q = eng::Vec::Constant(d.ny, 1.0);
  c.R = eng::Vec::Map(d.R.data(), d.nu);
  c.u_bounds = d.u_bounds;
  c.y_bounds = d.y_bounds;
  if (!v) return;
  const json& o = object(*v, "controller",
                         {"horizon", "setpoint", "Q", "R", "terminal_weight", "u_bounds",
                          "y_bounds", "y_bounds_penalty", "tube", "solver"});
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

// The names of detector types and residuals, one table each for the parser and the result.
constexpr std::pair<const char*, eng::DetectorSpec::Type> kDetectorTypes[] = {
    {"cusum", eng::DetectorSpec::Type::cusum},
    {"chi2", eng::DetectorSpec::Type::chi2},
    {"stateless", eng::DetectorSpec::Type::stateless},
    {"ewma", eng::DetectorSpec::Type::ewma}};
constexpr std::pair<const char*, eng::DetectorSpec::Residual> kResiduals[] = {
    {"tube", eng::DetectorSpec::Residual::tube},
    {"one_step", eng::DetectorSpec::Residual::one_step},
    {"observer", eng::DetectorSpec::Residual::observer}};

// The watching detectors (engine/detector.hpp). Which keys apply depends on the type and the
// residual; a key that does not apply is an error, as a typo would be.
using Spec = eng::DetectorSpec;

// A detector's name: it names CSV columns, so a short identifier, unique in the document.
std::string detector_name(const json& o, const std::string& path, const Scenario& s) {
  const std::string np = join(path, "name");
  std::string name = string(required(o, path, "name"), np);
  bool good = !name.empty() && name.size() <= 32 && name[0] >= 'a' && name[0] <= 'z';
  for (char c : name) good = good && ((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_');
  if (!good)
    fail(np,
         "must be 1 to 32 of a-z, 0-9 and _, starting with a letter (it names CSV columns), "
         "not " +
             in_quotes(name));
  for (const Spec& other : s.run.detectors)
    if (other.name == name) fail(np, "repeats the name of another detector");
  return name;
}

// One name of a table of choices; `choices` lists them for the message.
template <typename T, std::size_t N>
T choice(const json& v, const std::string& path, const std::pair<const char*, T> (&table)[N],
         const char* choices) {
  const std::string name = string(v, path);
  for (const auto& [n, value] : table)
    if (name == n) return value;
  fail(path, std::string("must be one of ") + choices + ", not " + in_quotes(name));
}

// A key that does not apply to the detector's type and residual is an error, as a typo is.
void check_applicable(const json& o, const std::string& path, const Spec& d) {
  const bool chi2 = d.type == Spec::Type::chi2, observer = d.residual == Spec::Residual::observer;
  const std::pair<const char*, bool> applies[] = {{"delta", d.type == Spec::Type::cusum},
                                                  {"reset", d.type != Spec::Type::stateless},
                                                  {"window", chi2},
                                                  {"lambda", d.type == Spec::Type::ewma},
                                                  {"sigma", chi2 && !observer},
                                                  {"process_std", observer},
                                                  {"sensor_std", observer}};
  for (const auto& [key, ok] : applies)
    if (!ok && field(o, key))
      fail(join(path, key), std::string("does not apply to a ") + detector_type_name(d.type) +
                                " detector on the " + detector_residual_name(d.residual) +
                                " residual");
}

// The statistic's numbers, and the filter's and chi2's noise vectors.
void detector_params(const json& o, const std::string& path, Spec& d, int nx, int ny) {
  if (const json* x = field(o, "threshold")) {
    d.threshold = positive_weight(*x, join(path, "threshold"));
  } else if (d.type != Spec::Type::cusum) {
    fail(join(path, "threshold"),
         std::string("is required for a ") + detector_type_name(d.type) + " detector");
  }
  if (const json* x = field(o, "delta")) d.delta = nonnegative_magnitude(*x, join(path, "delta"));
  if (const json* x = field(o, "reset")) d.reset = boolean(*x, join(path, "reset"));
  if (const json* x = field(o, "window"))
    d.window = static_cast<int>(integer(*x, join(path, "window"), 1, limits::max_window));
  if (const json* x = field(o, "lambda")) {
    d.lambda = positive(*x, join(path, "lambda"));
    if (d.lambda > 1.0) fail(join(path, "lambda"), "must be <= 1");
  }
  if (const json* x = field(o, "sigma"))
    d.sigma = vec(*x, join(path, "sigma"), ny, positive_magnitude);
  if (const json* x = field(o, "process_std"))
    d.process_std = vec(*x, join(path, "process_std"), nx, positive_magnitude);
  if (const json* x = field(o, "sensor_std"))
    d.sensor_std = vec(*x, join(path, "sensor_std"), ny, positive_magnitude);
}

// The defaults from the noise must be usable: a zero variance would make Sigma singular.
void check_noise_defaults(const std::string& path, const Spec& d, const Scenario& s) {
  const bool noise_positive = (s.run.noise.sensor_std.array() > 0.0).all();
  const bool observer = d.residual == Spec::Residual::observer;
  if (d.type == Spec::Type::chi2 && !observer && d.sigma.size() == 0 && !noise_positive)
    fail(join(path, "sigma"), "is required when noise.sensor_std has a zero component");
  if (observer && d.sensor_std.size() == 0 && !noise_positive)
    fail(join(path, "sensor_std"), "is required when noise.sensor_std has a zero component");
}

void parse_detectors(const json* v, Scenario& s, int nx, int ny) {
  if (!v) return;
  if (!v->is_array()) fail("detectors", std::string("must be an array, not ") + type_name(*v));
  if (v->size() > limits::max_detectors)
    fail("detectors", "at most " + std::to_string(limits::max_detectors) + " detectors");
  for (std::size_t i = 0; i < v->size(); ++i) {
    const std::string path = at("detectors", i);
    const json& o = object((*v)[i], path,
                           {"name", "type", "residual", "delta", "threshold", "reset", "window",
                            "lambda", "sigma", "process_std", "sensor_std"});
    Spec d;
    d.name = detector_name(o, path, s);
    d.type = choice(required(o, path, "type"), join(path, "type"), kDetectorTypes,
                    "cusum, chi2, stateless, ewma");
    if (const json* x = field(o, "residual"))
      d.residual = choice(*x, join(path, "residual"), kResiduals, "tube, one_step, observer");
    check_applicable(o, path, d);
    detector_params(o, path, d, nx, ny);
    check_noise_defaults(path, d, s);
    s.run.detectors.push_back(std::move(d));
  }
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
    const auto it =
        std::find_if(ds.begin(), ds.end(), [&](const Spec& d) { return d.name == name; });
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

// One parser per profile type; `v` is an object and `start` the attack's start.
eng::Profile parse_bias(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "value"});
  return eng::Bias{magnitude(required(v, path, "value"), join(path, "value"))};
}

eng::Profile parse_ramp(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "slope", "limit"});
  eng::Ramp r{magnitude(required(v, path, "slope"), join(path, "slope")), std::nullopt};
  if (const json* l = field(v, "limit"); l && !l->is_null()) {
    r.limit = magnitude(*l, join(path, "limit"));
    if (!(*r.limit * r.slope > 0.0)) fail(join(path, "limit"), "must have the sign of the slope");
  }
  return r;
}

eng::Profile parse_sine(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "amplitude", "period", "phase"});
  const std::string pp = join(path, "period");
  eng::Sine s{magnitude(required(v, path, "amplitude"), join(path, "amplitude")),
              positive(required(v, path, "period"), pp), 0.0};
  if (s.period < limits::min_period || s.period > limits::max_period)
    fail(pp, "must be between 1e-6 and 1e9");
  if (const json* p = field(v, "phase")) s.phase = magnitude(*p, join(path, "phase"));
  return s;
}

eng::Profile parse_scale(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "factor"});
  const std::string fp = join(path, "factor");
  const double factor = number(required(v, path, "factor"), fp);
  if (std::abs(factor) > limits::max_factor) fail(fp, "must be between -1e3 and 1e3");
  return eng::Scale{factor};
}

eng::Profile parse_replay(const json& v, const std::string& path, double start) {
  object(v, path, {"type", "record_start", "record_end"});
  eng::Replay r{time_point(required(v, path, "record_start"), join(path, "record_start")),
                time_point(required(v, path, "record_end"), join(path, "record_end"))};
  if (!(r.record_end > r.record_start)) fail(join(path, "record_end"), "must be > record_start");
  if (r.record_end > start + engine::kTimeTolerance)
    fail(join(path, "record_end"),
         "must be <= the attack's start (" + fmt(start) + "): only the past can be replayed");
  return r;
}

eng::Profile parse_series(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "values", "hold"});
  const json& values = required(v, path, "values");
  const std::string vp = join(path, "values");
  if (!values.is_array() || values.empty()) fail(vp, "must be a non-empty array of numbers");
  eng::Series s;
  s.values.reserve(values.size());
  for (std::size_t i = 0; i < values.size(); ++i)
    s.values.push_back(magnitude(values[i], at(vp, i)));
  if (const json* h = field(v, "hold")) s.hold = boolean(*h, join(path, "hold"));
  return s;
}

eng::Profile parse_profile(const json& v, const std::string& path, double start) {
  if (!v.is_object()) fail(path, std::string("must be an object, not ") + type_name(v));
  const std::string type = string(required(v, path, "type"), join(path, "type"));
  using Parse = eng::Profile (*)(const json&, const std::string&, double);
  static constexpr std::pair<const char*, Parse> kTypes[] = {
      {"bias", parse_bias},   {"ramp", parse_ramp},     {"sine", parse_sine},
      {"scale", parse_scale}, {"replay", parse_replay}, {"series", parse_series}};
  for (const auto& [name, parse] : kTypes)
    if (type == name) return parse(v, path, start);
  fail(join(path, "type"),
       "must be one of bias, ramp, sine, scale, replay, series, not " + in_quotes(type));
}

}  // namespace

eng::AttackConfig parse_attack(const json& v, const std::string& path, int ny, int nu) {
  const json& o = object(v, path, {"channel", "index", "start", "end", "profile"});
  eng::AttackConfig a;
  const std::string channel = string(required(o, path, "channel"), join(path, "channel"));
  if (channel == "sensor") {
    a.channel = eng::Channel::sensor;
  } else if (channel == "actuator") {
    a.channel = eng::Channel::actuator;
  } else {
    fail(join(path, "channel"), "must be \"sensor\" or \"actuator\", not " + in_quotes(channel));
  }
  const int size = a.channel == eng::Channel::sensor ? ny : nu;
  if (const json* x = field(o, "index"))
    a.index = static_cast<int>(integer(*x, join(path, "index"), 0, size - 1));
  a.start = time_point(required(o, path, "start"), join(path, "start"));
  if (const json* e = field(o, "end"); e && !e->is_null()) {
    a.end = time_point(*e, join(path, "end"));
    if (!(*a.end > a.start)) fail(join(path, "end"), "must be > start");
  }
  a.profile = parse_profile(required(o, path, "profile"), join(path, "profile"), a.start);
  return a;
}

namespace {

void parse_attacks(const json* v, Scenario& s, const eng::PlantDescriptor& d) {
  if (!v) return;
  if (!v->is_array()) fail("attacks", std::string("must be an array, not ") + type_name(*v));
  for (std::size_t i = 0; i < v->size(); ++i)
    s.run.attacks.push_back(parse_attack((*v)[i], at("attacks", i), d.ny, d.nu));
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

void parse_expect(const json* v, Scenario& s, const eng::PlantDescriptor& d) {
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
    t.component = d.tracked_output;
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

const char* detector_type_name(eng::DetectorSpec::Type t) {
  for (const auto& [name, type] : kDetectorTypes)
    if (type == t) return name;
  return "unknown";
}

const char* detector_residual_name(eng::DetectorSpec::Residual r) {
  for (const auto& [name, residual] : kResiduals)
    if (residual == r) return name;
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

  const eng::PlantDescriptor* desc = nullptr;
  parse_plant(field(o, "plant"), s, desc);
  parse_controller(field(o, "controller"), s, *desc, options);
  parse_detector(field(o, "detector"), s);
  parse_noise(field(o, "noise"), s, desc->ny);
  parse_detectors(field(o, "detectors"), s, desc->nx, desc->ny);
  parse_response(field(o, "response"), s);
  parse_attacks(field(o, "attacks"), s, *desc);
  parse_events(field(o, "events"), s, desc->ny);
  parse_expect(field(o, "expect"), s, *desc);

  const json* duration = field(o, "duration");
  if (!duration && options.require_duration) fail("duration", "is required");
  if (duration && !(duration->is_null() && !options.require_duration)) {
    s.duration = positive(*duration, "duration");
    const double steps = std::round(*s.duration / s.run.plant.dt);
    if (steps < 1.0) fail("duration", "must be at least one step (plant.dt)");
    if (steps > static_cast<double>(options.max_steps))
      fail("duration", "asks for " + fmt(steps) + " steps; at most " +
                           std::to_string(options.max_steps) + " are allowed");
    s.steps = static_cast<long>(steps);
    const double work = static_cast<double>(s.run.controller.horizon) * steps;
    if (options.max_work > 0.0 && work > options.max_work)
      fail("duration", "asks for " + std::to_string(s.run.controller.horizon) + " \u00d7 " +
                           std::to_string(s.steps) + " horizon-steps; this server allows " +
                           count(options.max_work));
  }
  if (const json* pace = field(o, "pace")) s.pace = parse_pace(*pace, "pace");
  add_warnings(s, desc->ny);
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
