#include "engine/controller.hpp"

#include <IpIpoptApplication.hpp>
#include <IpIpoptData.hpp>
#include <IpJournalist.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>
#include <IpTaggedObject.hpp>
#include <IpUtils.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <functional>
#include <limits>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>

#include "engine/kkt/ldl.hpp"
#include "engine/nlp_layout.hpp"
#include "engine/tube.hpp"

namespace tubeguard::engine {

using Ipopt::Index;
using Ipopt::Number;

namespace {

using nlp::entries;
using nlp::Triplets;
constexpr double kInf = Tube::kInf;

// Ipopt answers a value it refuses with false (and a message to no one): refuse the controller
// instead of solving with a default the configuration did not ask for.
void check_option(bool ok, const char* name) {
  if (!ok) throw std::runtime_error(std::string("Ipopt refused the value of option ") + name);
}
void set_option(Ipopt::OptionsList& o, const char* name, int v) {
  check_option(o.SetIntegerValue(name, v), name);
}
void set_option(Ipopt::OptionsList& o, const char* name, double v) {
  check_option(o.SetNumericValue(name, v), name);
}
void set_option(Ipopt::OptionsList& o, const char* name, const char* v) {
  check_option(o.SetStringValue(name, v), name);
}

void set_linear_solver(Ipopt::OptionsList& opts, SolverConfig::Linear which) {
  if (which == SolverConfig::Linear::ldl) {
    kkt::install();  // Ipopt's MA27 interface, calling engine/kkt
    set_option(opts, "linear_solver", "ma27");
    // Its workspace sizes are exact, not estimates: no need for MA27's fivefold reserve.
    set_option(opts, "ma27_liw_init_factor", 1.0);
    set_option(opts, "ma27_la_init_factor", 1.0);
    // MC19 is HSL code, which is not there.
    set_option(opts, "linear_system_scaling", "none");
    // Its solves undo the static pivots exactly (Woodbury), so they are as accurate as a
    // factorization without them: Ipopt's residual check after every solve, which only ever
    // asked for refinement, is skipped (-8% instructions per step; the same alarms, overflows
    // and iterations on every scenario).
    set_option(opts, "fast_step_computation", "yes");
    return;
  }
  set_option(opts, "linear_solver", "mumps");
  // The KKT matrix is small and well scaled by Ipopt's gradient scaling: MUMPS' own
  // permutation and scaling only cost time (-11% instructions per iteration).
  set_option(opts, "mumps_permuting_scaling", 0);
  set_option(opts, "mumps_scaling", 0);
  // MUMPS reserves 10x its workspace estimate by default; 5% extra suffices here (Ipopt grows it
  // on demand) and halves a step under ASan, where every large block is fresh mmap'ed pages.
  set_option(opts, "mumps_mem_percent", 5);
}

// What Ipopt 3.11 derives from the NLP only when it builds its algorithm objects (OptimizeTNLP)
// and keeps through every ReOptimizeTNLP with warm_start_same_structure:
// - which variables are fixed, which bounds are finite and which rows are equalities: the index
//   maps behind every later bound, multiplier and Jacobian (TNLPAdapter::GetSpaces);
// - the gradient-based NLP scaling, computed at that solve's starting point
//   (OrigIpoptNLP::InitializeStructures, GradientScaling::DetermineScalingParametersImpl).
// Everything else (iterates, barrier parameter, filter, perturbations, the linear solver's pivot
// tolerance, the CPU-time start aside) is reset by each solve's IpoptAlgorithm::Initialize. A
// solve reuses the objects only where a fresh build would derive the same, so that its result
// does not depend on which earlier solve built them.
struct Derived {
  std::vector<signed char> var, row;  // see kind()
  double df = 1.0;                    // objective scaling
  std::vector<double> dc, dd;         // per equality / inequality row; empty: rows not scaled
  bool operator==(const Derived&) const = default;
  // Bounds a build refuses (lower above upper): left to a build, which reports them.
  bool consistent() const;
};

// Ipopt's defaults for what Derived mirrors (the constructor leaves them as they are):
// nlp_{lower,upper}_bound_inf, nlp_scaling_max_gradient, nlp_scaling_min_value.
constexpr double kBoundInf = 1e19, kMaxGradient = 100.0, kMinScaling = 1e-8;
constexpr signed char kLower = 1, kUpper = 2, kEqual = 4, kInconsistent = 8;

// A variable's or a row's bounds as TNLPAdapter sorts them: equal (a fixed variable, an equality
// row), inconsistent (refused when built), or which of the two is finite.
signed char kind(double lo, double hi) {
  if (lo == hi) return kEqual;
  if (lo > hi) return kInconsistent;
  return static_cast<signed char>((lo > -kBoundInf ? kLower : 0) | (hi < kBoundInf ? kUpper : 0));
}

bool Derived::consistent() const {
  auto ok = [](const std::vector<signed char>& v) {
    return std::find(v.begin(), v.end(), kInconsistent) == v.end();
  };
  return ok(var) && ok(row);
}

// GradientScaling's row factors for one set of rows (its largest entry per row), in its order of
// operations: none if no row exceeds the cut-off, else min(1, cut-off / largest), at least the
// minimum.
std::vector<double> row_scaling(const std::vector<double>& rowmax) {
  double amax = 0.0;
  for (double r : rowmax) amax = std::max(amax, r);
  if (!(amax > kMaxGradient)) return {};
  std::vector<double> d(rowmax);
  for (double& v : d) v = std::max(std::min(kMaxGradient * (1.0 / v), 1.0), kMinScaling);
  return d;
}

// The tag Ipopt's next changed object gets. Ipopt tells a changed vector or matrix from an
// unchanged one by its tag alone, and draws tags from a counter per thread (IpTaggedObject.hpp):
// objects kept from an earlier solve on another thread may hold tags this thread hands out
// again, so that a new iterate would pass for a cached one (TNLPAdapter's last point,
// TSymLinearSolver's last factored matrix).
Ipopt::TaggedObject::Tag next_tag() {
  const Ipopt::TaggedObject probe;
  return probe.GetTag() + 1;
}

}  // namespace

// The NLP in the order Ipopt calls it (as Ipopt's hs071 example).
class Nmpc::Nlp final : public Ipopt::TNLP {
 public:
  Nlp(const Plant& plant, const ControllerConfig& config, const std::vector<double>& u_ss)
      : plant_(plant), config_(config), u_ss_(u_ss) {}

  Layout layout;
  const double* x0 = nullptr;    // nx
  const double* refs = nullptr;  // (N-1) x ny, when the tube is active
  // Starting point and, on output, the solution (primal, bound and constraint multipliers).
  std::vector<double> z, z_l, z_u, lambda;
  bool finite = false;
  const std::atomic<bool>* interrupt = nullptr;  // see Nmpc::set_interrupt
  std::function<void()> between_iterations;      // see Nmpc::set_between_iterations

  void prepare(const Layout& l) {
    layout = l;
    const int nz = plant_.nx() + plant_.nu();
    z.resize(l.n);
    z_l.resize(l.n);
    z_u.resize(l.n);
    lambda.resize(l.m);
    fx_.resize(entries(plant_.nx(), plant_.nx()));
    fu_.resize(entries(plant_.nx(), plant_.nu()));
    hz_.resize(entries(nz, nz));
    hl_.resize(entries(nz, nz));
    tmp_.resize(plant_.nx());
  }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = layout.n;
    m = layout.m;
    nnz_jac_g = layout.nnz_jac();
    nnz_h_lag = layout.nnz_hess();
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                       Number* g_u) override {
    const Layout& L = layout;
    for (Index i = 0; i < n; ++i) x_l[i] = -kInf, x_u[i] = kInf;
    for (int j = 0; j < L.N; ++j)
      for (int c = 0; c < L.nu; ++c)
        x_l[L.u(j, c)] = config_.u_bounds[c].lo, x_u[L.u(j, c)] = config_.u_bounds[c].hi;
    if (!L.y_soft) {
      for (int j = 1; j <= L.N; ++j)
        for (int i = 0; i < L.ny; ++i)
          x_l[L.y(j, i)] = config_.y_bounds[i].lo, x_u[L.y(j, i)] = config_.y_bounds[i].hi;
    }
    for (Index i = L.base_sy; i < n; ++i) x_l[i] = 0.0;  // all slacks

    for (Index r = 0; r < m; ++r) g_l[r] = 0.0, g_u[r] = 0.0;
    if (L.y_soft) {
      for (int j = 1; j <= L.N; ++j)
        for (int i = 0; i < L.ny; ++i)
          g_l[L.ybox(j, i)] = config_.y_bounds[i].lo, g_u[L.ybox(j, i)] = config_.y_bounds[i].hi;
    }
    for (int j = 1; j < L.N && L.has_tube; ++j)
      L.tube.bounds(L.ref(refs, j), g_l + L.tube_row(j), g_u + L.tube_row(j));
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* zl, Number* zu,
                          Index m, bool init_lambda, Number* lam) override {
    if (init_x) std::copy_n(z.data(), n, x);
    if (init_z) std::copy_n(z_l.data(), n, zl), std::copy_n(z_u.data(), n, zu);
    if (init_lambda) std::copy_n(lambda.data(), m, lam);
    return true;
  }

  bool eval_f(Index, const Number* v, bool, Number& obj) override {
    const Layout& L = layout;
    const auto& c = config_;
    double f = 0.0;
    for (int j = 0; j < L.N; ++j) {
      for (int a = 0; a < L.nu; ++a) {
        const double d = v[L.u(j, a)] - u_ss_[a];
        f += c.R[a] * d * d;
      }
      const double w = (j + 1 == L.N) ? c.terminal_weight : 1.0;
      for (int i = 0; i < L.ny; ++i) {
        const double d = v[L.y(j + 1, i)] - c.setpoint[i];
        f += w * c.Q[i] * d * d;
      }
    }
    if (L.y_soft) {
      double s = 0.0;
      for (Index i = L.base_sy; i < L.base_st; ++i) s += v[i];
      f += *c.y_bounds_penalty * s;
    }
    if (L.has_tube && L.tube.soft()) {
      double s = 0.0;
      for (Index i = L.base_st; i < L.n; ++i) s += v[i];
      f += *c.tube.soft_penalty * s;
    }
    obj = f;
    return true;
  }

  bool eval_grad_f(Index n, const Number* v, bool, Number* g) override {
    const Layout& L = layout;
    const auto& c = config_;
    for (int j = 0; j < L.N; ++j) {
      for (int a = 0; a < L.nu; ++a) g[L.u(j, a)] = 2.0 * c.R[a] * (v[L.u(j, a)] - u_ss_[a]);
      const double w = (j + 1 == L.N) ? c.terminal_weight : 1.0;
      for (int i = 0; i < L.nx; ++i) g[L.x(j + 1, i)] = 0.0;  // an unmeasured state costs nothing
      for (int i = 0; i < L.ny; ++i)
        g[L.y(j + 1, i)] += 2.0 * w * c.Q[i] * (v[L.y(j + 1, i)] - c.setpoint[i]);
    }
    for (Index i = L.base_sy; i < L.base_st; ++i) g[i] = *c.y_bounds_penalty;
    for (Index i = L.base_st; i < n; ++i) g[i] = *c.tube.soft_penalty;
    return true;
  }

  bool eval_g(Index, const Number* v, bool, Index, Number* g) override {
    const Layout& L = layout;
    for (int j = 0; j < L.N; ++j) {
      const double* xj = (j == 0) ? x0 : v + L.x(j, 0);
      plant_.f(xj, v + L.u(j, 0), tmp_.data());
      for (int i = 0; i < L.nx; ++i) g[L.dyn(j, i)] = v[L.x(j + 1, i)] - tmp_[i];
    }
    if (L.y_soft) {
      for (int j = 1; j <= L.N; ++j)
        for (int i = 0; i < L.ny; ++i)
          g[L.ybox(j, i)] = v[L.y(j, i)] + v[L.sy(j, i, 0)] - v[L.sy(j, i, 1)];
    }
    for (int j = 1; j < L.N && L.has_tube; ++j) {
      L.outputs(v, j, y_);
      L.tube.values(y_, v + L.st(j), L.ref(refs, j), g + L.tube_row(j));
    }
    return true;
  }

  bool eval_jac_g(Index, const Number* v, bool, Index, Index nele, Index* row, Index* col,
                  Number* val) override {
    const Layout& L = layout;
    const int ny = L.ny;
    Triplets t{row, col, val};
    jacobian_dynamics(v, t);
    if (L.y_soft) {
      for (int j = 1; j <= L.N; ++j)
        for (int i = 0; i < ny; ++i) {
          const Index r = L.ybox(j, i);
          t.put(r, L.y(j, i), 1.0);
          t.put(r, L.sy(j, i, 0), 1.0);
          t.put(r, L.sy(j, i, 1), -1.0);
        }
    }
    for (int j = 1; j < L.N && L.has_tube; ++j) {
      const Index r0 = L.tube_row(j), sc = L.st(j);
      if (val) L.outputs(v, j, y_);
      L.tube.jacobian(val ? y_ : nullptr, L.ref(refs, j), [&](int r, int var, double d) {
        t.put(r0 + r, var < ny ? L.y(j, var) : sc + (var - ny), d);
      });
    }
    return t.e == nele;
  }

  bool eval_h(Index, const Number* v, bool, Number sigma, Index, const Number* lam, bool,
              Index nele, Index* row, Index* col, Number* val) override {
    const Layout& L = layout;
    const auto& c = config_;
    const int nx = L.nx, nu = L.nu, nz = nx + nu;
    Triplets t{row, col, val};
    int idx[2 * kMaxDim];
    for (int j = 0; j < L.N; ++j) {
      // Stage j couples (x_j, u_j); at j = 0 only u_0 is a variable.
      for (int i = 0; i < nx; ++i) idx[i] = (j == 0) ? -1 : L.x(j, i);
      for (int a = 0; a < nu; ++a) idx[nx + a] = L.u(j, a);
      if (val) stage_hessian(j, v, sigma, lam);
      if (j == 0)
        t.block(idx + nx, nu, hl_.data() + std::ptrdiff_t{nx} * nz + nx, nz);
      else
        t.block(idx, nz, hl_.data(), nz);
    }
    for (int i = 0; i < nx; ++i) idx[i] = L.x(L.N, i);
    if (val) {
      std::fill(hl_.begin(), hl_.end(), 0.0);
      for (int i = 0; i < L.ny; ++i) {
        const int q = L.out[i];
        hl_[q * nz + q] += 2.0 * sigma * c.terminal_weight * c.Q[i];
      }
    }
    t.block(idx, nx, hl_.data(), nz);
    return t.e == nele;
  }

  // Called by Ipopt once per iteration (and before the first): false stops the solve.
  bool intermediate_callback(Ipopt::AlgorithmMode, Index, Number, Number, Number, Number, Number,
                             Number, Number, Number, Index, const Ipopt::IpoptData*,
                             Ipopt::IpoptCalculatedQuantities*) override {
    if (between_iterations) between_iterations();
    return !(interrupt && interrupt->load(std::memory_order_relaxed));
  }

  void finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number* zl,
                         const Number* zu, Index m, const Number*, const Number* lam, Number,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    finite = true;
    for (Index i = 0; i < n; ++i) finite = finite && std::isfinite(x[i]);
    if (!finite) return;
    std::copy_n(x, n, z.data());
    std::copy_n(zl, n, z_l.data());
    std::copy_n(zu, n, z_u.data());
    std::copy_n(lam, m, lambda.data());
  }

  // See Derived: as Ipopt's build would derive it now, from the bounds and at the starting
  // point z (fixed variables at their value, as TNLPAdapter evaluates them).
  Derived derive() {
    const Layout& L = layout;
    const auto n = static_cast<std::size_t>(L.n), m = static_cast<std::size_t>(L.m);
    xl_.resize(n), xu_.resize(n), gl_.resize(m), gu_.resize(m), grad_.resize(n);
    get_bounds_info(L.n, xl_.data(), xu_.data(), L.m, gl_.data(), gu_.data());
    Derived d;
    d.var.resize(n);
    d.row.resize(m);
    xs_.assign(z.begin(), z.end());
    double gmax = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      d.var[i] = kind(xl_[i], xu_[i]);
      if (d.var[i] == kEqual) xs_[i] = xl_[i];
    }
    for (std::size_t r = 0; r < m; ++r) d.row[r] = kind(gl_[r], gu_[r]);
    eval_grad_f(L.n, xs_.data(), true, grad_.data());
    for (std::size_t i = 0; i < n; ++i)
      if (d.var[i] != kEqual) gmax = std::max(gmax, std::abs(grad_[i]));
    d.df = std::max(gmax > kMaxGradient ? kMaxGradient / gmax : 1.0, kMinScaling);

    if (!pattern_.same_shape(L) || jac_row_.empty()) {
      const auto nnz = static_cast<std::size_t>(L.nnz_jac());
      jac_row_.resize(nnz), jac_col_.resize(nnz), jac_.resize(nnz);
      eval_jac_g(L.n, nullptr, true, L.m, L.nnz_jac(), jac_row_.data(), jac_col_.data(), nullptr);
      pattern_ = L;
    }
    eval_jac_g(L.n, xs_.data(), true, L.m, L.nnz_jac(), nullptr, nullptr, jac_.data());
    rowmax_.assign(m, std::numeric_limits<double>::min());
    for (std::size_t e = 0; e < jac_.size(); ++e) {
      const auto r = static_cast<std::size_t>(jac_row_[e]);
      if (d.var[static_cast<std::size_t>(jac_col_[e])] != kEqual)
        rowmax_[r] = std::max(rowmax_[r], std::abs(jac_[e]));
    }
    for (const bool equality : {true, false}) {
      std::vector<double> group;
      for (std::size_t r = 0; r < m; ++r)
        if ((d.row[r] == kEqual) == equality) group.push_back(rowmax_[r]);
      (equality ? d.dc : d.dd) = row_scaling(group);
    }
    return d;
  }

 private:
  void jacobian_dynamics(const Number* v, Triplets& t) {
    const Layout& L = layout;
    const int nx = L.nx, nu = L.nu;
    const bool values = t.val != nullptr;
    for (int j = 0; j < L.N; ++j) {
      if (values) {
        const double* xj = (j == 0) ? x0 : v + L.x(j, 0);
        plant_.jacobian(xj, v + L.u(j, 0), fx_.data(), fu_.data());
      }
      for (int i = 0; i < nx; ++i) {
        const Index r = L.dyn(j, i);
        t.put(r, L.x(j + 1, i), 1.0);
        if (j > 0)
          for (int c = 0; c < nx; ++c) t.put(r, L.x(j, c), values ? -fx_[c * nx + i] : 0.0);
        for (int c = 0; c < nu; ++c) t.put(r, L.u(j, c), values ? -fu_[c * nx + i] : 0.0);
      }
    }
  }

  // hl_ := the Lagrangian's Hessian over stage j's (x_j, u_j), row-major nz x nz.
  void stage_hessian(int j, const Number* v, Number sigma, const Number* lam) {
    const Layout& L = layout;
    const auto& c = config_;
    const int nx = L.nx, nu = L.nu, nz = nx + nu;
    const double* xj = (j == 0) ? x0 : v + L.x(j, 0);
    plant_.hessian(xj, v + L.u(j, 0), lam + L.dyn(j, 0), hz_.data());
    for (int q = 0; q < nz * nz; ++q) hl_[q] = -hz_[q];
    for (int a = 0; a < nu; ++a) hl_[(nx + a) * nz + nx + a] += 2.0 * sigma * c.R[a];
    if (j > 0) {
      double diag = 0.0;
      if (L.has_tube) diag = L.tube.hessian_diagonal(lam + L.tube_row(j));
      for (int i = 0; i < L.ny; ++i) {
        const int q = L.out[i];
        hl_[q * nz + q] += 2.0 * sigma * c.Q[i] + diag;
      }
    }
  }

  const Plant& plant_;
  const ControllerConfig& config_;
  const std::vector<double>& u_ss_;
  std::vector<double> fx_, fu_, hz_, hl_, tmp_;
  double y_[kMaxDim] = {};  // one stage's outputs (Layout::outputs)
  // derive()'s scratch, and the Jacobian's structure for the shape of pattern_.
  std::vector<double> xl_, xu_, gl_, gu_, xs_, grad_, jac_, rowmax_;
  std::vector<Index> jac_row_, jac_col_;
  Layout pattern_;
};

// Every call into MUMPS (its set-up inside the first solve, each solve, its end when the
// application goes) holds this lock: two at once corrupt its process-wide state and crash the
// process. The one rule, whichever thread or caller (CLI jobs, steppers, campaign runners).
std::mutex& mumps_lock() {
  static std::mutex m;
  return m;
}

struct Nmpc::Impl {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  Ipopt::SmartPtr<Nlp> nlp;
  Layout last;  // shape of the previous successful solve
  bool have_last = false;
  // Whether app holds algorithm objects that a solve of built_layout's shape may reuse: those
  // of the last solve, which succeeded, built for built_derived (see Derived).
  bool built = false;
  bool reuse_allowed = true;  // set_structure_reuse
  long builds = 0;
  Layout built_layout;
  Derived built_derived;
  // Above every tag the built objects hold (see next_tag): a solve may reuse them only while
  // the thread it runs on hands out tags above it.
  Ipopt::TaggedObject::Tag tag_bound = 0;
  // check_derivatives' journal, silent outside a check; Ipopt keeps it as long as the app.
  Ipopt::SmartPtr<Ipopt::StreamJournal> check_journal;
  std::ostringstream check_report;
};

Nmpc::Nmpc(const Plant& plant, ControllerConfig config)
    : plant_(plant),
      config_(std::move(config)),
      nx_(plant.nx()),
      ny_(plant.ny()),
      nu_(plant.nu()),
      u_ss_(nu_),
      plan_u_(entries(config_.horizon, nu_)),
      plan_x_(entries(config_.horizon + 1, nx_)),
      impl_(std::make_unique<Impl>()) {
  config_changed();
  // No console journalist: nothing of Ipopt may reach stdout, which carries results.
  impl_->app = new Ipopt::IpoptApplication(false);
  Ipopt::OptionsList& opts = *impl_->app->Options();
  set_option(opts, "print_level", 0);
  set_option(opts, "sb", "yes");
  set_option(opts, "hessian_approximation", "exact");
  set_linear_solver(opts, config_.solver.linear_solver);
  set_option(opts, "max_iter", config_.solver.max_iter);
  set_option(opts, "tol", config_.solver.tol);
  set_option(opts, "max_cpu_time", config_.solver.max_cpu_time);
  // Read only when warm_start_init_point is yes: the shifted plan is trusted up to its bounds.
  set_option(opts, "warm_start_bound_push", 1e-9);
  set_option(opts, "warm_start_mult_bound_push", 1e-9);
  set_option(opts, "warm_start_slack_bound_push", 1e-9);
  // With tol as loose as 1e-6, still hold the tube and the dynamics to 1e-6 in the output's
  // units (the default, 1e-4, is 1% of the radius).
  set_option(opts, "constr_viol_tol", 1e-6);
  // A warm start at a fixed small mu (monotone) takes 1 iteration at steady state but jams
  // when soft bounds change activity under attack (max_iter failures); the adaptive update
  // converged at every step of the paper's scenarios.
  set_option(opts, "mu_strategy", "adaptive");
  // One MUMPS solve per iteration instead of two; refinement still runs whenever the residual
  // test asks for it (-27% instructions per iteration).
  set_option(opts, "min_refinement_steps", 0);
  // The per-solve options, once here so that a refused value shows now, not at a solve.
  set_option(opts, "warm_start_init_point", "no");
  set_option(opts, "warm_start_same_structure", "no");
  set_option(opts, "mu_init", config_.solver.mu_init);
  // Initialize("") skips reading ./ipopt.opt, which would silently override these options.
  const Ipopt::ApplicationReturnStatus init = impl_->app->Initialize("");
  if (init != Ipopt::Solve_Succeeded)
    throw std::runtime_error(std::string("Ipopt failed to initialize (") + status_name(init) + ")");
  impl_->nlp = new Nlp(plant_, config_, u_ss_);
}

void Nmpc::set_interrupt(const std::atomic<bool>* flag) { impl_->nlp->interrupt = flag; }

void Nmpc::set_between_iterations(std::function<void()> f) {
  impl_->nlp->between_iterations = std::move(f);
}

void Nmpc::set_structure_reuse(bool on) {
  impl_->reuse_allowed = on;
  if (!on) impl_->built = false;
}

long Nmpc::builds() const { return impl_->builds; }

void Nmpc::save(ByteWriter& w) const {
  w.flag(has_plan_);
  w.doubles(plan_u_);
  w.doubles(plan_x_);
  const Impl& im = *impl_;
  w.flag(im.have_last);
  if (!im.have_last) return;
  const Layout& L = im.last;
  w.flag(L.has_tube);
  w.flag(L.y_soft);
  w.flag(L.tube.l2());
  w.flag(L.tube.soft());
  const Nlp& nlp = *im.nlp;
  for (const std::vector<double>* v : {&nlp.z, &nlp.z_l, &nlp.z_u, &nlp.lambda}) w.doubles(*v);
}

void Nmpc::restore(ByteReader& r) {
  has_plan_ = r.flag();
  r.doubles_into(plan_u_.data(), plan_u_.size());
  r.doubles_into(plan_x_.data(), plan_x_.size());
  Impl& im = *impl_;
  im.built = false;
  im.have_last = false;
  if (!r.flag()) return;
  // The last solve's shape: what its warm start is laid out in.
  Layout L = layout(r.flag());
  L.y_soft = r.flag();
  TubeConfig shape = config_.tube;
  shape.norm = r.flag() ? TubeNorm::l2 : TubeNorm::linf;
  shape.soft_penalty = r.flag() ? std::optional<double>(1.0) : std::nullopt;
  L.tube = Tube(shape, ny_);
  L.build();
  Nlp& nlp = *im.nlp;
  nlp.prepare(L);
  for (std::vector<double>* v : {&nlp.z, &nlp.z_l, &nlp.z_u, &nlp.lambda})
    r.doubles_into(v->data(), v->size());
  im.last = L;
  im.have_last = true;
}

Nmpc::~Nmpc() {
  if (!config_.solver.process_exclusive()) return;
  const std::lock_guard lock(mumps_lock());
  impl_.reset();
}

void Nmpc::config_changed() {
  std::vector<double> sp(config_.setpoint.data(), config_.setpoint.data() + ny_);
  plant_.steady_input(sp.data(), u_ss_.data());
}

void Nmpc::rollout(const double* x0, const double* u, double* x) const {
  std::copy_n(x0, nx_, x);
  for (std::ptrdiff_t j = 0; j < config_.horizon; ++j)
    plant_.f(x + j * nx_, u + j * nu_, x + (j + 1) * nx_);
}

void Nmpc::fallback_plan(const double* x0) {
  const int N = config_.horizon;
  if (has_plan_) {
    // The shifted previous plan: drop u_0, repeat the last input.
    std::copy(plan_u_.begin() + nu_, plan_u_.end(), plan_u_.begin());
  } else {
    for (int j = 0; j < N; ++j)
      for (int c = 0; c < nu_; ++c)
        plan_u_[j * nu_ + c] = std::clamp(u_ss_[c], config_.u_bounds[c].lo, config_.u_bounds[c].hi);
  }
  rollout(x0, plan_u_.data(), plan_x_.data());
  has_plan_ = true;
}

SolveStats Nmpc::solve(const double* x0, const double* refs) {
  const Layout L = layout(refs != nullptr);
  Nlp& nlp = *impl_->nlp;
  const bool warm = config_.solver.warm_start && impl_->have_last && L.same_shape(impl_->last);
  if (!warm) nlp.prepare(L);
  nlp.layout = L;
  nlp.x0 = x0;
  nlp.refs = refs;
  start_primal(L, x0, refs);
  if (warm) start_dual(L);

  Impl& im = *impl_;
  Derived derived = nlp.derive();
  const bool reuse = im.reuse_allowed && im.built && derived.consistent() &&
                     L.same_shape(im.built_layout) && derived == im.built_derived &&
                     next_tag() > im.tag_bound;
  // Until this solve has succeeded (a failed or interrupted one may leave Ipopt's objects in
  // any state), nothing is built.
  im.built = false;
  const SolveStats stats = run_ipopt(warm, reuse);
  if (!stats.ok) {
    im.have_last = false;
    fallback_plan(x0);
    return stats;
  }
  if (!reuse) {
    im.built_layout = L;
    im.built_derived = std::move(derived);
  }
  im.built = true;
  im.tag_bound = next_tag();
  im.last = L;
  im.have_last = true;
  read_plan(L, x0);
  return stats;
}

Nmpc::Layout Nmpc::layout(bool tube) const {
  Layout L;
  L.N = config_.horizon;
  L.nx = nx_;
  L.ny = ny_;
  L.nu = nu_;
  for (int i = 0; i < ny_; ++i) L.out[i] = plant_.measured(i);
  L.y_soft = config_.y_bounds_penalty.has_value();
  L.has_tube = tube;
  L.tube = Tube(config_.tube, ny_);
  L.build();
  return L;
}

// The shifted previous plan (or u_ss), rolled out from x0 so that the dynamics hold at the
// start; slacks at their smallest feasible value.
void Nmpc::start_primal(const Layout& L, const double* x0, const double* refs) {
  const int N = L.N;
  std::vector<double>& z = impl_->nlp->z;
  if (has_plan_) {
    for (int j = 0; j < N; ++j)
      for (int c = 0; c < nu_; ++c) z[L.u(j, c)] = plan_u_[std::min(j + 1, N - 1) * nu_ + c];
  } else {
    for (int j = 0; j < N; ++j)
      for (int c = 0; c < nu_; ++c)
        z[L.u(j, c)] = std::clamp(u_ss_[c], config_.u_bounds[c].lo, config_.u_bounds[c].hi);
  }
  double xs[kMaxDim], xn[kMaxDim];
  std::copy_n(x0, nx_, xs);
  for (int j = 0; j < N; ++j) {
    plant_.f(xs, &z[L.u(j, 0)], xn);
    for (int i = 0; i < nx_; ++i) z[L.x(j + 1, i)] = xs[i] = xn[i];
  }
  for (int j = 1; j <= N && L.y_soft; ++j)
    for (int i = 0; i < ny_; ++i) {
      const double v = z[L.y(j, i)];
      z[L.sy(j, i, 0)] = std::max(0.0, config_.y_bounds[i].lo - v);
      z[L.sy(j, i, 1)] = std::max(0.0, v - config_.y_bounds[i].hi);
    }
  double y[kMaxDim];
  for (int j = 1; j < N && L.has_tube && L.tube.soft(); ++j) {
    L.outputs(z.data(), j, y);
    L.tube.slack_start(y, L.ref(refs, j), &z[L.st(j)]);
  }
}

// Multipliers shifted by one stage, like the primal plan (stage j+1 of a block moves to stage
// j; the last stage keeps its value).
void Nmpc::start_dual(const Layout& L) {
  const int N = L.N;
  auto shift = [&](std::vector<double>& w, int base, int stages, int width) {
    for (int j = 0; j + 1 < stages; ++j)
      std::copy_n(&w[base + (j + 1) * width], width, &w[base + j * width]);
  };
  auto shift_vars = [&](std::vector<double>& w) {
    shift(w, 0, N, nu_);
    shift(w, L.base_x, N, nx_);
    if (L.y_soft) shift(w, L.base_sy, N, 2 * ny_);
    if (L.has_tube && L.tube.soft()) shift(w, L.base_st, N - 1, L.tube.slacks());
  };
  Nlp& nlp = *impl_->nlp;
  shift_vars(nlp.z_l);
  shift_vars(nlp.z_u);
  shift(nlp.lambda, 0, N, nx_);
  if (L.y_soft) shift(nlp.lambda, L.row_y, N, ny_);
  if (L.has_tube) shift(nlp.lambda, L.row_tube, N - 1, L.tube.rows());
}

SolveStats Nmpc::run_ipopt(bool warm, bool reuse) {
  Nlp& nlp = *impl_->nlp;
  Ipopt::IpoptApplication& app = *impl_->app;
  Ipopt::OptionsList& opts = *app.Options();
  // All values were accepted by the constructor; a refusal now is a broken Ipopt.
  set_option(opts, "warm_start_init_point", warm ? "yes" : "no");
  set_option(opts, "mu_init", warm ? config_.solver.mu_init : 0.1);
  set_option(opts, "warm_start_same_structure", reuse ? "yes" : "no");
  // Ipopt 3.11 counts max_cpu_time from the CPU time at which its IpoptData was first
  // initialized, and a reused IpoptData keeps that start: without the offset the limit would
  // cap the sum of all solves since the build, and fail them once the run is long enough (after
  // a time that depends on the machine's speed and load).
  double limit = config_.solver.max_cpu_time;
  if (reuse) limit += Ipopt::CpuTime() - app.IpoptDataObject()->cpu_time_start();
  set_option(opts, "max_cpu_time", limit);

  nlp.finite = false;
  if (!reuse) ++impl_->builds;
  const Ipopt::SmartPtr<Ipopt::TNLP> tnlp(&nlp);
  std::unique_lock<std::mutex> exclusive;
  if (config_.solver.process_exclusive()) exclusive = std::unique_lock(mumps_lock());
  const Ipopt::ApplicationReturnStatus status =
      reuse ? app.ReOptimizeTNLP(tnlp) : app.OptimizeTNLP(tnlp);
  if (exclusive) exclusive.unlock();
  // Only the interrupt flag asks Ipopt to stop.
  if (status == Ipopt::User_Requested_Stop) throw Interrupted();
  SolveStats stats;
  stats.status = static_cast<int>(status);
  auto s = impl_->app->Statistics();
  stats.iterations = Ipopt::IsValid(s) ? s->IterationCount() : 0;
  stats.ok = nlp.finite &&
             (status == Ipopt::Solve_Succeeded || status == Ipopt::Solved_To_Acceptable_Level);
  return stats;
}

// The solution as the plan; inputs clamped to their bounds, which Ipopt may overstep by its
// bound relaxation.
void Nmpc::read_plan(const Layout& L, const double* x0) {
  const std::vector<double>& z = impl_->nlp->z;
  for (int j = 0; j < L.N; ++j)
    for (int c = 0; c < nu_; ++c)
      plan_u_[j * nu_ + c] =
          std::clamp(z[L.u(j, c)], config_.u_bounds[c].lo, config_.u_bounds[c].hi);
  std::copy_n(x0, nx_, plan_x_.data());
  for (int j = 1; j <= L.N; ++j)
    for (int i = 0; i < nx_; ++i) plan_x_[j * nx_ + i] = z[L.x(j, i)];
  has_plan_ = true;
}

std::string Nmpc::check_derivatives(const double* x0, const double* refs) {
  Impl& im = *impl_;
  if (Ipopt::IsNull(im.check_journal)) {
    im.check_journal = new Ipopt::StreamJournal("derivative_check", Ipopt::J_NONE);
    im.check_journal->SetOutputStream(&im.check_report);
    if (!im.app->Jnlst()->AddJournal(Ipopt::GetRawPtr(im.check_journal)))
      throw std::runtime_error("Ipopt refused the derivative checker's journal");
  }
  im.check_report.str("");
  im.built = false;  // the checker runs only when Ipopt builds its objects (TNLPAdapter::GetSpaces)
  Ipopt::OptionsList& opts = *im.app->Options();
  // The checker prints its findings at J_WARNING and its verdict at J_SUMMARY, both as J_NLP.
  auto silence = [&] {
    im.check_journal->SetAllPrintLevels(Ipopt::J_NONE);
    set_option(opts, "derivative_test", "none");
    set_option(opts, "point_perturbation_radius", 10.0);  // Ipopt's default
  };
  im.check_journal->SetPrintLevel(Ipopt::J_NLP, Ipopt::J_WARNING);
  set_option(opts, "derivative_test", "second-order");
  // At the start itself: by default the checker moves up to 10 away from it, which takes the
  // unbounded states out of a model's domain (negative levels) and the objective beyond what
  // its forward differences resolve.
  set_option(opts, "point_perturbation_radius", 0.0);
  try {
    solve(x0, refs);
  } catch (...) {
    silence();
    throw;
  }
  silence();
  return im.check_report.str();
}

bool Nmpc::timed_out(int status) {
  return static_cast<Ipopt::ApplicationReturnStatus>(status) == Ipopt::Maximum_CpuTime_Exceeded;
}

const char* Nmpc::status_name(int status) {
  // A switch, so that a status this list misses shows as a -Wswitch warning.
  // clang-format off
  switch (static_cast<Ipopt::ApplicationReturnStatus>(status)) {
    case Ipopt::Solve_Succeeded:                     return "solved";
    case Ipopt::Solved_To_Acceptable_Level:          return "acceptable";
    case Ipopt::Infeasible_Problem_Detected:         return "infeasible";
    case Ipopt::Search_Direction_Becomes_Too_Small:  return "direction_too_small";
    case Ipopt::Diverging_Iterates:                  return "diverging";
    case Ipopt::User_Requested_Stop:                 return "user_stop";
    case Ipopt::Feasible_Point_Found:                return "feasible_point";
    case Ipopt::Maximum_Iterations_Exceeded:         return "max_iter";
    case Ipopt::Restoration_Failed:                  return "restoration_failed";
    case Ipopt::Error_In_Step_Computation:           return "step_error";
    case Ipopt::Maximum_CpuTime_Exceeded:            return "max_cpu_time";
    case Ipopt::Not_Enough_Degrees_Of_Freedom:       return "too_few_dof";
    case Ipopt::Invalid_Problem_Definition:          return "invalid_problem";
    case Ipopt::Invalid_Option:                      return "invalid_option";
    case Ipopt::Invalid_Number_Detected:             return "invalid_number";
    case Ipopt::Unrecoverable_Exception:             return "unrecoverable";
    case Ipopt::NonIpopt_Exception_Thrown:           return "non_ipopt_exception";
    case Ipopt::Insufficient_Memory:                 return "insufficient_memory";
    case Ipopt::Internal_Error:                      return "internal_error";
  }
  // clang-format on
  return "unknown";
}

}  // namespace tubeguard::engine
