#include "engine/model.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <map>
#include <numbers>
#include <utility>

#include "engine/expr/expr.hpp"
#include "engine/plant.hpp"
#include "engine/steady_state.hpp"

namespace tubeguard::engine {

ModelError::ModelError(std::string where, int position, const std::string& message)
    : std::runtime_error(where + (position > 0 ? ": at " + std::to_string(position) + ": " : ": ") +
                         message),
      where_(std::move(where)),
      position_(position),
      message_(message) {}

class CompiledModel {
 public:
  ModelSpec spec;
  std::shared_ptr<const expr::Tape> model_step, true_step;
  std::vector<int> measured;  // the state each output reads, -1 for an expression
  // The outputs that are expressions of the states (their indices, in order) on tapes over x:
  // the controller's smooth copy and the simulated sensor's exact one (null when there are none).
  std::vector<int> computed;
  std::shared_ptr<const expr::Tape> model_out, true_out;
};

namespace {

using expr::Node;
using expr::Op;

constexpr const char* kReserved[] = {"dt",  "pi",   "sqrt", "exp", "log", "sin", "cos",
                                     "tan", "tanh", "atan", "abs", "pow", "min", "max"};

bool valid_name(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  auto alpha = [](char c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_'; };
  if (!alpha(s[0])) return false;
  return std::all_of(s.begin(), s.end(),
                     [&](char c) { return alpha(c) || (c >= '0' && c <= '9'); });
}

std::string indexed(const std::string& key, std::size_t i) {
  return key + "[" + std::to_string(i) + "]";
}

std::string dynamics_key(const ModelDynamics& d) {
  return d.kind == ModelDynamics::Kind::ode ? "ode" : "map";
}

// What a name of the document is.
struct Symbol {
  enum Kind { state, input, param, define } kind;
  int index;
};

class Checker {
 public:
  Checker(const ModelSpec& s, const ModelBounds& b) : s_(s), b_(b) {}

  std::map<std::string, Symbol, std::less<>> names() {
    count("states", s_.states.size(), 1, kMaxDim);
    count("inputs", s_.inputs.size(), 1, kMaxDim);
    count("outputs", s_.outputs.size(), 1, kMaxDim);
    count("params", s_.params.size(), 0, b_.max_count);
    count("defines", s_.defines.size(), 0, b_.max_count);
    for (std::size_t i = 0; i < s_.states.size(); ++i)
      add("states", i, s_.states[i].name, {Symbol::state, static_cast<int>(i)});
    for (std::size_t i = 0; i < s_.inputs.size(); ++i)
      add("inputs", i, s_.inputs[i].name, {Symbol::input, static_cast<int>(i)});
    for (std::size_t i = 0; i < s_.params.size(); ++i)
      add("params", i, s_.params[i].name, {Symbol::param, static_cast<int>(i)});
    for (std::size_t i = 0; i < s_.defines.size(); ++i)
      add("defines", i, s_.defines[i].name, {Symbol::define, static_cast<int>(i)});
    return std::move(names_);
  }

  void dynamics(const ModelDynamics& d, const std::string& key) {
    const std::string eq = key + "." + dynamics_key(d);
    if (d.equations.size() != s_.states.size())
      throw ModelError(eq, 0,
                       "needs one equation per state: " + std::to_string(s_.states.size()) +
                           ", not " + std::to_string(d.equations.size()));
    if (d.kind == ModelDynamics::Kind::ode && (d.substeps < 1 || d.substeps > b_.max_substeps))
      throw ModelError(key + ".substeps", 0,
                       "must be between 1 and " + std::to_string(b_.max_substeps));
  }

 private:
  void count(const char* key, std::size_t n, int lo, int hi) {
    if (n < static_cast<std::size_t>(lo) || n > static_cast<std::size_t>(hi))
      throw ModelError(key, 0,
                       "needs " + std::to_string(lo) + " to " + std::to_string(hi) +
                           " entries, not " + std::to_string(n));
  }

  void add(const char* key, std::size_t i, const std::string& name, Symbol sym) {
    const std::string where = indexed(key, i) + ".name";
    if (!valid_name(name))
      throw ModelError(where, 0,
                       "must be a name of letters, digits and '_' (up to 64), not a digit first");
    for (const char* r : kReserved)
      if (name == r) throw ModelError(where, 0, "'" + name + "' is reserved");
    if (names_.count(name))
      throw ModelError(where, 0, "'" + name + "' is already a name of the model");
    names_.emplace(name, sym);
  }

  const ModelSpec& s_;
  const ModelBounds& b_;
  std::map<std::string, Symbol, std::less<>> names_;
};

// Records the document's expressions on a graph: each define and equation parsed with the
// states bound to the nodes of a stage, so an integrator's stages are the same text again.
class Recorder {
 public:
  Recorder(const ModelSpec& s, const std::map<std::string, Symbol, std::less<>>& names,
           expr::Bounds bounds)
      : s_(s), names_(names), g_(bounds) {}

  expr::Graph& graph() { return g_; }

  std::vector<Node> vars() {
    std::vector<Node> x;
    for (std::size_t i = 0; i < s_.states.size(); ++i) x.push_back(g_.var(static_cast<int>(i)));
    return x;
  }

  // dx/dt (ode) or x+ (map) at the states x.
  std::vector<Node> equations(const ModelDynamics& d, const std::string& key,
                              const std::vector<Node>& x) {
    std::vector<Node> defs;
    for (std::size_t i = 0; i < s_.defines.size(); ++i)
      defs.push_back(parse(s_.defines[i].expr, indexed("defines", i) + ".expr", x, defs));
    std::vector<Node> out;
    const std::string eq = key + "." + dynamics_key(d);
    for (std::size_t i = 0; i < d.equations.size(); ++i)
      out.push_back(parse(d.equations[i], indexed(eq, i), x, defs));
    return out;
  }

  // The computed outputs at the states (the defines parsed with them, inputs as vars).
  std::vector<Node> outputs(const std::vector<int>& computed) {
    const std::vector<Node> x = vars();
    std::vector<Node> defs;
    for (std::size_t i = 0; i < s_.defines.size(); ++i)
      defs.push_back(parse(s_.defines[i].expr, indexed("defines", i) + ".expr", x, defs));
    std::vector<Node> out;
    for (const int i : computed) {
      const auto k = static_cast<std::size_t>(i);
      out.push_back(parse(s_.outputs[k].expr, indexed("outputs", k) + ".expr", x, defs));
    }
    return out;
  }

  // The first input `node` depends on (-1: none), walking the graph once.
  int input_in(Node node, std::vector<char>& seen) const {
    const int nx = static_cast<int>(s_.states.size());
    seen.resize(g_.size(), 0);
    std::vector<Node> stack{node};
    while (!stack.empty()) {
      const Node n = stack.back();
      stack.pop_back();
      if (n < 0 || seen[static_cast<std::size_t>(n)]) continue;
      seen[static_cast<std::size_t>(n)] = 1;
      const expr::Graph::Entry& e = g_.at(n);
      if (e.op == Op::var && e.n >= nx) return e.n - nx;
      stack.push_back(e.a);
      stack.push_back(e.b);
    }
    return -1;
  }

  std::vector<Node> step(const ModelDynamics& d, const std::string& key) {
    std::vector<Node> x = vars();
    if (d.kind == ModelDynamics::Kind::map) return equations(d, key, x);
    const Node dt = dt_node();
    const Node h = d.substeps == 1 ? dt : g_.apply(Op::div, dt, g_.constant(d.substeps));
    for (int k = 0; k < d.substeps; ++k) {
      x = d.integrator == ModelDynamics::Integrator::euler ? euler(d, key, x, h)
                                                           : rk4(d, key, x, h);
    }
    return x;
  }

 private:
  Node dt_node() { return g_.param(static_cast<int>(s_.params.size())); }

  // x + h f(x)
  std::vector<Node> euler(const ModelDynamics& d, const std::string& key,
                          const std::vector<Node>& x, Node h) {
    const std::vector<Node> f = equations(d, key, x);
    std::vector<Node> out;
    for (std::size_t i = 0; i < x.size(); ++i)
      out.push_back(g_.apply(Op::add, x[i], g_.apply(Op::mul, h, f[i])));
    return out;
  }

  std::vector<Node> along(const std::vector<Node>& x, Node h, const std::vector<Node>& k) {
    std::vector<Node> out;
    for (std::size_t i = 0; i < x.size(); ++i)
      out.push_back(g_.apply(Op::add, x[i], g_.apply(Op::mul, h, k[i])));
    return out;
  }

  // The classic fourth-order Runge-Kutta step.
  std::vector<Node> rk4(const ModelDynamics& d, const std::string& key, const std::vector<Node>& x,
                        Node h) {
    const Node half = g_.apply(Op::div, h, g_.constant(2.0));
    const Node sixth = g_.apply(Op::div, h, g_.constant(6.0));
    const Node two = g_.constant(2.0);
    const std::vector<Node> k1 = equations(d, key, x);
    const std::vector<Node> k2 = equations(d, key, along(x, half, k1));
    const std::vector<Node> k3 = equations(d, key, along(x, half, k2));
    const std::vector<Node> k4 = equations(d, key, along(x, h, k3));
    std::vector<Node> sum;
    for (std::size_t i = 0; i < x.size(); ++i) {
      Node s = g_.apply(Op::add, k1[i], g_.apply(Op::mul, two, k2[i]));
      s = g_.apply(Op::add, s, g_.apply(Op::mul, two, k3[i]));
      sum.push_back(g_.apply(Op::add, s, k4[i]));
    }
    return along(x, sixth, sum);
  }

  Node parse(const std::string& text, const std::string& where, const std::vector<Node>& x,
             const std::vector<Node>& defs) {
    const expr::Lookup lookup = [&](std::string_view name) -> std::optional<Node> {
      if (name == "dt") return dt_node();
      if (name == "pi") return g_.constant(std::numbers::pi);
      const auto it = names_.find(name);
      if (it == names_.end()) return std::nullopt;
      const Symbol& s = it->second;
      switch (s.kind) {
        case Symbol::state:
          return x[static_cast<std::size_t>(s.index)];
        case Symbol::input:
          return g_.var(static_cast<int>(s_.states.size()) + s.index);
        case Symbol::param:
          return g_.param(s.index);
        case Symbol::define:
          if (static_cast<std::size_t>(s.index) < defs.size())
            return defs[static_cast<std::size_t>(s.index)];
          return std::nullopt;  // a define may use only the ones before it
      }
      return std::nullopt;
    };
    try {
      return expr::parse(text, g_, lookup);
    } catch (const expr::Error& e) {
      throw ModelError(where, e.position(), e.message());
    }
  }

  const ModelSpec& s_;
  const std::map<std::string, Symbol, std::less<>>& names_;
  expr::Graph g_;
};

// An output that is a state's name measures that state; any other is an expression of the
// states (computed).
void check_outputs(const ModelSpec& s, const std::map<std::string, Symbol, std::less<>>& names,
                   std::vector<int>& measured, std::vector<int>& computed) {
  for (std::size_t i = 0; i < s.outputs.size(); ++i) {
    const ModelOutput& o = s.outputs[i];
    const std::string& e = o.expr.empty() ? o.name : o.expr;
    const auto it = names.find(e);
    if (it != names.end() && it->second.kind == Symbol::state) {
      measured.push_back(it->second.index);
    } else {
      if (o.expr.empty())
        throw ModelError(indexed("outputs", i) + ".expr", 0,
                         "is needed: '" + o.name + "' is not the name of a state");
      measured.push_back(-1);
      computed.push_back(static_cast<int>(i));
    }
  }
  if (s.tracked_output < 0 || s.tracked_output >= static_cast<int>(s.outputs.size()))
    throw ModelError("tracked_output", 0, "must be one of the outputs");
}

// The step recorded once, a tape for each domain (the same graph, so the tapes differ only in
// their domain rule).
std::vector<std::shared_ptr<const expr::Tape>> record(
    const ModelSpec& s, const ModelBounds& b,
    const std::map<std::string, Symbol, std::less<>>& names, const ModelDynamics& d,
    const std::string& key, std::initializer_list<expr::Domain> domains) {
  // The graph of a whole step may hold every tape entry and the nodes no output reaches.
  Recorder rec(s, names,
               {.max_text = b.max_text, .max_depth = b.max_depth, .max_nodes = 2 * b.max_tape});
  std::vector<Node> out;
  try {
    out = rec.step(d, key);
  } catch (const ModelError& e) {
    if (e.position() > 0) throw;
    throw ModelError(key, 0,
                     "the recorded step is longer than " + std::to_string(b.max_tape) +
                         " entries (fewer substeps, or a smaller model)");
  }
  const int nx = static_cast<int>(s.states.size()), nu = static_cast<int>(s.inputs.size());
  std::vector<std::shared_ptr<const expr::Tape>> tapes;
  try {
    for (const expr::Domain domain : domains)
      // The simulated plant's step (exact) is never differentiated twice: no Hessian lists.
      tapes.push_back(std::make_shared<const expr::Tape>(
          rec.graph(), out, nx + nu, static_cast<int>(s.params.size()) + 1, domain, s.smoothing,
          b.max_tape, domain == expr::Domain::smooth));
    return tapes;
  } catch (const expr::Error& e) {
    throw ModelError(key, 0, e.message() + " (fewer substeps, or a smaller model)");
  }
}

// The computed outputs, a tape for each domain over the states alone: an output that depends
// on an input is an error (y = h(x): the controller's rows and the filter are built on that).
void record_outputs(CompiledModel& m, const ModelBounds& b,
                    const std::map<std::string, Symbol, std::less<>>& names) {
  if (m.computed.empty()) return;
  const ModelSpec& s = m.spec;
  Recorder rec(s, names,
               {.max_text = b.max_text, .max_depth = b.max_depth, .max_nodes = 2 * b.max_tape});
  const std::vector<Node> out = rec.outputs(m.computed);
  std::vector<char> seen;
  for (std::size_t k = 0; k < out.size(); ++k)
    if (const int u = rec.input_in(out[k], seen); u >= 0)
      throw ModelError(indexed("outputs", static_cast<std::size_t>(m.computed[k])) + ".expr", 0,
                       "depends on the input '" + s.inputs[static_cast<std::size_t>(u)].name +
                           "': an output is a function of the states alone");
  const int nx = static_cast<int>(s.states.size()), nc = static_cast<int>(s.params.size()) + 1;
  try {
    m.model_out = std::make_shared<const expr::Tape>(rec.graph(), out, nx, nc, expr::Domain::smooth,
                                                     s.smoothing, b.max_tape);
    m.true_out = std::make_shared<const expr::Tape>(rec.graph(), out, nx, nc, expr::Domain::exact,
                                                    s.smoothing, b.max_tape, false);
  } catch (const expr::Error& e) {
    throw ModelError("outputs", 0, e.message());
  }
}

// Every expression of the document parsed once, at the states: the document's own size.
void count_nodes(const ModelSpec& s, const ModelBounds& b,
                 const std::map<std::string, Symbol, std::less<>>& names,
                 const std::vector<int>& computed) {
  Recorder rec(s, names,
               {.max_text = b.max_text, .max_depth = b.max_depth, .max_nodes = b.max_nodes});
  const std::vector<Node> x = rec.vars();
  rec.equations(s.dynamics, "dynamics", x);
  if (s.true_dynamics) rec.equations(*s.true_dynamics, "true_dynamics", x);
  if (!computed.empty()) rec.outputs(computed);
}

}  // namespace

std::shared_ptr<const CompiledModel> compile_model(ModelSpec spec, const ModelBounds& bounds) {
  Checker check(spec, bounds);
  const auto names = check.names();
  check.dynamics(spec.dynamics, "dynamics");
  if (spec.true_dynamics) check.dynamics(*spec.true_dynamics, "true_dynamics");
  if (!(spec.dt > 0.0) || !std::isfinite(spec.dt)) throw ModelError("dt", 0, "must be > 0");
  if (!(spec.smoothing > 0.0) || !std::isfinite(spec.smoothing))
    throw ModelError("smoothing", 0, "must be > 0");
  auto m = std::make_shared<CompiledModel>();
  check_outputs(spec, names, m->measured, m->computed);
  count_nodes(spec, bounds, names, m->computed);
  if (spec.true_dynamics) {
    m->model_step =
        record(spec, bounds, names, spec.dynamics, "dynamics", {expr::Domain::smooth})[0];
    m->true_step =
        record(spec, bounds, names, *spec.true_dynamics, "true_dynamics", {expr::Domain::exact})[0];
  } else {
    // The true plant is the model: one recording for both (a third of the compile time).
    const auto tapes = record(spec, bounds, names, spec.dynamics, "dynamics",
                              {expr::Domain::smooth, expr::Domain::exact});
    m->model_step = tapes[0];
    m->true_step = tapes[1];
  }
  m->spec = std::move(spec);
  record_outputs(*m, bounds, names);
  return m;
}

const ModelSpec& spec(const CompiledModel& model) { return model.spec; }

Dims dims(const CompiledModel& model) {
  return {static_cast<int>(model.spec.states.size()), static_cast<int>(model.spec.outputs.size()),
          static_cast<int>(model.spec.inputs.size())};
}

int measured(const CompiledModel& model, int output) {
  return model.measured[static_cast<std::size_t>(output)];
}

TapeFigures tape_figures(const CompiledModel& model) {
  return {model.model_step->length(), model.model_step->varying_length(), model.true_step->length(),
          model.true_step->varying_length()};
}

namespace {

// What a string holds beside itself: nothing while it fits in the string (the short-string
// buffer), else its capacity and the terminating 0.
std::size_t text_bytes(const std::string& s) {
  return s.capacity() > std::string().capacity() ? s.capacity() + 1 : 0;
}

std::size_t spec_bytes(const ModelSpec& s) {
  std::size_t n =
      sizeof(ModelSpec) + text_bytes(s.name) + text_bytes(s.summary) + text_bytes(s.source);
  for (const ModelState& x : s.states) n += sizeof(x) + text_bytes(x.name) + text_bytes(x.unit);
  for (const ModelInput& x : s.inputs) n += sizeof(x) + text_bytes(x.name) + text_bytes(x.unit);
  for (const ModelOutput& x : s.outputs)
    n += sizeof(x) + text_bytes(x.name) + text_bytes(x.unit) + text_bytes(x.expr);
  for (const ModelParam& x : s.params) n += sizeof(x) + text_bytes(x.name) + text_bytes(x.unit);
  for (const ModelDefine& x : s.defines) n += sizeof(x) + text_bytes(x.name) + text_bytes(x.expr);
  for (const ModelDynamics* d : {&s.dynamics, s.true_dynamics ? &*s.true_dynamics : nullptr})
    if (d)
      for (const std::string& e : d->equations) n += sizeof(std::string) + text_bytes(e);
  return n;
}

}  // namespace

ModelBytes memory_bytes(const CompiledModel& model) {
  ModelBytes m;
  m.compiled = sizeof(CompiledModel) + spec_bytes(model.spec) + model.model_step->memory_bytes() +
               model.measured.capacity() * sizeof(int);
  if (model.true_step != model.model_step) m.compiled += model.true_step->memory_bytes();
  m.compiled += model.computed.capacity() * sizeof(int);
  if (model.model_out)
    m.compiled += model.model_out->memory_bytes() + model.true_out->memory_bytes();
  // ModelPlant's own arrays are of nx + nu and nx (nx + nu) doubles and nx intervals.
  const Dims d = dims(model);
  const auto nz = static_cast<std::size_t>(d.nx) + static_cast<std::size_t>(d.nu);
  m.plant = model.model_step->evaluator_bytes() + model.true_step->evaluator_bytes() +
            (nz + static_cast<std::size_t>(d.nx) * nz) * sizeof(double) +
            static_cast<std::size_t>(d.nx) * sizeof(Interval);
  if (model.model_out)
    m.plant += model.model_out->evaluator_bytes() + model.true_out->evaluator_bytes();
  return m;
}

namespace {

std::vector<double> with_dt(std::span<const double> params, double dt) {
  std::vector<double> c(params.begin(), params.end());
  c.push_back(dt);
  return c;
}

// A plant of a compiled model: the controller's model and the simulated plant are its two
// tapes, each with its own evaluator (and so its own work arrays: a plant is one session's).
class ModelPlant final : public Plant {
 public:
  ModelPlant(std::shared_ptr<const CompiledModel> m, std::span<const double> params, double dt)
      : m_(std::move(m)),
        nx_(static_cast<int>(m_->spec.states.size())),
        nu_(static_cast<int>(m_->spec.inputs.size())),
        model_(m_->model_step, with_dt(params, dt)),
        truth_(m_->true_step, with_dt(params, dt)),
        z_(static_cast<std::size_t>(nx_ + nu_)),
        jac_(static_cast<std::size_t>(nx_ * (nx_ + nu_))) {
    clamp_.reserve(static_cast<std::size_t>(nx_));
    for (const ModelState& s : m_->spec.states) clamp_.push_back(s.clamp);
    if (m_->model_out) {
      out_model_.emplace(m_->model_out, with_dt(params, dt));
      out_true_.emplace(m_->true_out, with_dt(params, dt));
    }
  }

  int nx() const override { return nx_; }
  int nu() const override { return nu_; }
  int ny() const override { return static_cast<int>(m_->measured.size()); }
  int measured(int i) const override { return m_->measured[static_cast<std::size_t>(i)]; }
  int computed_outputs() const override { return static_cast<int>(m_->computed.size()); }

  void output_values(const double* x, double* w, double* jac) const override {
    if (!out_model_) return;
    if (jac)
      out_model_->jacobian(x, w, jac);
    else
      out_model_->value(x, w);
  }
  void output_hessian(const double* x, const double* lambda, double* h) const override {
    if (out_model_) out_model_->hessian(x, lambda, h);
  }
  void true_output_values(const double* x, double* w) const override {
    if (out_true_) out_true_->value(x, w);
  }

  void f(const double* x, const double* u, double* xn) const override {
    model_.value(load(x, u), xn);
  }

  void jacobian(const double* x, const double* u, double* fx, double* fu) const override {
    model_.jacobian(load(x, u), nullptr, jac_.data());
    split(fx, fu);
  }

  void hessian(const double* x, const double* u, const double* lambda, double* h) const override {
    model_.hessian(load(x, u), lambda, h);
  }

  // The exact step, then the clamps as std::max(lo, v) would (an empty tank holds +0), except
  // that a NaN stays one, so that the run fails on it rather than hiding it at the edge.
  void true_step(const double* x, const double* u, double* xn) const override {
    truth_.value(load(x, u), xn);
    for (int i = 0; i < nx_; ++i) {
      const Interval& c = clamp_[static_cast<std::size_t>(i)];
      if (std::isnan(xn[i])) continue;
      if (c.lo > -kInf) xn[i] = (c.lo < xn[i]) ? xn[i] : c.lo;
      if (c.hi < kInf) xn[i] = (xn[i] < c.hi) ? xn[i] : c.hi;
    }
  }

  // The equilibrium of the simulated plant's exact step at the setpoint (engine/steady_state).
  void steady_input(const double* setpoint, double* u) const override {
    const ModelSpec& s = m_->spec;
    std::vector<int> held, held_computed;  // the state, or -1 and the computed output's place
    std::vector<double> target;
    const int ny = static_cast<int>(m_->measured.size());
    for (const int i : held_outputs(ny, nu_, s.tracked_output)) {
      held.push_back(m_->measured[static_cast<std::size_t>(i)]);
      const auto e = std::find(m_->computed.begin(), m_->computed.end(), i);
      held_computed.push_back(static_cast<int>(e - m_->computed.begin()));
      target.push_back(setpoint[i]);
    }
    SteadyProblem p;
    p.nx = nx_;
    p.nu = nu_;
    p.measured = held;
    p.setpoint = target;
    p.clamp = clamp_;
    const auto ne = static_cast<int>(m_->computed.size());
    std::vector<double> w(static_cast<std::size_t>(ne)),
        wj(static_cast<std::size_t>(ne) * static_cast<std::size_t>(nx_));
    if (ne > 0)
      p.outputs = [&](const double* x, double* y, double* grad) {
        out_true_->jacobian(x, w.data(), wj.data());
        for (std::size_t k = 0; k < held.size(); ++k) {
          if (held[k] >= 0) continue;
          const int e = held_computed[k];
          y[k] = w[static_cast<std::size_t>(e)];
          for (int c = 0; grad && c < nx_; ++c)
            grad[static_cast<std::ptrdiff_t>(k) * nx_ + c] =
                wj[static_cast<std::size_t>(c) * static_cast<std::size_t>(ne) +
                   static_cast<std::size_t>(e)];
        }
      };
    p.step = [this](const double* x, const double* uu, double* xn, double* fx, double* fu) {
      truth_.jacobian(load(x, uu), xn, jac_.data());
      split(fx, fu);
    };
    std::vector<double> xg(static_cast<std::size_t>(nx_)), ug(static_cast<std::size_t>(nu_));
    for (int i = 0; i < nx_; ++i) xg[i] = guess(s.states[i].x0, clamp_[i]);
    for (int j = 0; j < nu_; ++j) ug[j] = 0.5 * (s.inputs[j].bounds.lo + s.inputs[j].bounds.hi);
    const SteadyResult r = solve_steady(p, xg.data(), ug.data());
    for (int j = 0; j < nu_; ++j) u[j] = r.u[j];
  }

  void project(double* x) const override {
    for (int i = 0; i < nx_; ++i) {
      const Interval& c = clamp_[static_cast<std::size_t>(i)];
      if (x[i] < c.lo) x[i] = c.lo;
      if (x[i] > c.hi) x[i] = c.hi;
    }
  }

  double safety_limit(int i) const override {
    return m_->spec.states[static_cast<std::size_t>(i)].limit;
  }

  // Its own arrays (what memory_bytes(model).plant counts, without the object itself: the
  // evaluators' work arrays and the step's buffers).
  std::size_t own_bytes() const {
    return model_.memory_bytes() + truth_.memory_bytes() +
           (out_model_ ? out_model_->memory_bytes() + out_true_->memory_bytes() : 0) +
           (z_.capacity() + jac_.capacity()) * sizeof(double) +
           clamp_.capacity() * sizeof(Interval);
  }

 private:
  // A start inside the clamp, off its edges (where a root's slope is 0 or infinite).
  static double guess(double x0, const Interval& c) {
    if (x0 > c.lo && x0 < c.hi) return x0;
    if (c.lo > -kInf && c.hi < kInf) return 0.5 * (c.lo + c.hi);
    if (c.lo > -kInf) return c.lo + 0.5;
    if (c.hi < kInf) return c.hi - 0.5;
    return x0;
  }

  const double* load(const double* x, const double* u) const {
    std::copy_n(x, nx_, z_.data());
    std::copy_n(u, nu_, z_.data() + nx_);
    return z_.data();
  }

  void split(double* fx, double* fu) const {
    const auto n = static_cast<std::ptrdiff_t>(nx_) * nx_;
    std::copy_n(jac_.data(), n, fx);
    std::copy_n(jac_.data() + n, static_cast<std::ptrdiff_t>(nx_) * nu_, fu);
  }

  std::shared_ptr<const CompiledModel> m_;
  int nx_, nu_;
  mutable expr::Evaluator model_, truth_;
  mutable std::optional<expr::Evaluator> out_model_, out_true_;
  mutable std::vector<double> z_, jac_;
  std::vector<Interval> clamp_;
};

}  // namespace

std::size_t plant_memory_bytes(const Plant& plant) {
  const auto* p = dynamic_cast<const ModelPlant*>(&plant);
  return p ? p->own_bytes() : 0;
}

std::unique_ptr<Plant> make_plant(std::shared_ptr<const CompiledModel> model,
                                  std::span<const double> params, double dt) {
  return std::make_unique<ModelPlant>(std::move(model), params, dt);
}

}  // namespace tubeguard::engine
