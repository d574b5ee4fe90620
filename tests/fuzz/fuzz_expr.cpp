// The expression language (engine/expr/expr.hpp): parser, graph, tape and derivatives, against
// their promises. Input: up to three expressions, one a line, then optionally ';' and bytes
// that place the point (four vars x0..x3, three params p0..p2). For each domain rule:
// - parse() either gives a node or throws Error with a position inside the text (or 0) and a
//   printable message, and nothing else;
// - the tape's values are those of an independent interpreter of the graph, to the bit, the same
//   from a fresh evaluator, after moving elsewhere and back, and from jacobian();
// - the Hessian is symmetric to the bit;
// - where the function is smooth and well conditioned at the point (central, forward and
//   backward differences agree, and no intermediate is so large that rounding swamps a
//   difference), the Jacobian agrees with central differences of the values and the Hessian
//   with central differences of the Jacobian.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "engine/expr/expr.hpp"
#include "tests/fuzz/fuzz.hpp"

using namespace tubeguard::engine::expr;
using tubeguard::fuzz::fail;
using tubeguard::fuzz::require;

namespace {

constexpr int kVars = 4, kConsts = 3;
constexpr double kSmooth = 1e-2;  // the fuzz's smoothing of abs/min/max

// How much the run checked, printed at exit with TUBEGUARD_FUZZ_EXPR_STATS set: inputs that
// parsed, tapes evaluated, points whose derivatives were judged, derivatives compared.
struct Stats {
  unsigned long parsed = 0, tapes = 0, points = 0, compared = 0;
  ~Stats() {
    if (std::getenv("TUBEGUARD_FUZZ_EXPR_STATS"))
      std::fprintf(stderr, "fuzz_expr: %lu parsed, %lu tapes, %lu points judged, %lu compared\n",
                   parsed, tapes, points, compared);
  }
} stats;

template <class T>
T powi(T a, int n) {
  unsigned m = n < 0 ? static_cast<unsigned>(-n) : static_cast<unsigned>(n);
  T r = 1, base = a;
  for (; m != 0; m >>= 1) {
    if (m & 1u) r *= base;
    if (m > 1) base *= base;
  }
  return n < 0 ? 1 / r : r;
}

// The graph's value at the point, node by node, from expr.hpp's rules (written apart from the
// tape's code, on purpose): in double, to compare bits, and in long double, for differences
// whose rounding noise is 2^11 times smaller. err: a first-order bound of each node's rounding
// error in double (a running error analysis: the operands' errors through the magnitudes of
// the partials, plus the operation's own rounding); in long double it is 2^-11 of that.
template <class T>
struct Reference {
  std::vector<T> value;
  std::vector<long double> err;
};

// The propagated error bound of one node, u the unit roundoff.
long double error_of(const Graph::Entry& e, bool sm, long double a, long double b, long double v,
                     long double ea, long double eb) {
  constexpr long double u = 0x1p-53L;
  const long double av = std::fabs(v);
  switch (e.op) {
    case Op::constant:
    case Op::var:
    case Op::param:
      return 0;
    case Op::add:
    case Op::sub:
      return ea + eb + u * av;
    case Op::mul:
      return std::fabs(b) * ea + std::fabs(a) * eb + u * av;
    case Op::div:
      return ea / std::fabs(b) + std::fabs(v / b) * eb + u * av;
    case Op::neg:
      return ea;
    case Op::powi: {
      const long double d = e.n == 0 ? 0 : std::fabs(e.n * powi(a, e.n - 1));
      return d * ea + 8 * u * av;
    }
    case Op::pow: {
      const long double base = a <= 0 ? (sm ? kEdge : 0) : (sm ? a + kEdge : a);
      if (base == 0) return 0;
      return (a > 0 ? std::fabs(b * v / base) * ea : 0) + std::fabs(v * std::log(base)) * eb +
             4 * u * av;
    }
    case Op::sqrt:
      return (a > 0 ? ea / (2 * v) : 0) + 2 * u * av;
    case Op::log:
      return (a > 0 ? ea / (sm ? a + kEdge : a) : 0) + 2 * u * av;
    case Op::exp:
      return av * ea + 2 * u * av;
    case Op::tan:
      return (1 + v * v) * ea + 2 * u * av;
    case Op::sin:
    case Op::cos:
    case Op::tanh:
    case Op::atan:
      return ea + 2 * u * av;
    case Op::abs:
      return ea + 4 * u * av;
    case Op::min:
    case Op::max:
      return ea + eb + 4 * u * (std::fabs(a) + std::fabs(b) + av);
  }
  return 0;
}

template <class T>
Reference<T> interpret(const Graph& g, Domain domain, const T* x, const double* p) {
  Reference<T> r;
  r.value.resize(g.size());
  r.err.resize(g.size());
  // The domain rule is for what depends on a var: an expression of params alone is exact.
  std::vector<bool> varying(g.size(), false);
  const T edge = kEdge, zero = 0, s = kSmooth, s2 = s * s;
  auto sabs = [&](T a) { return std::sqrt(a * a + s2); };
  for (std::size_t i = 0; i < g.size(); ++i) {
    const Graph::Entry& e = g.at(static_cast<Node>(i));
    varying[i] = e.op == Op::var || (e.a >= 0 && varying[static_cast<std::size_t>(e.a)]) ||
                 (e.b >= 0 && varying[static_cast<std::size_t>(e.b)]);
    const bool sm = domain == Domain::smooth && varying[i];
    const T a = e.a >= 0 ? r.value[static_cast<std::size_t>(e.a)] : zero;
    const T b = e.b >= 0 ? r.value[static_cast<std::size_t>(e.b)] : zero;
    const long double ea = e.a >= 0 ? r.err[static_cast<std::size_t>(e.a)] : 0;
    const long double eb = e.b >= 0 ? r.err[static_cast<std::size_t>(e.b)] : 0;
    T v = 0;
    switch (e.op) {
      case Op::constant:
        v = e.value;
        break;
      case Op::var:
        v = x[e.n];
        break;
      case Op::param:
        v = p[e.n];
        break;
      case Op::add:
        v = a + b;
        break;
      case Op::sub:
        v = a - b;
        break;
      case Op::mul:
        v = a * b;
        break;
      case Op::div:
        v = a / b;
        break;
      case Op::neg:
        v = -a;
        break;
      case Op::powi:
        v = powi(a, e.n);
        break;
      case Op::pow:
        v = std::pow(a <= 0 ? (sm ? edge : zero) : (sm ? a + edge : a), b);
        break;
      case Op::sqrt:
        v = a <= 0 ? (sm ? std::sqrt(edge) : zero) : std::sqrt(sm ? a + edge : a);
        break;
      case Op::exp:
        v = std::exp(a);
        break;
      case Op::log:
        v = a <= 0 ? (sm ? std::log(edge) : -std::numeric_limits<T>::infinity())
                   : std::log(sm ? a + edge : a);
        break;
      case Op::sin:
        v = std::sin(a);
        break;
      case Op::cos:
        v = std::cos(a);
        break;
      case Op::tan:
        v = std::tan(a);
        break;
      case Op::tanh:
        v = std::tanh(a);
        break;
      case Op::atan:
        v = std::atan(a);
        break;
      case Op::abs:
        v = sm ? sabs(a) : std::fabs(a);
        break;
      case Op::max:
        if (sm) {
          const T d = a - b, root = sabs(d);
          v = d >= 0 ? a + s2 / (2 * (root + d)) : b + s2 / (2 * (root - d));
        } else {
          v = a >= b || std::isnan(a) ? a : b;
        }
        break;
      case Op::min:
        if (sm) {
          const T d = a - b, root = sabs(d);
          v = d <= 0 ? a - s2 / (2 * (root - d)) : b - s2 / (2 * (root + d));
        } else {
          v = a <= b || std::isnan(a) ? a : b;
        }
        break;
    }
    r.value[i] = v;
    r.err[i] = error_of(e, sm, a, b, v, ea, eb);
  }
  return r;
}

bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0 || (std::isnan(a) && std::isnan(b));
}

bool all_finite(const double* v, std::size_t n) {
  return std::all_of(v, v + n, [](double x) { return std::isfinite(x); });
}

// Differences of some function at the point: central with steps h and 2h, and two one-sided
// ones (forward and backward; for a second derivative, of the two opposite quadrants).
struct Differences {
  long double central, central2, forward, backward;
};

// Whether `ad` is the derivative the differences estimate, to within what they cannot tell
// apart: their truncation (3 |central2 - central|, central2's step being phi h, and `wiggle`: how
// far the AD derivative itself bends over the step, |d(x+h) + d(x-h) - 2 d(x)|, which also covers a
// function that varies on a scale below the step), a kink (a jump of slope s between the two sides
// moves the central difference by s/2 from a one-sided derivative, and the curvature beside it as
// much again), their rounding (noise) and a relative `rel` for the AD's own. Cases the differences
// cannot judge (not finite, rounding or a kink as large as the differences) are not compared.
bool agrees(double ad, const Differences& d, long double noise, long double wiggle, long double rel,
            int& compared) {
  for (const long double v : {d.central, d.central2, d.forward, d.backward})
    if (!std::isfinite(v)) return true;
  if (!std::isfinite(noise) || !std::isfinite(wiggle)) return true;
  const long double fd = 1 + std::max({std::fabs(d.central), std::fabs(d.central2),
                                       std::fabs(d.forward), std::fabs(d.backward)});
  // A kink between the sides, or at the point (a jump of the first derivative makes the
  // central second difference grow as 1/h, away from both sides').
  const long double kink =
      std::max({std::fabs(d.forward - d.backward), std::fabs(d.central - d.forward),
                std::fabs(d.central - d.backward)});
  if (noise > 1e-3L * fd || kink > 1e-2L * fd) return true;
  // The two steps disagreeing by a tenth of what they say: the function varies on a scale below
  // the step (sin(27/x^20) near x = 0.9 turns by a radian a step), which no difference resolves.
  const long double apart = std::fabs(d.central2 - d.central);
  if (apart > 1e-6L * fd && apart > 0.1L * std::max(std::fabs(d.central), std::fabs(d.central2)))
    return true;
  ++compared;
  const long double scale = fd + std::fabs(static_cast<long double>(ad));
  const long double tolerance =
      rel * scale + 3 * std::fabs(d.central2 - d.central) + 2 * wiggle + kink + 4 * noise;
  return std::fabs(ad - d.central) <= tolerance;
}

std::string detail(std::string_view text, const char* what, int i, int j, double ad,
                   const Differences& d, long double noise) {
  char buf[400];
  std::snprintf(buf, sizeof buf,
                " (%s %d, %d): ad %.17g central %.17Lg central2 %.17Lg forward %.17Lg backward "
                "%.17Lg noise %.3Lg",
                what, i, j, ad, d.central, d.central2, d.forward, d.backward, noise);
  return std::string(text) + buf;
}

// The outputs in long double at the point moved by steps along two axes.
// The second step of each difference is phi times the first (phi irrational), so that a function
// varying faster than the step cannot alias both alike.
constexpr long double kPhi = 0.6180339887498948482L;

// The outputs in long double at the point moved by k steps along one or two axes.
struct Precise {
  const Graph& g;
  const std::vector<Node>& outputs;
  Domain domain;
  const double* x;
  const double* p;
  const long double* h;  // each var's step

  struct At {
    std::vector<long double> f, err;  // err: in long double's rounding
  };
  At at(int v, long double kv, int u = 0, long double ku = 0) const {
    long double y[kVars];
    std::copy(x, x + kVars, y);
    y[v] += kv * h[v];
    y[u] += ku * h[u];
    const Reference<long double> r = interpret(g, domain, y, p);
    At out;
    for (const Node o : outputs) {
      out.f.push_back(r.value[static_cast<std::size_t>(o)]);
      out.err.push_back(r.err[static_cast<std::size_t>(o)] * 0x1p-11L);
    }
    return out;
  }
};

// How much the AD derivatives bend over the steps h, phi h and phi^2 h along each axis: the
// largest |d(x + s) + d(x - s) - 2 d(x)|, per direction and entry (infinite where not finite).
struct Bends {
  std::array<std::array<double, 3 * kVars>, kVars> jac{};
  std::array<std::array<double, kVars * kVars>, kVars> hess{};
};

Bends bends(Evaluator& e, const Precise& pr, const double* w, const std::vector<double>& jac,
            const std::array<double, kVars * kVars>& hess) {
  const std::size_t nj = jac.size();
  Bends b;
  auto bend = [](double p, double m, double c) {
    const double x = std::fabs(p + m - 2 * c);
    return std::isfinite(x) ? x : std::numeric_limits<double>::infinity();
  };
  for (int v = 0; v < kVars; ++v) {
    const auto uv = static_cast<std::size_t>(v);
    for (const long double k : {1.0L, kPhi, kPhi * kPhi}) {
      std::vector<double> jp(nj), jm(nj);
      std::array<double, kVars * kVars> hp{}, hm{};
      double y[kVars];
      std::copy(pr.x, pr.x + kVars, y);
      y[v] = pr.x[v] + static_cast<double>(k * pr.h[v]);
      e.jacobian(y, nullptr, jp.data());
      e.hessian(y, w, hp.data());
      y[v] = pr.x[v] - static_cast<double>(k * pr.h[v]);
      e.jacobian(y, nullptr, jm.data());
      e.hessian(y, w, hm.data());
      for (std::size_t i = 0; i < nj; ++i)
        b.jac[uv][i] = std::max(b.jac[uv][i], bend(jp[i], jm[i], jac[i]));
      for (std::size_t i = 0; i < hess.size(); ++i)
        b.hess[uv][i] = std::max(b.hess[uv][i], bend(hp[i], hm[i], hess[i]));
    }
  }
  return b;
}

void check_derivatives(const Precise& pr, Evaluator& e, std::string_view text) {
  const int no = static_cast<int>(pr.outputs.size());
  const auto uno = static_cast<std::size_t>(no);
  std::vector<double> f(uno), jac(uno * kVars);
  e.jacobian(pr.x, f.data(), jac.data());
  const double w[3] = {1.0, -0.75, 0.5};
  std::array<double, kVars * kVars> hess{};
  e.hessian(pr.x, w, hess.data());
  for (int i = 0; i < kVars; ++i)
    for (int j = 0; j < kVars; ++j)
      require(same_bits(hess[static_cast<std::size_t>(i * kVars + j)],
                        hess[static_cast<std::size_t>(j * kVars + i)]),
              "the Hessian is symmetric to the bit", text);
  if (!all_finite(f.data(), f.size()) || !all_finite(jac.data(), jac.size()) ||
      !all_finite(hess.data(), hess.size()))
    return;
  const Bends bent = bends(e, pr, w, jac, hess);

  int compared = 0;
  // Along each axis at -2h, -h, -phi h, 0, phi h, h, 2h.
  const long double ks[7] = {-2, -1, -kPhi, 0, kPhi, 1, 2};
  const Precise::At f0 = pr.at(0, 0);
  std::array<std::array<Precise::At, 7>, kVars> axis;
  for (std::size_t v = 0; v < kVars; ++v)
    for (std::size_t k = 0; k < 7; ++k)
      axis[v][k] = k == 3 ? f0 : pr.at(static_cast<int>(v), ks[k]);
  // An axis along which the function turns faster than the step (sin(27/x^20) at x = 0.7, a
  // radian and more a step) is not judged: its differences alias, in both steps alike. Such an
  // axis shows as a central difference 256 times finer disagreeing with the step's.
  bool fast[kVars] = {};
  {
    long double fine[kVars];
    for (int v = 0; v < kVars; ++v) fine[v] = pr.h[v] / 256;
    const Precise pf{pr.g, pr.outputs, pr.domain, pr.x, pr.p, fine};
    for (int v = 0; v < kVars; ++v) {
      const Precise::At plus = pf.at(v, 1), minus = pf.at(v, -1);
      const auto& A = axis[static_cast<std::size_t>(v)];
      for (std::size_t o = 0; o < uno; ++o) {
        const long double cf = (plus.f[o] - minus.f[o]) / (2 * fine[v]);
        const long double c = (A[5].f[o] - A[1].f[o]) / (2 * pr.h[v]);
        const long double noise =
            2 * (plus.err[o] + minus.err[o]) / fine[v] + 2 * (A[1].err[o] + A[5].err[o]) / pr.h[v];
        if (!(std::fabs(cf - c) <= 1e-2L * (1 + std::fabs(cf) + std::fabs(c)) + 4 * noise))
          fast[v] = true;
      }
    }
  }
  for (int v = 0; v < kVars; ++v) {
    if (fast[v]) continue;
    const auto& A = axis[static_cast<std::size_t>(v)];
    const long double h = pr.h[v], hp = kPhi * h;
    for (std::size_t o = 0; o < uno; ++o) {
      const Differences d{(A[5].f[o] - A[1].f[o]) / (2 * h), (A[4].f[o] - A[2].f[o]) / (2 * hp),
                          (A[5].f[o] - A[3].f[o]) / h, (A[3].f[o] - A[1].f[o]) / h};
      const long double noise =
          2 * (A[1].err[o] + A[3].err[o] + A[5].err[o]) / h + 2 * (A[2].err[o] + A[4].err[o]) / hp;
      const double ad = jac[static_cast<std::size_t>(v) * uno + o];
      if (!agrees(ad, d, noise,
                  bent.jac[static_cast<std::size_t>(v)][static_cast<std::size_t>(v) * uno + o],
                  1e-7L, compared))
        fail("the Jacobian agrees with central differences",
             detail(text, "var, output", v, static_cast<int>(o), ad, d, noise));
    }
  }
  // The Hessian of the Lagrangian against second differences of each output, weighted (the
  // differences of the weighted sum would lose a small output's to a large one's rounding).
  for (int v = 0; v < kVars; ++v) {
    for (int u = v; u < kVars; ++u) {
      if (fast[v] || fast[u]) continue;
      const long double hv = pr.h[v], hu = pr.h[u];
      const auto& V = axis[static_cast<std::size_t>(v)];
      const auto& U = axis[static_cast<std::size_t>(u)];
      std::array<Precise::At, 8> q;  // at (+-h, +-h) and (+-phi h, +-phi h) when mixed
      if (u != v) {
        const long double kq[8][2] = {{1, 1},       {1, -1},       {-1, 1},       {-1, -1},
                                      {kPhi, kPhi}, {kPhi, -kPhi}, {-kPhi, kPhi}, {-kPhi, -kPhi}};
        for (std::size_t i = 0; i < 8; ++i) q[i] = pr.at(v, kq[i][0], u, kq[i][1]);
      }
      const long double p2 = kPhi * kPhi;
      Differences d{};
      long double noise = 0;
      for (std::size_t o = 0; o < uno; ++o) {
        Differences t{};
        long double e = 0;
        if (u == v) {
          long double L[7];
          for (std::size_t k = 0; k < 7; ++k) {
            L[k] = V[k].f[o];
            e += V[k].err[o];
          }
          // The one-sided ones from the point and two more on a side (centred a step away).
          t = {(L[5] - 2 * L[3] + L[1]) / (hv * hv), (L[4] - 2 * L[3] + L[2]) / (p2 * hv * hv),
               (L[6] - 2 * L[5] + L[3]) / (hv * hv), (L[3] - 2 * L[1] + L[0]) / (hv * hv)};
          e = 4 * e / (p2 * hv * hv);
        } else {
          auto L = [&](std::size_t i) { return q[i].f[o]; };
          // The one-sided ones: the quadrants (+, +) and (-, -) with the point at a corner.
          t = {(L(0) - L(1) - L(2) + L(3)) / (4 * hv * hu),
               (L(4) - L(5) - L(6) + L(7)) / (4 * p2 * hv * hu),
               (L(0) - V[5].f[o] - U[5].f[o] + V[3].f[o]) / (hv * hu),
               (V[3].f[o] - V[1].f[o] - U[1].f[o] + L(3)) / (hv * hu)};
          for (std::size_t i = 0; i < 8; ++i) e += q[i].err[o];
          e += V[1].err[o] + V[3].err[o] + V[5].err[o] + U[1].err[o] + U[5].err[o];
          e = 4 * e / (p2 * hv * hu);
        }
        d.central += w[o] * t.central;
        d.central2 += w[o] * t.central2;
        d.forward += w[o] * t.forward;
        d.backward += w[o] * t.backward;
        noise += std::fabs(w[o]) * e;
      }
      const auto at = static_cast<std::size_t>(v * kVars + u);
      const double ad = hess[at];
      const long double wiggle =
          static_cast<long double>(bent.hess[static_cast<std::size_t>(v)][at]) +
          bent.hess[static_cast<std::size_t>(u)][at];
      if (!agrees(ad, d, noise, wiggle, 1e-6L, compared))
        fail("the Hessian agrees with second differences",
             detail(text, "vars", v, u, ad, d, noise));
    }
  }
  stats.compared += static_cast<unsigned long>(compared);
  ++stats.points;
}

void check_tape(const Graph& g, const std::vector<Node>& outputs, Domain domain, const double* x,
                const double* p, std::string_view text) {
  std::shared_ptr<const Tape> tape;
  try {
    tape = std::make_shared<const Tape>(g, outputs, kVars, kConsts, domain, kSmooth, 20'000);
  } catch (const Error& e) {
    require(e.position() == 0, "a tape's error has no position");
    return;
  }
  require(tape->varying_length() <= tape->length(), "varying entries are entries");
  require(tape->length() <= g.size(), "a tape holds graph nodes");
  const int no = static_cast<int>(outputs.size());
  require(tape->n_outputs() == no, "a tape has its outputs");
  Evaluator e(tape, std::span<const double>(p, kConsts));
  ++stats.tapes;

  const Reference<double> ref = interpret(g, domain, x, p);
  std::vector<double> f(static_cast<std::size_t>(no));
  e.value(x, f.data());
  for (int o = 0; o < no; ++o)
    require(same_bits(f[static_cast<std::size_t>(o)],
                      ref.value[static_cast<std::size_t>(outputs[static_cast<std::size_t>(o)])]),
            "the tape computes the graph's value to the bit", text);
  Evaluator fresh(tape, std::span<const double>(p, kConsts));
  std::vector<double> again(static_cast<std::size_t>(no)),
      jac(static_cast<std::size_t>(no * kVars));
  fresh.jacobian(x, again.data(), jac.data());
  for (int o = 0; o < no; ++o)
    require(same_bits(f[static_cast<std::size_t>(o)], again[static_cast<std::size_t>(o)]),
            "jacobian() gives value()'s values", text);
  double elsewhere[kVars];
  for (int v = 0; v < kVars; ++v) elsewhere[v] = x[v] + 0.25;
  e.value(elsewhere, again.data());
  e.value(x, again.data());
  for (int o = 0; o < no; ++o)
    require(same_bits(f[static_cast<std::size_t>(o)], again[static_cast<std::size_t>(o)]),
            "a point's values do not depend on the points before", text);

  // Differences judge the AD of the double function only where that function is the
  // mathematical one to first order: every intermediate within 8 times its error bound of the
  // long double evaluation's, and no bound over 1e-8 of its value (an underflow to 0 that a
  // later 0^y or a cancellation turns into a jump, a smooth min of operands 1e18 apart); and
  // every intermediate within kMagnitude (expr.hpp: beyond it a product of partials may under-
  // or overflow, -x/abs(2^933/x) loses its second derivative so).
  {
    constexpr long double kMagnitude = 1e150L;
    long double lx[kVars];
    std::copy(x, x + kVars, lx);
    const Reference<long double> precise = interpret(g, domain, lx, p);
    for (std::size_t i = 0; i < g.size(); ++i) {
      const long double vd = ref.value[i], vl = precise.value[i], err = ref.err[i];
      const long double av = std::fabs(vd);
      if (av > kMagnitude || (av != 0 && av < 1 / kMagnitude)) return;
      if (!(err <= 1e-8L * (1 + std::fabs(vd)))) return;
      if (vd == vl || (std::isnan(vd) && std::isnan(vl))) continue;
      if (!(std::fabs(vd - vl) <= 8 * err + 1e-280L)) return;
    }
  }
  long double steps[kVars];
  for (int v = 0; v < kVars; ++v)
    steps[v] = 1e-4L * (1 + std::fabs(static_cast<long double>(x[v])));
  check_derivatives(Precise{g, outputs, domain, x, p, steps}, e, text);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input = tubeguard::fuzz::text_of(data, size);
  const std::size_t semi = input.find(';');
  const std::string_view text = input.substr(0, semi);
  const std::string_view place = semi == std::string_view::npos ? "" : input.substr(semi + 1);

  double x[kVars] = {0.7, -0.4, 1.3, 2.1}, p[kConsts] = {0.5, 2.0, -1.5};
  for (std::size_t i = 0; i < place.size() && i < kVars + kConsts; ++i) {
    const double v = (static_cast<unsigned char>(place[i]) - 127.5) / 31.0;
    (i < kVars ? x[i] : p[i - kVars]) = v;
  }

  Bounds bounds;
  bounds.max_nodes = 10'000;
  Graph g(bounds);
  const Lookup lookup = [&g](std::string_view name) -> std::optional<Node> {
    if (name.size() == 2 && name[0] == 'x' && name[1] >= '0' && name[1] < '0' + kVars)
      return g.var(name[1] - '0');
    if (name.size() == 2 && name[0] == 'p' && name[1] >= '0' && name[1] < '0' + kConsts)
      return g.param(name[1] - '0');
    return std::nullopt;
  };
  std::vector<Node> outputs;
  std::size_t from = 0;
  while (outputs.size() < 3 && from <= text.size()) {
    const std::size_t end = std::min(text.find('\n', from), text.size());
    const std::string_view line = text.substr(from, end - from);
    try {
      outputs.push_back(parse(line, g, lookup));
    } catch (const Error& e) {
      require(e.position() >= 0 && static_cast<std::size_t>(e.position()) <= line.size() + 1,
              "an error's position is in the text or just past it", line);
      require(!e.message().empty(), "an error has a message");
      for (const char ch : e.message())
        require(ch >= 32 && ch < 127, "an error's message is printable ASCII", e.message());
      return 0;
    }
    from = end + 1;
  }
  ++stats.parsed;
  for (const Domain d : {Domain::exact, Domain::smooth}) check_tape(g, outputs, d, x, p, text);
  return 0;
}
