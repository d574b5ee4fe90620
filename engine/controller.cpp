#include "engine/controller.hpp"

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace tubeguard::engine {

using Ipopt::Index;
using Ipopt::Number;

namespace {

constexpr double kInf = 1e20;  // beyond Ipopt's nlp_{lower,upper}_bound_inf

// Where every quantity of the NLP lives: the one place that knows the variable and row order.
//
// Variables (multiple shooting, x_{0|k} is data, not a variable):
//   u_{j}      j = 0..N-1        nu each
//   x_{j}      j = 1..N          nx each
//   s^y_{j,i}  j = 1..N          (lo, hi) pair per output, if the output bounds are soft
//   s^t_{j}    j = 1..N-1        one per stage (l2) or a (lo, hi) pair per output (linf), if
//                                the tube is active and soft
// Rows:
//   dyn_{j,i}  j = 0..N-1        x_{j+1} - f(x_j, u_j) = 0
//   ybox_{j,i} j = 1..N          lo <= x_{j,i} + s^y_lo - s^y_hi <= hi      (soft bounds only)
//   tube_{j}   j = 1..N-1        l2:   (|x_j - ref|^2 - eps^2) / (2 eps) - s^t <= 0
//              (tube_{j,i})      linf: ref_i - eps <= x_{j,i} + s^t_lo - s^t_hi <= ref_i + eps
// The l2 row is scaled by 1/(2 eps) so that near the tube's edge it reads like |x - ref| - eps,
// which keeps the slack (and the exact-penalty weight) in units of the output.
struct Layout {
  int N = 0, nx = 0, nu = 0;
  bool y_soft = false, tube = false, tube_l2 = true, tube_soft = false;
  int n = 0, m = 0;
  int base_x = 0, base_sy = 0, base_st = 0;
  int row_y = 0, row_tube = 0;

  void build() {
    base_x = N * nu;
    base_sy = base_x + N * nx;
    base_st = base_sy + (y_soft ? 2 * N * nx : 0);
    n = base_st + (tube && tube_soft ? (N - 1) * (tube_l2 ? 1 : 2 * nx) : 0);
    row_y = N * nx;
    row_tube = row_y + (y_soft ? N * nx : 0);
    m = row_tube + (tube ? (N - 1) * (tube_l2 ? 1 : nx) : 0);
  }
  bool same_shape(const Layout& o) const {
    return N == o.N && nx == o.nx && nu == o.nu && y_soft == o.y_soft && tube == o.tube &&
           tube_l2 == o.tube_l2 && tube_soft == o.tube_soft;
  }

  int u(int j, int c) const { return j * nu + c; }
  int x(int j, int i) const { return base_x + (j - 1) * nx + i; }
  int sy(int j, int i, int hi) const { return base_sy + 2 * ((j - 1) * nx + i) + hi; }
  int st(int j) const { return base_st + (j - 1); }
  int st(int j, int i, int hi) const { return base_st + 2 * ((j - 1) * nx + i) + hi; }
  int dyn(int j, int i) const { return j * nx + i; }
  int ybox(int j, int i) const { return row_y + (j - 1) * nx + i; }
  int tube_row(int j) const { return row_tube + (j - 1); }
  int tube_row(int j, int i) const { return row_tube + (j - 1) * nx + i; }

  int nnz_jac() const {
    int nnz = nx * (1 + nu) + (N - 1) * nx * (1 + nx + nu);
    if (y_soft) nnz += N * nx * 3;
    if (tube) nnz += (N - 1) * (tube_l2 ? nx + (tube_soft ? 1 : 0) : nx * (tube_soft ? 3 : 1));
    return nnz;
  }
  int nnz_hess() const {
    const int z = nx + nu;
    return nu * (nu + 1) / 2 + (N - 1) * z * (z + 1) / 2 + nx * (nx + 1) / 2;
  }
};

}  // namespace

// The NLP in the order Ipopt calls it (as Ipopt's hs071 example).
class Nmpc::Nlp final : public Ipopt::TNLP {
 public:
  Nlp(const Plant& plant, const ControllerConfig& config, const std::vector<double>& u_ss)
      : plant_(plant), config_(config), u_ss_(u_ss) {}

  Layout layout;
  const double* x0 = nullptr;    // nx
  const double* refs = nullptr;  // (N-1) x nx, when the tube is active
  // Starting point and, on output, the solution (primal, bound and constraint multipliers).
  std::vector<double> z, z_l, z_u, lambda;
  bool warm = false;  // start from z, z_l, z_u, lambda as given
  bool finite = false;

  void prepare(const Layout& l) {
    layout = l;
    const int nz = plant_.nx() + plant_.nu();
    z.resize(l.n);
    z_l.resize(l.n);
    z_u.resize(l.n);
    lambda.resize(l.m);
    fx_.resize(plant_.nx() * plant_.nx());
    fu_.resize(plant_.nx() * plant_.nu());
    hz_.resize(nz * nz);
    hl_.resize(nz * nz);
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
        for (int i = 0; i < L.nx; ++i)
          x_l[L.x(j, i)] = config_.y_bounds[i].lo, x_u[L.x(j, i)] = config_.y_bounds[i].hi;
    }
    for (Index i = L.base_sy; i < n; ++i) x_l[i] = 0.0;  // all slacks

    for (Index r = 0; r < m; ++r) g_l[r] = 0.0, g_u[r] = 0.0;
    if (L.y_soft) {
      for (int j = 1; j <= L.N; ++j)
        for (int i = 0; i < L.nx; ++i)
          g_l[L.ybox(j, i)] = config_.y_bounds[i].lo, g_u[L.ybox(j, i)] = config_.y_bounds[i].hi;
    }
    if (L.tube) {
      const double eps = config_.tube.radius;
      for (int j = 1; j < L.N; ++j) {
        if (L.tube_l2) {
          g_l[L.tube_row(j)] = -kInf;
          g_u[L.tube_row(j)] = 0.0;
        } else {
          for (int i = 0; i < L.nx; ++i) {
            const double r = refs[(j - 1) * L.nx + i];
            g_l[L.tube_row(j, i)] = r - eps;
            g_u[L.tube_row(j, i)] = r + eps;
          }
        }
      }
    }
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
      for (int i = 0; i < L.nx; ++i) {
        const double d = v[L.x(j + 1, i)] - c.setpoint[i];
        f += w * c.Q[i] * d * d;
      }
    }
    if (L.y_soft) {
      double s = 0.0;
      for (Index i = L.base_sy; i < L.base_st; ++i) s += v[i];
      f += *c.y_bounds_penalty * s;
    }
    if (L.tube && L.tube_soft) {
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
      for (int i = 0; i < L.nx; ++i)
        g[L.x(j + 1, i)] = 2.0 * w * c.Q[i] * (v[L.x(j + 1, i)] - c.setpoint[i]);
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
        for (int i = 0; i < L.nx; ++i)
          g[L.ybox(j, i)] = v[L.x(j, i)] + v[L.sy(j, i, 0)] - v[L.sy(j, i, 1)];
    }
    if (L.tube) {
      const double eps = config_.tube.radius;
      for (int j = 1; j < L.N; ++j) {
        const double* r = refs + (j - 1) * L.nx;
        if (L.tube_l2) {
          double d2 = 0.0;
          for (int i = 0; i < L.nx; ++i) {
            const double d = v[L.x(j, i)] - r[i];
            d2 += d * d;
          }
          g[L.tube_row(j)] = (d2 - eps * eps) / (2.0 * eps) - (L.tube_soft ? v[L.st(j)] : 0.0);
        } else {
          for (int i = 0; i < L.nx; ++i)
            g[L.tube_row(j, i)] =
                v[L.x(j, i)] + (L.tube_soft ? v[L.st(j, i, 0)] - v[L.st(j, i, 1)] : 0.0);
        }
      }
    }
    return true;
  }

  bool eval_jac_g(Index, const Number* v, bool, Index, Index nele, Index* row, Index* col,
                  Number* val) override {
    const Layout& L = layout;
    const int nx = L.nx, nu = L.nu;
    Index e = 0;
    // Structure and values are written by the same walk, so they cannot drift apart.
    auto put = [&](Index r, Index c, double value) {
      if (val) {
        val[e] = value;
      } else {
        row[e] = r;
        col[e] = c;
      }
      ++e;
    };
    for (int j = 0; j < L.N; ++j) {
      if (val) {
        const double* xj = (j == 0) ? x0 : v + L.x(j, 0);
        plant_.jacobian(xj, v + L.u(j, 0), fx_.data(), fu_.data());
      }
      for (int i = 0; i < nx; ++i) {
        const Index r = L.dyn(j, i);
        put(r, L.x(j + 1, i), 1.0);
        if (j > 0)
          for (int c = 0; c < nx; ++c) put(r, L.x(j, c), val ? -fx_[c * nx + i] : 0.0);
        for (int c = 0; c < nu; ++c) put(r, L.u(j, c), val ? -fu_[c * nx + i] : 0.0);
      }
    }
    if (L.y_soft) {
      for (int j = 1; j <= L.N; ++j)
        for (int i = 0; i < nx; ++i) {
          const Index r = L.ybox(j, i);
          put(r, L.x(j, i), 1.0);
          put(r, L.sy(j, i, 0), 1.0);
          put(r, L.sy(j, i, 1), -1.0);
        }
    }
    if (L.tube) {
      const double eps = config_.tube.radius;
      for (int j = 1; j < L.N; ++j) {
        if (L.tube_l2) {
          const Index r = L.tube_row(j);
          for (int c = 0; c < nx; ++c)
            put(r, L.x(j, c), val ? (v[L.x(j, c)] - refs[(j - 1) * nx + c]) / eps : 0.0);
          if (L.tube_soft) put(r, L.st(j), -1.0);
        } else {
          for (int i = 0; i < nx; ++i) {
            const Index r = L.tube_row(j, i);
            put(r, L.x(j, i), 1.0);
            if (L.tube_soft) {
              put(r, L.st(j, i, 0), 1.0);
              put(r, L.st(j, i, 1), -1.0);
            }
          }
        }
      }
    }
    return e == nele;
  }

  bool eval_h(Index, const Number* v, bool, Number sigma, Index, const Number* lam, bool,
              Index nele, Index* row, Index* col, Number* val) override {
    const Layout& L = layout;
    const auto& c = config_;
    const int nx = L.nx, nu = L.nu, nz = nx + nu;
    Index e = 0;
    // Lower triangle of one dense symmetric block over the given global indices.
    auto block = [&](const int* idx, int dim, const double* h, int ld) {
      for (int a = 0; a < dim; ++a)
        for (int b = 0; b <= a; ++b) {
          if (val) {
            val[e] = h[b * ld + a];
          } else {
            row[e] = std::max(idx[a], idx[b]);
            col[e] = std::min(idx[a], idx[b]);
          }
          ++e;
        }
    };
    int idx[2 * kMaxDim];
    for (int j = 0; j < L.N; ++j) {
      // Stage j couples (x_j, u_j); at j = 0 only u_0 is a variable.
      for (int i = 0; i < nx; ++i) idx[i] = (j == 0) ? -1 : L.x(j, i);
      for (int a = 0; a < nu; ++a) idx[nx + a] = L.u(j, a);
      if (val) {
        const double* xj = (j == 0) ? x0 : v + L.x(j, 0);
        plant_.hessian(xj, v + L.u(j, 0), lam + L.dyn(j, 0), hz_.data());
        for (int q = 0; q < nz * nz; ++q) hl_[q] = -hz_[q];
        for (int a = 0; a < nu; ++a) hl_[(nx + a) * nz + nx + a] += 2.0 * sigma * c.R[a];
        if (j > 0) {
          double diag = 0.0;
          if (L.tube && L.tube_l2) diag = lam[L.tube_row(j)] / c.tube.radius;
          for (int i = 0; i < nx; ++i) hl_[i * nz + i] += 2.0 * sigma * c.Q[i] + diag;
        }
      }
      if (j == 0)
        block(idx + nx, nu, hl_.data() + nx * nz + nx, nz);
      else
        block(idx, nz, hl_.data(), nz);
    }
    for (int i = 0; i < nx; ++i) idx[i] = L.x(L.N, i);
    if (val) {
      std::fill(hl_.begin(), hl_.end(), 0.0);
      for (int i = 0; i < nx; ++i) hl_[i * nz + i] = 2.0 * sigma * c.terminal_weight * c.Q[i];
    }
    block(idx, nx, hl_.data(), nz);
    return e == nele;
  }

  // Called by Ipopt once per iteration (and before the first): false stops the solve.
  bool intermediate_callback(Ipopt::AlgorithmMode, Index, Number, Number, Number, Number, Number,
                             Number, Number, Number, Index, const Ipopt::IpoptData*,
                             Ipopt::IpoptCalculatedQuantities*) override {
    return !(interrupt && interrupt->load(std::memory_order_relaxed));
  }

  const std::atomic<bool>* interrupt = nullptr;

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

 private:
  const Plant& plant_;
  const ControllerConfig& config_;
  const std::vector<double>& u_ss_;
  std::vector<double> fx_, fu_, hz_, hl_, tmp_;
};

struct Nmpc::Impl {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  Ipopt::SmartPtr<Nlp> nlp;
  Layout last;  // shape of the previous successful solve
  bool have_last = false;
};

Nmpc::Nmpc(const Plant& plant, ControllerConfig config)
    : plant_(plant),
      config_(std::move(config)),
      nx_(plant.nx()),
      nu_(plant.nu()),
      u_ss_(nu_),
      plan_u_(config_.horizon * nu_),
      plan_x_((config_.horizon + 1) * nx_),
      impl_(std::make_unique<Impl>()) {
  config_changed();
  // No console journalist: nothing of Ipopt may reach stdout, which carries results.
  impl_->app = new Ipopt::IpoptApplication(false);
  auto opts = impl_->app->Options();
  // Ipopt answers a value it refuses with false (and a message to no one): refuse the
  // controller instead of solving with a default the configuration did not ask for.
  auto check = [](bool ok, const char* name) {
    if (!ok) throw std::runtime_error(std::string("Ipopt refused the value of option ") + name);
  };
  auto set_int = [&](const char* name, int v) { check(opts->SetIntegerValue(name, v), name); };
  auto set_num = [&](const char* name, double v) { check(opts->SetNumericValue(name, v), name); };
  auto set_str = [&](const char* name, const char* v) {
    check(opts->SetStringValue(name, v), name);
  };
  set_int("print_level", 0);
  set_str("sb", "yes");
  set_str("hessian_approximation", "exact");
  set_str("linear_solver", "mumps");
  set_int("max_iter", config_.solver.max_iter);
  set_num("tol", config_.solver.tol);
  set_num("max_cpu_time", config_.solver.max_cpu_time);
  // Read only when warm_start_init_point is yes: the shifted plan is trusted up to its bounds.
  set_num("warm_start_bound_push", 1e-9);
  set_num("warm_start_mult_bound_push", 1e-9);
  set_num("warm_start_slack_bound_push", 1e-9);
  // With tol as loose as 1e-6, still hold the tube and the dynamics to 1e-6 in the output's
  // units (the default, 1e-4, is 1% of the radius).
  set_num("constr_viol_tol", 1e-6);
  // A warm start at a fixed small mu (monotone) takes 1 iteration at steady state but jams
  // when soft bounds change activity under attack (max_iter failures); the adaptive update
  // converged at every step of the paper's scenarios.
  set_str("mu_strategy", "adaptive");
  // One MUMPS solve per iteration instead of two; refinement still runs whenever the residual
  // test asks for it (-27% instructions per iteration).
  set_int("min_refinement_steps", 0);
  // The KKT matrix is small and well scaled by Ipopt's gradient scaling: MUMPS' own
  // permutation and scaling only cost time (-11% instructions per iteration).
  set_int("mumps_permuting_scaling", 0);
  set_int("mumps_scaling", 0);
  // MUMPS reserves 10x its workspace estimate by default; 5% extra suffices here (Ipopt grows it
  // on demand) and halves a step under ASan, where every large block is fresh mmap'ed pages.
  set_int("mumps_mem_percent", 5);
  // The per-solve options, once here so that a refused value shows now, not at a solve.
  set_str("warm_start_init_point", "no");
  set_num("mu_init", config_.solver.mu_init);
  // Initialize("") skips reading ./ipopt.opt, which would silently override these options.
  const Ipopt::ApplicationReturnStatus init = impl_->app->Initialize("");
  if (init != Ipopt::Solve_Succeeded)
    throw std::runtime_error(std::string("Ipopt failed to initialize (") + status_name(init) + ")");
  impl_->nlp = new Nlp(plant_, config_, u_ss_);
}

void Nmpc::set_interrupt(const std::atomic<bool>* flag) { impl_->nlp->interrupt = flag; }

Nmpc::~Nmpc() = default;

void Nmpc::config_changed() {
  std::vector<double> sp(config_.setpoint.data(), config_.setpoint.data() + nx_);
  plant_.steady_input(sp.data(), u_ss_.data());
}

void Nmpc::rollout(const double* x0, const double* u, double* x) const {
  std::copy_n(x0, nx_, x);
  for (int j = 0; j < config_.horizon; ++j) plant_.f(x + j * nx_, u + j * nu_, x + (j + 1) * nx_);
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
  const int N = config_.horizon;
  Nlp& nlp = *impl_->nlp;
  Layout L;
  L.N = N;
  L.nx = nx_;
  L.nu = nu_;
  L.y_soft = config_.y_bounds_penalty.has_value();
  L.tube = refs != nullptr;
  L.tube_l2 = config_.tube.norm == TubeNorm::l2;
  L.tube_soft = config_.tube.soft_penalty.has_value();
  L.build();

  const bool warm = config_.solver.warm_start && impl_->have_last && L.same_shape(impl_->last);
  std::vector<double>& z = nlp.z;
  if (!warm) nlp.prepare(L);
  nlp.layout = L;
  nlp.x0 = x0;
  nlp.refs = refs;

  // Primal start: the shifted previous plan (or u_ss), rolled out from x0 so that the
  // dynamics hold at the start; slacks at their smallest feasible value.
  if (has_plan_) {
    for (int j = 0; j < N; ++j)
      for (int c = 0; c < nu_; ++c) z[L.u(j, c)] = plan_u_[std::min(j + 1, N - 1) * nu_ + c];
  } else {
    for (int j = 0; j < N; ++j)
      for (int c = 0; c < nu_; ++c)
        z[L.u(j, c)] = std::clamp(u_ss_[c], config_.u_bounds[c].lo, config_.u_bounds[c].hi);
  }
  {
    double xs[(kMaxDim)], xn[kMaxDim];
    std::copy_n(x0, nx_, xs);
    for (int j = 0; j < N; ++j) {
      plant_.f(xs, &z[L.u(j, 0)], xn);
      for (int i = 0; i < nx_; ++i) z[L.x(j + 1, i)] = xs[i] = xn[i];
    }
  }
  for (int j = 1; j <= N && L.y_soft; ++j)
    for (int i = 0; i < nx_; ++i) {
      const double v = z[L.x(j, i)];
      z[L.sy(j, i, 0)] = std::max(0.0, config_.y_bounds[i].lo - v);
      z[L.sy(j, i, 1)] = std::max(0.0, v - config_.y_bounds[i].hi);
    }
  if (L.tube && L.tube_soft) {
    const double eps = config_.tube.radius;
    for (int j = 1; j < N; ++j) {
      const double* r = refs + (j - 1) * nx_;
      if (L.tube_l2) {
        double d2 = 0.0;
        for (int i = 0; i < nx_; ++i) d2 += (z[L.x(j, i)] - r[i]) * (z[L.x(j, i)] - r[i]);
        z[L.st(j)] = std::max(0.0, (d2 - eps * eps) / (2.0 * eps));
      } else {
        for (int i = 0; i < nx_; ++i) {
          const double d = z[L.x(j, i)] - r[i];
          z[L.st(j, i, 0)] = std::max(0.0, -d - eps);
          z[L.st(j, i, 1)] = std::max(0.0, d - eps);
        }
      }
    }
  }
  if (warm) {
    // Dual start: multipliers shifted by one stage, like the primal plan (stage j+1 of a
    // block moves to stage j; the last stage keeps its value).
    auto shift = [&](std::vector<double>& w, int base, int stages, int width) {
      for (int j = 0; j + 1 < stages; ++j)
        std::copy_n(&w[base + (j + 1) * width], width, &w[base + j * width]);
    };
    auto shift_vars = [&](std::vector<double>& w) {
      shift(w, 0, N, nu_);
      shift(w, L.base_x, N, nx_);
      if (L.y_soft) shift(w, L.base_sy, N, 2 * nx_);
      if (L.tube && L.tube_soft) shift(w, L.base_st, N - 1, L.tube_l2 ? 1 : 2 * nx_);
    };
    shift_vars(nlp.z_l);
    shift_vars(nlp.z_u);
    shift(nlp.lambda, 0, N, nx_);
    if (L.y_soft) shift(nlp.lambda, L.row_y, N, nx_);
    if (L.tube) shift(nlp.lambda, L.row_tube, N - 1, L.tube_l2 ? 1 : nx_);
  }

  auto opts = impl_->app->Options();
  // Both values were accepted by the constructor; a refusal now is a broken Ipopt.
  if (!opts->SetStringValue("warm_start_init_point", warm ? "yes" : "no") ||
      !opts->SetNumericValue("mu_init", warm ? config_.solver.mu_init : 0.1))
    throw std::runtime_error("Ipopt refused a per-solve option");

  nlp.finite = false;
  const Ipopt::ApplicationReturnStatus status =
      impl_->app->OptimizeTNLP(Ipopt::SmartPtr<Ipopt::TNLP>(&nlp));
  // Only the interrupt flag asks Ipopt to stop.
  if (status == Ipopt::User_Requested_Stop) throw Interrupted();
  SolveStats stats;
  stats.status = static_cast<int>(status);
  auto s = impl_->app->Statistics();
  stats.iterations = Ipopt::IsValid(s) ? s->IterationCount() : 0;
  stats.ok = nlp.finite &&
             (status == Ipopt::Solve_Succeeded || status == Ipopt::Solved_To_Acceptable_Level);
  if (!stats.ok) {
    impl_->have_last = false;
    fallback_plan(x0);
    return stats;
  }
  impl_->last = L;
  impl_->have_last = true;
  for (int j = 0; j < N; ++j)
    for (int c = 0; c < nu_; ++c)
      plan_u_[j * nu_ + c] =
          std::clamp(z[L.u(j, c)], config_.u_bounds[c].lo, config_.u_bounds[c].hi);
  std::copy_n(x0, nx_, plan_x_.data());
  for (int j = 1; j <= N; ++j)
    for (int i = 0; i < nx_; ++i) plan_x_[j * nx_ + i] = z[L.x(j, i)];
  has_plan_ = true;
  return stats;
}

bool Nmpc::timed_out(int status) {
  return static_cast<Ipopt::ApplicationReturnStatus>(status) == Ipopt::Maximum_CpuTime_Exceeded;
}

const char* Nmpc::status_name(int status) {
  switch (static_cast<Ipopt::ApplicationReturnStatus>(status)) {
    case Ipopt::Solve_Succeeded:
      return "solved";
    case Ipopt::Solved_To_Acceptable_Level:
      return "acceptable";
    case Ipopt::Infeasible_Problem_Detected:
      return "infeasible";
    case Ipopt::Search_Direction_Becomes_Too_Small:
      return "direction_too_small";
    case Ipopt::Diverging_Iterates:
      return "diverging";
    case Ipopt::User_Requested_Stop:
      return "user_stop";
    case Ipopt::Feasible_Point_Found:
      return "feasible_point";
    case Ipopt::Maximum_Iterations_Exceeded:
      return "max_iter";
    case Ipopt::Restoration_Failed:
      return "restoration_failed";
    case Ipopt::Error_In_Step_Computation:
      return "step_error";
    case Ipopt::Maximum_CpuTime_Exceeded:
      return "max_cpu_time";
    case Ipopt::Not_Enough_Degrees_Of_Freedom:
      return "too_few_dof";
    case Ipopt::Invalid_Problem_Definition:
      return "invalid_problem";
    case Ipopt::Invalid_Option:
      return "invalid_option";
    case Ipopt::Invalid_Number_Detected:
      return "invalid_number";
    case Ipopt::Unrecoverable_Exception:
      return "unrecoverable";
    case Ipopt::NonIpopt_Exception_Thrown:
      return "non_ipopt_exception";
    case Ipopt::Insufficient_Memory:
      return "insufficient_memory";
    case Ipopt::Internal_Error:
      return "internal_error";
  }
  return "unknown";
}

}  // namespace tubeguard::engine
