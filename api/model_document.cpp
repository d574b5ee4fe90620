#include "api/model_document.hpp"

#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "api/validate.hpp"

namespace tubeguard::api {

using nlohmann::json;
namespace eng = tubeguard::engine;
using namespace validate;

namespace {

// The names an expression may not take for its own: the step, the constant and the functions.
constexpr const char* kReserved[] = {"dt",  "pi",   "sqrt", "exp", "log", "sin", "cos",
                                     "tan", "tanh", "atan", "abs", "pow", "min", "max"};

bool identifier(std::string_view s) {
  const auto letter = [](char c) {
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_';
  };
  if (s.empty() || s.size() > limits::max_model_name || !letter(s[0])) return false;
  for (char c : s)
    if (!letter(c) && !(c >= '0' && c <= '9')) return false;
  return true;
}

std::string name_of(const json& v, const std::string& path) {
  std::string name = string(v, path);
  if (!identifier(name))
    fail(path, "must be a name of 1 to " + std::to_string(limits::max_model_name) +
                   " of A-Z, a-z, 0-9 and _, not starting with a digit, not " + in_quotes(name));
  return name;
}

std::string text(const json& v, const std::string& path, std::size_t max_bytes) {
  std::string s = string(v, path);
  if (s.size() > max_bytes)
    fail(path, "must be at most " + std::to_string(max_bytes) + " bytes, not " +
                   std::to_string(s.size()));
  return s;
}

// One expression's text; what it says is compile_model's to check.
std::string expression(const json& v, const std::string& path) {
  std::string s = text(v, path, eng::ModelBounds{}.max_text);
  if (s.find_first_not_of(" \t\r\n") == std::string::npos) fail(path, "must not be empty");
  return s;
}

// The names expressions read (states, inputs, params, defines): unique across all of them.
class Names {
 public:
  explicit Names(const std::string& model) : prefix_(model.empty() ? 0 : model.size() + 1) {}

  // `path`: the name's own ("...states[0].name"), under the model's path.
  std::string claim(const json& v, const std::string& path) {
    std::string name = name_of(v, path);
    for (const char* r : kReserved)
      if (name == r) fail(path, in_quotes(name) + " is reserved (dt, pi and the functions' names)");
    for (const auto& [other, where] : taken_)
      if (other == name) fail(path, "repeats " + in_quotes(name) + ", the name of " + where);
    // Named by its entry ("states[0]"), as a repeated output is.
    constexpr std::string_view suffix = ".name";
    taken_.emplace_back(name, path.substr(prefix_, path.size() - prefix_ - suffix.size()));
    return name;
  }

 private:
  std::size_t prefix_;                                      // of the model's path in a name's
  std::vector<std::pair<std::string, std::string>> taken_;  // name, its path in the model
};

// The array at `key`, of lo (0 or 1) to hi entries (`what` names them in the message).
const json& entries(const json& o, const std::string& path, const char* key, std::size_t lo,
                    std::size_t hi, const char* what) {
  static const json none = json::array();
  const json* v = field(o, key);
  if (!v && lo > 0) fail(join(path, key), "is required");
  if (!v) return none;
  if (!v->is_array()) fail(join(path, key), std::string("must be an array, not ") + type_name(*v));
  if (v->size() < lo) fail(join(path, key), "must not be empty");
  if (v->size() > hi)
    fail(join(path, key),
         "at most " + std::to_string(hi) + " " + what + ", not " + std::to_string(v->size()));
  return *v;
}

// [lo, hi] where null is unbounded on that side.
eng::Interval open_interval(const json& v, const std::string& path) {
  if (!v.is_array() || v.size() != 2) fail(path, "must be a pair [lo, hi] (null: unbounded)");
  const eng::Interval r{v[0].is_null() ? -eng::kInf : magnitude(v[0], at(path, 0)),
                        v[1].is_null() ? eng::kInf : magnitude(v[1], at(path, 1))};
  if (!(r.lo < r.hi)) fail(path, "lower bound must be < upper bound");
  return r;
}

std::string unit(const json& o, const std::string& path) {
  const json* u = field(o, "unit");
  return u ? text(*u, join(path, "unit"), limits::max_model_unit) : std::string();
}

void parse_states(const json& o, const std::string& path, eng::ModelSpec& m, Names& names) {
  const json& a = entries(o, path, "states", 1, eng::kMaxDim, "states");
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string p = at(join(path, "states"), i);
    const json& s = object(a[i], p, {"name", "unit", "x0", "clamp", "limit"});
    eng::ModelState st;
    st.name = names.claim(required(s, p, "name"), join(p, "name"));
    st.unit = unit(s, p);
    if (const json* x = field(s, "x0")) st.x0 = magnitude(*x, join(p, "x0"));
    if (const json* x = field(s, "clamp")) st.clamp = open_interval(*x, join(p, "clamp"));
    if (st.x0 < st.clamp.lo || st.x0 > st.clamp.hi)
      fail(join(p, "x0"), "must be within the state's clamp");
    if (const json* x = field(s, "limit")) st.limit = magnitude(*x, join(p, "limit"));
    m.states.push_back(std::move(st));
  }
}

void parse_inputs(const json& o, const std::string& path, eng::ModelSpec& m, Names& names) {
  const json& a = entries(o, path, "inputs", 1, eng::kMaxDim, "inputs");
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string p = at(join(path, "inputs"), i);
    const json& s = object(a[i], p, {"name", "unit", "bounds", "weight"});
    eng::ModelInput in;
    in.name = names.claim(required(s, p, "name"), join(p, "name"));
    in.unit = unit(s, p);
    in.bounds = interval(required(s, p, "bounds"), join(p, "bounds"));
    if (const json* x = field(s, "weight")) in.weight = positive_weight(*x, join(p, "weight"));
    m.inputs.push_back(std::move(in));
  }
}

// A parameter's value against its own range and sign.
void check_param(const eng::ModelParam& pm, const std::string& p) {
  if (pm.range.lo > pm.range.hi) fail(join(p, "max"), "must be >= min");
  if (pm.value < pm.range.lo || pm.value > pm.range.hi)
    fail(join(p, "value"),
         "must be between min and max (" + fmt(pm.range.lo) + " and " + fmt(pm.range.hi) + ")");
  if (pm.positive && !(pm.value > 0.0)) fail(join(p, "value"), "must be > 0 (positive is true)");
}

void parse_params(const json& o, const std::string& path, eng::ModelSpec& m, Names& names) {
  const json& a = entries(o, path, "params", 0,
                          static_cast<std::size_t>(eng::ModelBounds{}.max_count), "params");
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string p = at(join(path, "params"), i);
    const json& s = object(a[i], p, {"name", "value", "unit", "min", "max", "positive", "source"});
    eng::ModelParam pm;
    pm.name = names.claim(required(s, p, "name"), join(p, "name"));
    pm.unit = unit(s, p);
    pm.value = number(required(s, p, "value"), join(p, "value"));
    if (const json* x = field(s, "min")) pm.range.lo = number(*x, join(p, "min"));
    if (const json* x = field(s, "max")) pm.range.hi = number(*x, join(p, "max"));
    if (const json* x = field(s, "positive")) pm.positive = boolean(*x, join(p, "positive"));
    if (const json* x = field(s, "source")) text(*x, join(p, "source"), limits::max_model_text);
    check_param(pm, p);
    m.params.push_back(std::move(pm));
  }
}

void parse_defines(const json& o, const std::string& path, eng::ModelSpec& m, Names& names) {
  const json& a = entries(o, path, "defines", 0,
                          static_cast<std::size_t>(eng::ModelBounds{}.max_count), "defines");
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string p = at(join(path, "defines"), i);
    const json& s = object(a[i], p, {"name", "expr"});
    eng::ModelDefine d;
    d.name = names.claim(required(s, p, "name"), join(p, "name"));
    d.expr = expression(required(s, p, "expr"), join(p, "expr"));
    m.defines.push_back(std::move(d));
  }
}

// Outputs have names of their own (an output "h1" measures the state "h1").
void parse_outputs(const json& o, const std::string& path, eng::ModelSpec& m) {
  const json& a = entries(o, path, "outputs", 1, eng::kMaxDim, "outputs");
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string p = at(join(path, "outputs"), i);
    const json& s = object(a[i], p, {"name", "unit", "expr", "setpoint", "bounds"});
    eng::ModelOutput out;
    out.name = name_of(required(s, p, "name"), join(p, "name"));
    for (std::size_t j = 0; j < i; ++j)
      if (m.outputs[j].name == out.name)
        fail(join(p, "name"),
             "repeats " + in_quotes(out.name) + ", the name of " + at("outputs", j));
    out.unit = unit(s, p);
    // Without `expr` the output measures the state of its name; with it, any expression of
    // the states (compile_model checks it).
    out.expr = out.name;
    if (const json* x = field(s, "expr")) {
      out.expr = expression(*x, join(p, "expr"));
    } else {
      bool state = false;
      for (const eng::ModelState& st : m.states) state = state || st.name == out.name;
      if (!state)
        fail(join(p, "name"),
             "is not the name of a state: an output that computes its value "
             "from the states needs `expr`");
    }
    if (const json* x = field(s, "setpoint")) out.setpoint = magnitude(*x, join(p, "setpoint"));
    if (const json* x = field(s, "bounds")) out.bounds = open_interval(*x, join(p, "bounds"));
    m.outputs.push_back(std::move(out));
  }
}

void parse_tracked(const json& o, const std::string& path, eng::ModelSpec& m) {
  const json* v = field(o, "tracked_output");
  if (!v) return;
  const std::string p = join(path, "tracked_output");
  const std::string name = string(*v, p);
  for (std::size_t i = 0; i < m.outputs.size(); ++i)
    if (m.outputs[i].name == name) {
      m.tracked_output = static_cast<int>(i);
      return;
    }
  fail(p, "no such output: " + in_quotes(name));
}

eng::ModelDynamics parse_dynamics(const json& v, const std::string& path, std::size_t nx) {
  const json& o = object(v, path, {"ode", "map", "integrator", "substeps"});
  const json *ode = field(o, "ode"), *map = field(o, "map");
  if (!ode && !map) fail(path, "must have \"ode\" or \"map\"");
  if (ode && map) fail(join(path, "map"), "cannot be given with \"ode\"");
  eng::ModelDynamics d;
  d.kind = ode ? eng::ModelDynamics::Kind::ode : eng::ModelDynamics::Kind::map;
  const std::string ep = join(path, ode ? "ode" : "map");
  const json& eqs = ode ? *ode : *map;
  if (!eqs.is_array()) fail(ep, std::string("must be an array, not ") + type_name(eqs));
  if (eqs.size() != nx)
    fail(ep, "must have one equation per state (" + std::to_string(nx) + "), not " +
                 std::to_string(eqs.size()));
  for (std::size_t i = 0; i < eqs.size(); ++i) d.equations.push_back(expression(eqs[i], at(ep, i)));
  for (const char* key : {"integrator", "substeps"})
    if (map && field(o, key)) fail(join(path, key), "does not apply to a map");
  if (const json* x = field(o, "integrator")) {
    const std::string name = string(*x, join(path, "integrator"));
    if (name != "euler" && name != "rk4")
      fail(join(path, "integrator"), "must be \"euler\" or \"rk4\", not " + in_quotes(name));
    d.integrator = name == "euler" ? eng::ModelDynamics::Integrator::euler
                                   : eng::ModelDynamics::Integrator::rk4;
  }
  if (const json* x = field(o, "substeps"))
    d.substeps =
        static_cast<int>(integer(*x, join(path, "substeps"), 1, eng::ModelBounds{}.max_substeps));
  return d;
}

void parse_header(const json& o, const std::string& path, eng::ModelSpec& m) {
  m.name = name_of(required(o, path, "name"), join(path, "name"));
  if (const json* x = field(o, "summary"))
    m.summary = text(*x, join(path, "summary"), limits::max_model_text);
  if (const json* x = field(o, "source"))
    m.source = text(*x, join(path, "source"), limits::max_model_text);
  if (const json* x = field(o, "dt")) {
    m.dt = positive(*x, join(path, "dt"));
    if (m.dt < 1e-6 || m.dt > 3600.0) fail(join(path, "dt"), "must be between 1e-6 and 3600");
  }
  if (const json* x = field(o, "smoothing"))
    m.smoothing = positive_magnitude(*x, join(path, "smoothing"));
}

}  // namespace

eng::ModelSpec parse_model_document(const json& doc, const std::string& path) {
  const json& o =
      object(doc, path,
             {"name", "summary", "source", "dt", "states", "inputs", "outputs", "tracked_output",
              "params", "defines", "dynamics", "smoothing", "true_dynamics"});
  eng::ModelSpec m;
  parse_header(o, path, m);
  Names names(path);
  parse_states(o, path, m, names);
  parse_inputs(o, path, m, names);
  parse_params(o, path, m, names);
  parse_defines(o, path, m, names);
  parse_outputs(o, path, m);
  parse_tracked(o, path, m);
  m.dynamics =
      parse_dynamics(required(o, path, "dynamics"), join(path, "dynamics"), m.states.size());
  if (const json* x = field(o, "true_dynamics"))
    m.true_dynamics = parse_dynamics(*x, join(path, "true_dynamics"), m.states.size());
  return m;
}

std::shared_ptr<const eng::CompiledModel> compile_model_spec(eng::ModelSpec spec,
                                                             const std::string& path) {
  try {
    return eng::compile_model(std::move(spec));
  } catch (const eng::ModelError& e) {
    fail(
        e.where().empty() ? path : join(path, e.where()),
        e.position() > 0 ? "at " + std::to_string(e.position()) + ": " + e.message() : e.message());
  }
}

std::shared_ptr<const eng::CompiledModel> load_model_document(const json& doc,
                                                              const std::string& path) {
  return compile_model_spec(parse_model_document(doc, path), path);
}

}  // namespace tubeguard::api
