#include "engine/model.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <map>
#include <numbers>
#include <utility>

#include "engine/compiled_model.hpp"
#include "engine/expr/expr.hpp"

namespace tubeguard::engine {

ModelError::ModelError(std::string where, int position, const std::string& message)
    : std::runtime_error(where + (position > 0 ? ": at " + std::to_string(position) + ": " : ": ") +
                         message),
      where_(std::move(where)),
      position_(position),
      message_(message) {}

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

}  // namespace tubeguard::engine
