#include "engine/controller.hpp"

#include <IpIpoptApplication.hpp>
#include <IpJournalist.hpp>
#include <IpSolveStatistics.hpp>

#include <algorithm>
#include <cstddef>
#include <functional>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "engine/ipm/ipm.hpp"
#include "engine/ipopt_mirror.hpp"
#include "engine/kkt/ma27.hpp"
#include "engine/nlp.hpp"
#include "engine/nlp_layout.hpp"
#include "engine/output_box.hpp"
#include "engine/tube.hpp"

namespace tubeguard::engine {

namespace {

using ipopt_mirror::next_tag;
using nlp::entries;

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

}  // namespace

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
  // of the last solve, which succeeded, built for built_derived (see ipopt_mirror::Derived).
  bool built = false;
  bool reuse_allowed = true;  // set_structure_reuse
  long builds = 0;
  Layout built_layout;
  ipopt_mirror::Derived built_derived;
  // Above every tag the built objects hold (see next_tag): a solve may reuse them only while
  // the thread it runs on hands out tags above it.
  Ipopt::TaggedObject::Tag tag_bound = 0;
  // check_derivatives' journal, silent outside a check; Ipopt keeps it as long as the app.
  Ipopt::SmartPtr<Ipopt::StreamJournal> check_journal;
  std::ostringstream check_report;
  // The stage-wise method's solver and its point (controller.solver.method = stagewise).
  ipm::Solver stagewise;
  ipm::Point point;
};

// The NLP Ipopt solves, through the same callbacks, for the stage-wise method: stage j holds
// u_j, x_j, w_j and stage j's slacks and rows, except the dynamics x_{j+1} - f(x_j, u_j), which
// stand with x_{j+1} (their identity there keeps each stage's rows of full rank).
class Nmpc::StageProblem final : public ipm::Problem {
 public:
  StageProblem(Ipopt::TNLP& nlp, const Layout& L) : nlp_(nlp), L_(L) {}

  ipm::Sizes sizes() override { return {L_.n, L_.m, L_.nnz_jac(), L_.nnz_hess()}; }
  void bounds(double* x_l, double* x_u, double* g_l, double* g_u) override {
    nlp_.get_bounds_info(L_.n, x_l, x_u, L_.m, g_l, g_u);
  }
  void stages(int* vs, int* rs) override {
    const Layout& L = L_;
    for (int j = 0; j <= L.N; ++j) {
      for (int c = 0; c < L.nu && j < L.N; ++c) vs[L.u(j, c)] = j;
      if (j == 0) continue;
      for (int i = 0; i < L.nx; ++i) vs[L.x(j, i)] = j;
      for (int e = 0; e < L.ne; ++e) vs[L.w(j, e)] = j;
      for (int k = 0; k < L.box.slacks(); ++k) vs[L.sy(j) + k] = j;
      for (int k = 0; k < L.tube.slacks() && L.has_tube && j < L.N; ++k) vs[L.st(j) + k] = j;
      for (int i = 0; i < L.nx; ++i) rs[L.dyn(j - 1, i)] = j;
      for (int e = 0; e < L.ne; ++e) rs[L.out_row(j, e)] = j;
      for (int k = 0; k < L.box.rows(); ++k) rs[L.box_row(j) + k] = j;
      for (int k = 0; k < L.tube.rows() && L.has_tube && j < L.N; ++k) rs[L.tube_row(j) + k] = j;
    }
  }
  void jacobian_structure(int* row, int* col) override {
    nlp_.eval_jac_g(L_.n, nullptr, false, L_.m, L_.nnz_jac(), row, col, nullptr);
  }
  void hessian_structure(int* row, int* col) override {
    nlp_.eval_h(L_.n, nullptr, false, 1.0, L_.m, nullptr, false, L_.nnz_hess(), row, col, nullptr);
  }
  bool f(const double* x, bool new_x, double& value) override {
    return nlp_.eval_f(L_.n, x, new_x, value);
  }
  bool grad_f(const double* x, bool new_x, double* g) override {
    return nlp_.eval_grad_f(L_.n, x, new_x, g);
  }
  bool g(const double* x, bool new_x, double* g) override {
    return nlp_.eval_g(L_.n, x, new_x, L_.m, g);
  }
  bool jacobian(const double* x, bool new_x, double* val) override {
    return nlp_.eval_jac_g(L_.n, x, new_x, L_.m, L_.nnz_jac(), nullptr, nullptr, val);
  }
  bool hessian(const double* x, bool new_x, double sigma, const double* lambda,
               double* val) override {
    return nlp_.eval_h(L_.n, x, new_x, sigma, L_.m, lambda, true, L_.nnz_hess(), nullptr, nullptr,
                       val);
  }
  bool between_iterations() override {
    return nlp_.intermediate_callback(Ipopt::RegularMode, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, nullptr,
                                      nullptr);
  }

 private:
  Ipopt::TNLP& nlp_;
  const Layout& L_;
};

namespace {

// Ipopt's return status for the stage-wise method's, so that results and samples read one
// code whichever method ran.
int ipopt_status(ipm::Status s) {
  switch (s) {
    case ipm::Status::solved:
      return Ipopt::Solve_Succeeded;
    case ipm::Status::acceptable:
      return Ipopt::Solved_To_Acceptable_Level;
    case ipm::Status::max_iter:
      return Ipopt::Maximum_Iterations_Exceeded;
    case ipm::Status::stopped:
      return Ipopt::User_Requested_Stop;
    case ipm::Status::failed:
      return Ipopt::Error_In_Step_Computation;
    case ipm::Status::eval_error:
      return Ipopt::Invalid_Number_Detected;
    case ipm::Status::structure:
      return Ipopt::Invalid_Problem_Definition;
  }
  return Ipopt::Internal_Error;
}

}  // namespace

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
  w.flag(L.box.soft());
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
  L.box = OutputBox(config_.y_bounds, r.flag() ? std::optional<double>(1.0) : std::nullopt);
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
  if (config_.solver.method == SolverConfig::Method::stagewise) {
    const SolveStats stats = run_stagewise(warm);
    im.have_last = stats.ok;
    if (!stats.ok) {
      fallback_plan(x0);
      return stats;
    }
    im.last = L;
    read_plan(L, x0);
    return stats;
  }
  ipopt_mirror::Derived derived = nlp.derive();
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
  for (int i = 0; i < ny_; ++i) {
    const int m = plant_.measured(i);
    L.out[i] = m >= 0 ? m : nx_ + L.ne++;
  }
  L.box = OutputBox(config_.y_bounds, config_.y_bounds_penalty);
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
  double y[kMaxDim];
  for (int j = 1; j <= N && L.ne > 0; ++j) {
    plant_.output_values(&z[L.x(j, 0)], y, nullptr);
    std::copy_n(y, L.ne, &z[L.w(j, 0)]);
  }
  for (int j = 1; j <= N && L.box.soft(); ++j) {
    L.outputs(z.data(), j, y);
    L.box.slack_start(y, &z[L.sy(j)]);
  }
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
    if (L.ne > 0) shift(w, L.base_w, N, L.ne);
    if (L.box.soft()) shift(w, L.base_sy, N, L.box.slacks());
    if (L.has_tube && L.tube.soft()) shift(w, L.base_st, N - 1, L.tube.slacks());
  };
  Nlp& nlp = *impl_->nlp;
  shift_vars(nlp.z_l);
  shift_vars(nlp.z_u);
  shift(nlp.lambda, 0, N, nx_);
  if (L.ne > 0) shift(nlp.lambda, L.row_w, N, L.ne);
  if (L.box.soft()) shift(nlp.lambda, L.row_y, N, L.box.rows());
  if (L.has_tube) shift(nlp.lambda, L.row_tube, N - 1, L.tube.rows());
}

// The budget spent counts as solved: with a small max_iter the method is a real-time iteration
// scheme, whose answer is the point its iterations reached.
SolveStats Nmpc::run_stagewise(bool warm) {
  Nlp& nlp = *impl_->nlp;
  StageProblem problem(nlp, nlp.layout);
  ipm::Options o;
  o.max_iter = config_.solver.max_iter;
  o.tol = config_.solver.tol;
  o.warm = warm;
  o.mu_init = config_.solver.mu_init;
  ipm::Point& pt = impl_->point;
  pt.x = nlp.z;
  pt.z_l = nlp.z_l;
  pt.z_u = nlp.z_u;
  pt.lambda = nlp.lambda;
  const ipm::Result r = impl_->stagewise.solve(problem, o, pt);
  if (r.status == ipm::Status::stopped) throw Interrupted();
  SolveStats stats;
  stats.status = ipopt_status(r.status);
  stats.iterations = r.iterations;
  nlp.finite = std::all_of(pt.x.begin(), pt.x.end(), [](double v) { return std::isfinite(v); });
  stats.ok =
      nlp.finite && (r.status == ipm::Status::solved || r.status == ipm::Status::acceptable ||
                     r.status == ipm::Status::max_iter);
  if (stats.ok) {
    nlp.z = pt.x;
    nlp.z_l = pt.z_l;
    nlp.z_u = pt.z_u;
    nlp.lambda = pt.lambda;
  }
  return stats;
}

SolveStats Nmpc::run_ipopt(bool warm, bool reuse) {
  Nlp& nlp = *impl_->nlp;
  Ipopt::IpoptApplication& app = *impl_->app;
  Ipopt::OptionsList& opts = *app.Options();
  // All values were accepted by the constructor; a refusal now is a broken Ipopt.
  set_option(opts, "warm_start_init_point", warm ? "yes" : "no");
  set_option(opts, "mu_init", warm ? config_.solver.mu_init : 0.1);
  set_option(opts, "warm_start_same_structure", reuse ? "yes" : "no");
  set_option(opts, "max_cpu_time",
             ipopt_mirror::max_cpu_time(app, config_.solver.max_cpu_time, reuse));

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
