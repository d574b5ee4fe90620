// The tape and its evaluator. The tape holds the entries that depend on consts alone first
// (computed once, when an Evaluator binds them) and then those that depend on a var (the
// "varying" ones, the only ones a step evaluates and differentiates); both parts keep the
// graph's order, which is topological since an operand always exists before its user.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/expr/expr.hpp"
#include "engine/expr/ops.hpp"

namespace tubeguard::engine::expr {

namespace {

struct Item {
  double value;  // a constant's value
  Node a, b;     // operands: positions on the tape (-1: none)
  int n;         // powi's exponent; var/param's index
  Op op;
};

// x * y, but 0 where either is 0 whatever the other is: a tangent or adjoint of 0 carries nothing
// through an infinite partial (the exact root at a tiny positive level), and a partial of 0 (the
// side min or max does not take) nothing of an infinite tangent.
inline double term(double x, double y) { return x == 0.0 || y == 0.0 ? 0.0 : x * y; }

}  // namespace

struct Tape::Impl {
  std::vector<Item> items;
  std::size_t first_varying = 0;
  std::vector<std::int32_t> nonlinear;  // varying positions whose partials are work arrays
  std::vector<std::int32_t> outputs;    // positions
  std::vector<std::int32_t> var_at;     // each var's position, -1 when the tape does not use it
  int n_vars = 0, n_consts = 0;
  Domain domain = Domain::exact;
  ops::Rule rule;

  // Per var v, for the Hessian: `active`, the entries whose adjoint's tangent in direction v
  // can be nonzero (the entries with a second derivative and an operand that depends on v, and
  // everything they depend on), last first; `tangent`, those of them that depend on v, first
  // first. Empty when the tape is too large for them (n_vars * length past kMaxDirections).
  struct Direction {
    std::vector<std::int32_t> active, tangent;
  };
  std::vector<Direction> directions;
  static constexpr std::size_t kMaxDirections = 1u << 22;

  void build_directions();
};

namespace {

// Whether an entry has a second derivative (as far as its op tells).
bool second_order(const Item& e, std::size_t first_varying) {
  if (e.op == Op::mul)
    return static_cast<std::size_t>(e.a) >= first_varying &&
           static_cast<std::size_t>(e.b) >= first_varying;
  if (e.op == Op::powi) return e.n != 0 && e.n != 1;
  return ops::nonlinear(e.op) && e.op != Op::neg;
}

}  // namespace

// The per-direction lists in one pass over the tape: a split would walk it twice.
// NOLINTNEXTLINE(readability-function-cognitive-complexity)
void Tape::Impl::build_directions() {
  const std::size_t n = items.size(), fv = first_varying;
  if (n_vars == 0 || static_cast<std::size_t>(n_vars) * (n - fv) > kMaxDirections) return;
  directions.resize(static_cast<std::size_t>(n_vars));
  std::vector<std::uint8_t> dep(n), act(n);
  auto varying = [fv](Node x) { return x >= 0 && static_cast<std::size_t>(x) >= fv; };
  for (int v = 0; v < n_vars; ++v) {
    const std::int32_t pv = var_at[static_cast<std::size_t>(v)];
    if (pv < 0) continue;
    std::fill(dep.begin(), dep.end(), 0);
    std::fill(act.begin(), act.end(), 0);
    for (std::size_t i = static_cast<std::size_t>(pv); i < n; ++i) {
      const Item& e = items[i];
      const bool da = varying(e.a) && dep[static_cast<std::size_t>(e.a)];
      const bool db = varying(e.b) && dep[static_cast<std::size_t>(e.b)];
      dep[i] = i == static_cast<std::size_t>(pv) || da || db;
      if ((da || db) && second_order(e, fv)) act[i] = 1;
    }
    Direction& d = directions[static_cast<std::size_t>(v)];
    for (std::size_t i = n; i-- > fv;) {
      if (!act[i]) continue;
      const Item& e = items[i];
      if (varying(e.a)) act[static_cast<std::size_t>(e.a)] = 1;
      if (varying(e.b)) act[static_cast<std::size_t>(e.b)] = 1;
      d.active.push_back(static_cast<std::int32_t>(i));
    }
    for (auto it = d.active.rbegin(); it != d.active.rend(); ++it)
      if (dep[static_cast<std::size_t>(*it)]) d.tangent.push_back(*it);
  }
}

// The marking, the two parts' order and the bounds of one recording, as the header says them.
// NOLINTNEXTLINE(readability-function-size,readability-function-cognitive-complexity)
Tape::Tape(const Graph& graph, std::span<const Node> outputs, int n_vars, int n_consts,
           Domain domain, double smoothing, std::size_t max_length, bool hessian_lists)
    : impl_(std::make_unique<Impl>()) {
  if (n_vars < 0 || n_consts < 0) throw std::invalid_argument("expr::Tape: negative count");
  if (!(smoothing > 0.0) || !std::isfinite(smoothing))
    throw std::invalid_argument("expr::Tape: the smoothing must be positive and finite");
  Impl& t = *impl_;
  t.n_vars = n_vars;
  t.n_consts = n_consts;
  t.domain = domain;
  t.rule = {domain == Domain::smooth, smoothing * smoothing};

  const std::size_t size = graph.size();
  Node top = -1;
  for (const Node o : outputs) {
    if (o < 0 || static_cast<std::size_t>(o) >= size)
      throw std::invalid_argument("expr::Tape: an output is not a node of the graph");
    top = std::max(top, o);
  }
  // 0: unreached, 1: reached, 2: reached and depends on a var.
  std::vector<std::uint8_t> mark(static_cast<std::size_t>(top + 1), 0);
  for (const Node o : outputs) mark[static_cast<std::size_t>(o)] = 1;
  std::size_t length = 0;
  for (Node i = top; i >= 0; --i) {
    if (!mark[static_cast<std::size_t>(i)]) continue;
    ++length;
    const Graph::Entry& e = graph.at(i);
    if (e.a >= 0) mark[static_cast<std::size_t>(e.a)] = 1;
    if (e.b >= 0) mark[static_cast<std::size_t>(e.b)] = 1;
  }
  if (length > max_length)
    throw Error(0, "tape of " + std::to_string(length) + " entries, more than " +
                       std::to_string(max_length));

  std::size_t varying = 0;
  for (Node i = 0; i <= top; ++i) {
    auto& m = mark[static_cast<std::size_t>(i)];
    if (!m) continue;
    const Graph::Entry& e = graph.at(i);
    if (e.op == Op::var && e.n >= n_vars)
      throw std::invalid_argument("expr::Tape: var " + std::to_string(e.n) + " of " +
                                  std::to_string(n_vars));
    if (e.op == Op::param && e.n >= n_consts)
      throw std::invalid_argument("expr::Tape: param " + std::to_string(e.n) + " of " +
                                  std::to_string(n_consts));
    const bool v = e.op == Op::var || (e.a >= 0 && mark[static_cast<std::size_t>(e.a)] == 2) ||
                   (e.b >= 0 && mark[static_cast<std::size_t>(e.b)] == 2);
    if (v) {
      m = 2;
      ++varying;
    }
  }

  // Positions: the const-only entries, then the varying ones, each part in the graph's order.
  std::vector<Node> position(static_cast<std::size_t>(top + 1), -1);
  Node next_const = 0, next_varying = static_cast<Node>(length - varying);
  for (Node i = 0; i <= top; ++i) {
    const auto m = mark[static_cast<std::size_t>(i)];
    if (m) position[static_cast<std::size_t>(i)] = m == 2 ? next_varying++ : next_const++;
  }
  t.first_varying = length - varying;
  t.items.resize(length);
  t.var_at.assign(static_cast<std::size_t>(n_vars), -1);
  for (Node i = 0; i <= top; ++i) {
    const Node p = position[static_cast<std::size_t>(i)];
    if (p < 0) continue;
    const Graph::Entry& e = graph.at(i);
    t.items[static_cast<std::size_t>(p)] = {
        e.value, e.a >= 0 ? position[static_cast<std::size_t>(e.a)] : -1,
        e.b >= 0 ? position[static_cast<std::size_t>(e.b)] : -1, e.n, e.op};
    if (e.op == Op::var) t.var_at[static_cast<std::size_t>(e.n)] = p;
  }
  for (std::size_t i = t.first_varying; i < length; ++i)
    if (ops::nonlinear(t.items[i].op)) t.nonlinear.push_back(static_cast<std::int32_t>(i));
  for (const Node o : outputs) t.outputs.push_back(position[static_cast<std::size_t>(o)]);
  if (hessian_lists) t.build_directions();
}

Tape::~Tape() = default;

int Tape::n_vars() const { return impl_->n_vars; }
int Tape::n_consts() const { return impl_->n_consts; }
int Tape::n_outputs() const { return static_cast<int>(impl_->outputs.size()); }
std::size_t Tape::length() const { return impl_->items.size(); }
std::size_t Tape::varying_length() const { return impl_->items.size() - impl_->first_varying; }
Domain Tape::domain() const { return impl_->domain; }

namespace {

template <class T>
std::size_t bytes_of(const std::vector<T>& v) {
  return v.capacity() * sizeof(T);
}

// Evaluator::Impl's arrays: nine of a value per entry, and the vars of the last forward sweep.
constexpr std::size_t kPerEntry = 9 * sizeof(double);

}  // namespace

std::size_t Tape::memory_bytes() const {
  const Impl& t = *impl_;
  std::size_t n = sizeof(Tape) + sizeof(Impl) + bytes_of(t.items) + bytes_of(t.nonlinear) +
                  bytes_of(t.outputs) + bytes_of(t.var_at) + bytes_of(t.directions);
  for (const Impl::Direction& d : t.directions) n += bytes_of(d.active) + bytes_of(d.tangent);
  return n;
}

struct Evaluator::Impl {
  std::shared_ptr<const Tape> keep;
  const Tape::Impl& t;
  std::size_t fv, n;  // first varying position, length
  std::vector<double> val, adj, dot, adjdot, fa, fb, faa, fab, fbb, last;
  bool have_values = false;
  int have_partials = 0;  // 1: first, 2: second too

  Impl(std::shared_ptr<const Tape> tape, const Tape::Impl& impl)
      : keep(std::move(tape)), t(impl), fv(impl.first_varying), n(impl.items.size()) {
    for (auto* v : {&val, &adj, &dot, &adjdot, &fa, &fb, &faa, &fab, &fbb}) v->assign(n, 0.0);
    last.assign(static_cast<std::size_t>(t.n_vars), 0.0);
  }

  double compute(const Item& e, const double* vars, const double* consts,
                 const ops::Rule& rule) const {
    switch (e.op) {
      case Op::constant:
        return e.value;
      case Op::var:
        return vars[e.n];
      case Op::param:
        return consts[e.n];
      default: {
        const double a = val[static_cast<std::size_t>(e.a)];
        const double b = e.b >= 0 ? val[static_cast<std::size_t>(e.b)] : 0.0;
        return ops::value(e.op, a, b, e.n, rule);
      }
    }
  }

  void bind(std::span<const double> consts) {
    if (consts.size() != static_cast<std::size_t>(t.n_consts))
      throw std::invalid_argument("expr::Evaluator: " + std::to_string(consts.size()) +
                                  " consts for a tape of " + std::to_string(t.n_consts));
    // What depends on consts alone is never differentiated, and no iterate moves it: it is
    // computed exactly in either domain (sqrt(2 g / height) is the root of its value).
    const ops::Rule exact{false, t.rule.s2};
    for (std::size_t i = 0; i < fv; ++i)
      val[i] = compute(t.items[i], nullptr, consts.data(), exact);
    have_values = false;
    have_partials = 0;
  }

  void forward(const double* vars) {
    const std::size_t bytes = last.size() * sizeof(double);
    if (have_values && (bytes == 0 || std::memcmp(vars, last.data(), bytes) == 0)) return;
    if (bytes != 0) std::memcpy(last.data(), vars, bytes);
    // The common operations inline (the same expressions as ops::value), the rest through it.
    const Item* items = t.items.data();
    double* v = val.data();
    const bool smooth = t.rule.smooth;
    for (std::size_t i = fv; i < n; ++i) {
      const Item& e = items[i];
      switch (e.op) {
        case Op::var:
          v[i] = vars[e.n];
          break;
        case Op::add:
          v[i] = v[e.a] + v[e.b];
          break;
        case Op::sub:
          v[i] = v[e.a] - v[e.b];
          break;
        case Op::mul:
          v[i] = v[e.a] * v[e.b];
          break;
        case Op::div:
          v[i] = v[e.a] / v[e.b];
          break;
        case Op::neg:
          v[i] = -v[e.a];
          break;
        case Op::sqrt: {
          const double a = v[e.a];
          if (smooth)
            v[i] = a <= 0.0 ? std::sqrt(kEdge) : std::sqrt(a + kEdge);
          else
            v[i] = a <= 0.0 ? 0.0 : std::sqrt(a);
          break;
        }
        default:
          v[i] = compute(e, vars, nullptr, t.rule);
          break;
      }
    }
    have_values = true;
    have_partials = 0;
  }

  template <bool kSecond>
  void partials() {
    if (have_partials >= (kSecond ? 2 : 1)) return;
    for (const std::int32_t i : t.nonlinear) {
      const auto u = static_cast<std::size_t>(i);
      const Item& e = t.items[u];
      const double a = val[static_cast<std::size_t>(e.a)];
      const double b = e.b >= 0 ? val[static_cast<std::size_t>(e.b)] : 0.0;
      const ops::Partials p = ops::partials<kSecond>(e.op, a, b, e.n, val[u], t.rule);
      fa[u] = p.fa;
      fb[u] = p.fb;
      if (kSecond) {
        faa[u] = p.faa;
        fab[u] = p.fab;
        fbb[u] = p.fbb;
      }
    }
    have_partials = kSecond ? 2 : 1;
  }

  // The adjoints of the entries below `top` from those set on [fv, top], last entry first: one
  // switch over the operations, the hot loop of every Jacobian and Hessian.
  // NOLINTNEXTLINE(readability-function-cognitive-complexity)
  void reverse(std::size_t top) {
    const Item* items = t.items.data();
    for (std::size_t i = top + 1; i-- > fv;) {
      const double g = adj[i];
      if (g == 0.0) continue;
      const Item& e = items[i];
      const auto a = static_cast<std::size_t>(e.a), b = static_cast<std::size_t>(e.b);
      const bool va = e.a >= 0 && a >= fv, vb = e.b >= 0 && b >= fv;
      switch (e.op) {
        case Op::constant:
        case Op::var:
        case Op::param:
          break;
        case Op::add:
          if (va) adj[a] += g;
          if (vb) adj[b] += g;
          break;
        case Op::sub:
          if (va) adj[a] += g;
          if (vb) adj[b] += -g;
          break;
        case Op::mul:
          if (va) adj[a] += g * val[b];
          if (vb) adj[b] += g * val[a];
          break;
        case Op::div: {
          const double q = g / val[b];
          if (va) adj[a] += q;
          if (vb) adj[b] += -(q * val[i]);
          break;
        }
        case Op::neg:
          if (va) adj[a] += -g;
          break;
        default:
          if (va) adj[a] += term(g, fa[i]);
          if (vb) adj[b] += term(g, fb[i]);
          break;
      }
    }
  }

  // The tangent of entry i in the direction of var v.
  void tangent_at(std::size_t i, int v) {
    const Item& e = t.items[i];
    const auto a = static_cast<std::size_t>(e.a), b = static_cast<std::size_t>(e.b);
    switch (e.op) {
      case Op::constant:
      case Op::param:
        break;
      case Op::var:
        dot[i] = e.n == v ? 1.0 : 0.0;
        break;
      case Op::add:
        dot[i] = dot[a] + dot[b];
        break;
      case Op::sub:
        dot[i] = dot[a] - dot[b];
        break;
      case Op::mul:
        dot[i] = dot[a] * val[b] + val[a] * dot[b];
        break;
      case Op::neg:
        dot[i] = -dot[a];
        break;
      default:
        dot[i] = term(dot[a], fa[i]) + (e.b >= 0 ? term(dot[b], fb[i]) : 0.0);
        break;
    }
  }

  // Entry i's part of the tangents of the adjoints (adj: of sum_o w_o out_o; dot: the tangent).
  // One switch over the operations, as reverse(): split, it would be read in two places.
  // NOLINTNEXTLINE(readability-function-cognitive-complexity)
  void second_at(std::size_t i) {
    const double g = adj[i], gd = adjdot[i];
    if (g == 0.0 && gd == 0.0) return;
    const Item& e = t.items[i];
    const auto a = static_cast<std::size_t>(e.a), b = static_cast<std::size_t>(e.b);
    const bool va = e.a >= 0 && a >= fv, vb = e.b >= 0 && b >= fv;
    switch (e.op) {
      case Op::constant:
      case Op::var:
      case Op::param:
        break;
      case Op::add:
        if (va) adjdot[a] += gd;
        if (vb) adjdot[b] += gd;
        break;
      case Op::sub:
        if (va) adjdot[a] += gd;
        if (vb) adjdot[b] -= gd;
        break;
      case Op::neg:
        if (va) adjdot[a] -= gd;
        break;
      case Op::mul:
        if (va) adjdot[a] += gd * val[b] + g * dot[b];
        if (vb) adjdot[b] += gd * val[a] + g * dot[a];
        break;
      default: {
        const double da = dot[a], db = e.b >= 0 ? dot[b] : 0.0;
        if (squared_lost(e.op, i)) {
          second_squared(e, va, vb, g, gd, da, db, i);
          break;
        }
        if (va) adjdot[a] += term(gd, fa[i]) + term(g, term(da, faa[i]) + term(db, fab[i]));
        if (vb) adjdot[b] += term(gd, fb[i]) + term(g, term(da, fab[i]) + term(db, fbb[i]));
        break;
      }
    }
  }

  // log's f'' = -f'^2 and div's -1/b^2 and 2c/b^2 lose everything to underflow (or overflow)
  // where f' or 1/b is far from 1 while the tangent it multiplies is not: log of 2^-x^7 has
  // f' = 1e218 and a tangent of 1e-218. There the products are taken a factor at a time; only
  // there, so that every other result keeps its bits.
  [[nodiscard]] bool squared_lost(Op op, std::size_t i) const {
    if (op != Op::log && op != Op::div) return false;
    const double f = fa[i], ff = op == Op::log ? faa[i] : fab[i];
    return f != 0.0 && std::isfinite(f) && (ff == 0.0 || !std::isfinite(ff));
  }

  void second_squared(const Item& e, bool va, bool vb, double g, double gd, double da, double db,
                      std::size_t i) {
    const auto a = static_cast<std::size_t>(e.a), b = static_cast<std::size_t>(e.b);
    const double f = fa[i];  // log: 1/a; div: 1/b
    if (e.op == Op::log) {
      if (va) adjdot[a] += term(gd, f) - term(g, term(term(da, f), f));
      return;
    }
    // d/da = f, d/db = -c f; second: fab = -f^2, fbb = 2 c f^2.
    const double c = val[i];
    if (va) adjdot[a] += term(gd, f) - term(g, term(term(db, f), f));
    if (vb)
      adjdot[b] +=
          term(gd, fb[i]) + term(g, -term(term(da, f), f) + 2.0 * term(term(term(db, f), f), c));
  }

  [[nodiscard]] std::size_t memory_bytes() const {
    std::size_t b = sizeof(Evaluator) + sizeof(Impl);
    for (const auto* v : {&val, &adj, &dot, &adjdot, &fa, &fb, &faa, &fab, &fbb, &last})
      b += bytes_of(*v);
    return b;
  }

  // Column v of the Hessian into adjdot at the vars' entries (0 where no second derivative
  // reaches them). With the tape's lists, only the entries that direction can touch.

  void direction(int v, std::size_t pv) {
    for (const std::int32_t p : t.var_at)
      if (p >= 0) adjdot[static_cast<std::size_t>(p)] = 0.0;
    if (!t.directions.empty()) {
      const auto& d = t.directions[static_cast<std::size_t>(v)];
      for (const std::int32_t i : d.active) {
        dot[static_cast<std::size_t>(i)] = 0.0;
        adjdot[static_cast<std::size_t>(i)] = 0.0;
      }
      for (const std::int32_t i : d.tangent) tangent_at(static_cast<std::size_t>(i), v);
      for (const std::int32_t i : d.active) second_at(static_cast<std::size_t>(i));
      return;
    }
    std::fill(dot.begin() + static_cast<std::ptrdiff_t>(fv),
              dot.begin() + static_cast<std::ptrdiff_t>(pv), 0.0);
    for (std::size_t i = pv; i < n; ++i) tangent_at(i, v);
    std::fill(adjdot.begin() + static_cast<std::ptrdiff_t>(fv), adjdot.end(), 0.0);
    for (std::size_t i = n; i-- > fv;) second_at(i);
  }
};

Evaluator::Evaluator(std::shared_ptr<const Tape> tape, std::span<const double> consts) {
  if (!tape) throw std::invalid_argument("expr::Evaluator: no tape");
  const Tape::Impl& t = *tape->impl_;
  impl_ = std::make_unique<Impl>(std::move(tape), t);
  impl_->bind(consts);
}

Evaluator::~Evaluator() = default;
Evaluator::Evaluator(Evaluator&&) noexcept = default;

void Evaluator::bind(std::span<const double> consts) { impl_->bind(consts); }

void Evaluator::value(const double* vars, double* out) {
  Impl& m = *impl_;
  m.forward(vars);
  for (std::size_t o = 0; o < m.t.outputs.size(); ++o)
    out[o] = m.val[static_cast<std::size_t>(m.t.outputs[o])];
}

void Evaluator::jacobian(const double* vars, double* out, double* jac) {
  Impl& m = *impl_;
  m.forward(vars);
  m.partials<false>();
  const std::size_t no = m.t.outputs.size();
  const auto nv = static_cast<std::size_t>(m.t.n_vars);
  for (std::size_t o = 0; o < no; ++o) {
    const auto p = static_cast<std::size_t>(m.t.outputs[o]);
    if (out) out[o] = m.val[p];
    for (std::size_t v = 0; v < nv; ++v) jac[v * no + o] = 0.0;
    if (p < m.fv) continue;
    std::fill(m.adj.begin() + static_cast<std::ptrdiff_t>(m.fv),
              m.adj.begin() + static_cast<std::ptrdiff_t>(p), 0.0);
    m.adj[p] = 1.0;
    m.reverse(p);
    for (std::size_t v = 0; v < nv; ++v) {
      const std::int32_t at = m.t.var_at[v];
      // A var after the output on the tape is not one of its operands (and its adjoint is
      // another output's).
      if (at >= 0 && static_cast<std::size_t>(at) <= p)
        jac[v * no + o] = m.adj[static_cast<std::size_t>(at)];
    }
  }
}

void Evaluator::hessian(const double* vars, const double* weights, double* h) {
  Impl& m = *impl_;
  m.forward(vars);
  m.partials<true>();
  const auto nv = static_cast<std::size_t>(m.t.n_vars);
  std::fill(h, h + nv * nv, 0.0);
  if (m.fv == m.n) return;
  std::fill(m.adj.begin() + static_cast<std::ptrdiff_t>(m.fv), m.adj.end(), 0.0);
  for (std::size_t o = 0; o < m.t.outputs.size(); ++o) {
    const auto p = static_cast<std::size_t>(m.t.outputs[o]);
    if (p >= m.fv) m.adj[p] += weights[o];
  }
  m.reverse(m.n - 1);
  for (std::size_t v = 0; v < nv; ++v) {
    const std::int32_t pv = m.t.var_at[v];
    if (pv < 0) continue;
    m.direction(static_cast<int>(v), static_cast<std::size_t>(pv));
    // Column v below the diagonal, mirrored: the result is symmetric to the bit.
    for (std::size_t w = v; w < nv; ++w) {
      const std::int32_t pw = m.t.var_at[w];
      const double x = pw >= 0 ? m.adjdot[static_cast<std::size_t>(pw)] : 0.0;
      h[v * nv + w] = x;
      h[w * nv + v] = x;
    }
  }
}

std::size_t Evaluator::memory_bytes() const { return impl_->memory_bytes(); }

std::size_t Tape::evaluator_bytes() const {
  return sizeof(Evaluator) + sizeof(Evaluator::Impl) + impl_->items.size() * kPerEntry +
         static_cast<std::size_t>(impl_->n_vars) * sizeof(double);
}

}  // namespace tubeguard::engine::expr
