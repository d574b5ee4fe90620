#include "engine/ipm/ipm.hpp"

#include "engine/ipm/impl.hpp"

namespace tubeguard::ipm {

Solver::Solver() : impl_(std::make_unique<Impl>()) {}
Solver::~Solver() = default;

const char* status_name(Status s) {
  switch (s) {
    case Status::solved:
      return "solved";
    case Status::acceptable:
      return "acceptable";
    case Status::max_iter:
      return "max_iter";
    case Status::stopped:
      return "stopped";
    case Status::failed:
      return "failed";
    case Status::eval_error:
      return "eval_error";
    case Status::structure:
      return "structure";
  }
  return "unknown";
}

bool Solver::Impl::evaluate(Problem& p, const std::vector<double>& xv, bool new_x, double& f,
                            std::vector<double>& g) {
  if (!p.f(xv.data(), new_x, f) || !std::isfinite(f)) return false;
  f *= sf;
  if (!p.g(xv.data(), false, g.data())) return false;
  for (int r = 0; r < sz.m; ++r) {
    g[r] *= sg[r];
    if (!std::isfinite(g[r])) return false;
  }
  return true;
}

// ‖c‖₁ of the scaled rows: equality rows against their value, inequality rows against s.
double Solver::Impl::infeasibility(const std::vector<double>& g,
                                   const std::vector<double>& sv) const {
  double t = 0.0;
  for (const int r : eq) t += std::abs(g[r] - gu[r] * sg[r]);
  for (std::size_t k = 0; k < ineq.size(); ++k) t += std::abs(g[ineq[k]] - sv[k]);
  return t;
}

double Solver::Impl::barrier(double f, double mu, const std::vector<double>& xv,
                             const std::vector<double>& sv, std::vector<double>& logs) const {
  double b = f;
  for (std::size_t k = 0; k < bterm.size(); ++k) {
    const BoundTerm& bt = bterm[k];
    const double wv = bt.sign * (slack_or_x(bt.var, xv, sv) - bt.b);
    if (!(wv > 0.0)) return std::numeric_limits<double>::infinity();
    logs[k] = std::log(wv);
    b -= mu * logs[k];
  }
  return b;
}

double Solver::Impl::iterate_barrier(double mu) {
  if (!logw_valid) {
    const double b = barrier(fval, mu, x, s, logw);
    logw_valid = std::isfinite(b);
    return b;
  }
  double b = fval;
  for (const double l : logw) b -= mu * l;
  return b;
}

// x (or a row's value) inside its relaxed bounds by push, as Ipopt's bound_push and bound_frac.
double Solver::Impl::inside(double v, double lo, double hi, double push) {
  const double rl = relax(lo, -1), ru = relax(hi, 1);
  if (rl > -kInf && ru < kInf) {
    const double pl = std::min(push * std::max(1.0, std::abs(rl)), push * (ru - rl));
    const double pu = std::min(push * std::max(1.0, std::abs(ru)), push * (ru - rl));
    return std::clamp(v, rl + pl, ru - pu);
  }
  if (rl > -kInf) return std::max(v, rl + push * std::max(1.0, std::abs(rl)));
  if (ru < kInf) return std::min(v, ru - push * std::max(1.0, std::abs(ru)));
  return v;
}

// Ipopt's gradient-based scaling at the start: the objective's and each row's largest
// derivative at most kMaxGradient.
bool Solver::Impl::scale(Problem& p) {
  if (!p.grad_f(x.data(), true, grad.data()) || !p.jacobian(x.data(), false, jval.data()))
    return false;
  start_derivatives = true;
  sf = std::min(1.0, kMaxGradient / std::max(inf_norm(grad), 1e-300));
  std::fill(sg.begin(), sg.end(), 0.0);
  for (int e = 0; e < sz.nnz_jac; ++e) sg[jr[e]] = std::max(sg[jr[e]], std::abs(jval[e]));
  for (double& v : sg) v = v > 0.0 ? std::min(1.0, kMaxGradient / v) : 1.0;
  for (BoundTerm& bt : bterm)  // the slacks' bounds in scaled units
    if (bt.var >= sz.n) bt.b *= sg[ineq[bt.var - sz.n]];
  return true;
}

// The starting point: x and the slacks inside their bounds, the multipliers the caller's
// (warm) or 0, the bound duals the caller's (warm, at least the push) or 1.
bool Solver::Impl::start(Problem& p, const Options& o, const Point& pt) {
  const int n = sz.n, m = sz.m;
  const std::size_t nb = bterm.size();
  const double push = o.warm ? o.warm_bound_push : o.bound_push;
  for (int i = 0; i < n; ++i) x[i] = inside(pt.x[i], xl[i], xu[i], push);
  if (!scale(p) || !evaluate(p, x, false, fval, gval)) return false;
  for (std::size_t k = 0; k < ineq.size(); ++k) {
    const int r = ineq[k];
    s[k] = inside(gval[r] / sg[r], gl[r], gu[r], push) * sg[r];
  }
  for (int r = 0; r < m; ++r) lam[r] = o.warm ? pt.lambda[r] * sf / sg[r] : 0.0;
  zb.assign(nb, 1.0);
  wb.resize(nb), dwb.resize(nb), dzb.resize(nb), target.resize(nb), wb_trial.resize(nb);
  logw.resize(nb), logw_trial.resize(nb);
  logw_valid = false;
  dwb_aff.resize(nb), dzb_aff.resize(nb);
  cen_w.resize(nb), cen_z.resize(nb);
  distances(x, s, wb);
  for (std::size_t k = 0; k < nb && o.warm; ++k) {
    const BoundTerm& bt = bterm[k];
    double z = 0.0;
    if (bt.var < n)
      z = (bt.sign > 0 ? pt.z_l[bt.var] : pt.z_u[bt.var]) * sf;
    else  // λ_I = v_u − v_l
      z = std::max(0.0, -bt.sign * lam[ineq[bt.var - n]]);
    zb[k] = std::max(z, o.warm_bound_push);
  }
  return true;
}

// The derivatives at the iterate (its values are the line search's), scaled.
bool Solver::Impl::derivatives(Problem& p) {
  const bool have = std::exchange(start_derivatives, false);  // the start's, taken by scale
  if (!have &&
      (!p.grad_f(x.data(), false, grad.data()) || !p.jacobian(x.data(), false, jval.data())))
    return false;
  for (double& g : grad) g *= sf;
  for (int e = 0; e < sz.nnz_jac; ++e) jval[e] *= sg[jr[e]];
  distances(x, s, wb);
  return true;
}

// Ipopt's scaled error E_0 at the iterate: dual infeasibility, constraint violation and
// complementarity; also the mean complementarity.
double Solver::Impl::kkt_error(double& mean_compl) {
  const int n = sz.n, m = sz.m;
  const std::size_t nb = bterm.size();
  std::vector<double>& rd = dx;  // scratch until the step
  std::vector<double>& rsd = ds;
  for (int i = 0; i < n; ++i) rd[i] = grad[i];
  for (int e = 0; e < sz.nnz_jac; ++e) rd[jc[e]] += jval[e] * lam[jr[e]];
  for (std::size_t k = 0; k < ineq.size(); ++k) rsd[k] = -lam[ineq[k]];
  double zsum = 0.0, compl_max = 0.0, compl_sum = 0.0;
  for (std::size_t k = 0; k < nb; ++k) {
    const BoundTerm& bt = bterm[k];
    (bt.var < n ? rd[bt.var] : rsd[bt.var - n]) -= bt.sign * zb[k];
    zsum += zb[k];
    compl_max = std::max(compl_max, wb[k] * zb[k]);
    compl_sum += wb[k] * zb[k];
  }
  double lsum = 0.0;
  for (const double l : lam) lsum += std::abs(l);
  const double count = std::max(1.0, static_cast<double>(nb));
  const double s_d = std::max(kSmax, (lsum + zsum) / std::max(1, m + n)) / kSmax;
  s_c = std::max(kSmax, zsum / count) / kSmax;
  residuals(gval, s, re, ri);
  err_viol = std::max(inf_norm(re), inf_norm(ri));
  dual2 = 0.0, primal2 = 0.0;
  if (oracle) {  // its quality function's residuals
    for (int i = 0; i < n; ++i) dual2 += rd[i] * rd[i];
    for (std::size_t k = 0; k < ineq.size(); ++k) dual2 += rsd[k] * rsd[k];
    for (const double v : re) primal2 += v * v;
    for (const double v : ri) primal2 += v * v;
  }
  err_dual = std::max(inf_norm(rd), inf_norm(rsd)) / s_d;
  mean_compl = nb > 0 ? compl_sum / count : 0.0;
  return std::max({err_dual, err_viol, compl_max / s_c});
}

// The error of the barrier problem for mu (Ipopt's E_μ): the complementarity against mu.
double Solver::Impl::barrier_error(double mu) const {
  double c = 0.0;
  for (std::size_t k = 0; k < bterm.size(); ++k) c = std::max(c, std::abs(wb[k] * zb[k] - mu));
  return std::max({err_dual, err_viol, c / s_c});
}

// Into the fixed mode, from the mean complementarity (Ipopt's adaptive_mu_monotone_init_factor).
void Solver::Impl::to_fixed(double mean_compl, double tol) {
  fixed = true;
  mu_fixed = std::max(kMonotoneInit * mean_compl, std::max(kMuMin, tol / 10.0));
  filter.clear();
}

// Before an iteration: free mode goes on while the error falls below one of the last
// kProgressRefs free iterations' (Ipopt's kkt-error globalization); fixed mode lowers μ while
// its barrier problem is solved (Ipopt's monotone rule, several times an iteration at most).
void Solver::Impl::update_mu(double err, double mean_compl, double tol) {
  if (!fixed) {
    bool progress = nrefs < kProgressRefs;
    for (int r = 0; r < nrefs && !progress; ++r) progress = err <= kProgressFactor * refs[r];
    // Ten steps in a row under 2% make progress too slow to wait for, however steady.
    progress = progress && free_slow_steps < kSlowSteps;
    if (progress) {
      if (nrefs < kProgressRefs) ++nrefs;
      for (int r = nrefs - 1; r > 0; --r) refs[r] = refs[r - 1];
      refs[0] = err;
      return;
    }
    to_fixed(mean_compl, tol);
  }
  const double floor = std::max(kMuMin, tol / 10.0);
  while (mu_fixed > floor && barrier_error(mu_fixed) <= kKappaEps * mu_fixed) {
    mu_fixed = std::max(floor, std::min(kKappaMu * mu_fixed, std::pow(mu_fixed, kThetaMu)));
    filter.clear();
  }
}

// Whether (theta, bar) is acceptable to the filter's remembered pairs.
bool Solver::Impl::in_filter(double theta, double bar) const {
  for (const auto& [t, b] : filter)
    if (theta > t && bar > b) return false;
  return true;
}

// The Lagrangian's Hessian at the iterate, and the slacks' Σ.
bool Solver::Impl::curvature(Problem& p) {
  // Unscaled row multipliers for the callback: λ_r s_r (σ carries s_f).
  for (int r = 0; r < sz.m; ++r) g_trial[r] = lam[r] * sg[r];
  if (!p.hessian(x.data(), false, sf, g_trial.data(), hval.data())) return false;
  std::fill(sigma_s.begin(), sigma_s.end(), 0.0);
  for (std::size_t k = 0; k < bterm.size(); ++k)
    if (bterm[k].var >= sz.n) sigma_s[bterm[k].var - sz.n] += zb[k] / wb[k];
  return true;
}

// Ipopt's quality function (2-norm-squared, no centrality term) at σ: the fraction to the
// boundary of each step, the dual and primal residuals scaled by it (a linear model) and the
// complementarity at the point reached, each per entry.
double Solver::Impl::quality(double sigma, double tau) const {
  const std::size_t nb = bterm.size();
  double ap = 1.0, ad = 1.0;
  for (std::size_t k = 0; k < nb; ++k) {
    const double dw = dwb_aff[k] + sigma * cen_w[k], dz = dzb_aff[k] + sigma * cen_z[k];
    if (dw < 0.0) ap = std::min(ap, -tau * wb[k] / dw);
    if (dz < 0.0) ad = std::min(ad, -tau * zb[k] / dz);
  }
  double c = 0.0;
  for (std::size_t k = 0; k < nb; ++k) {
    const double v = (wb[k] + ap * (dwb_aff[k] + sigma * cen_w[k])) *
                     (zb[k] + ad * (dzb_aff[k] + sigma * cen_z[k]));
    c += v * v;
  }
  const double n_dual = static_cast<double>(sz.n) + static_cast<double>(ineq.size());
  return (1.0 - ad) * (1.0 - ad) * dual2 / n_dual +
         (1.0 - ap) * (1.0 - ap) * primal2 / std::max(1.0, static_cast<double>(sz.m)) +
         c / std::max(1.0, static_cast<double>(nb));
}

// Ipopt's golden-section search for σ in [lo, up], q_lo and q_up the ends' qualities where
// known (−1: not evaluated).
double Solver::Impl::section(double lo, double up, double q_lo, double q_up, double tau) const {
  const double lo_in = lo, up_in = up;
  const double g = (3.0 - std::sqrt(5.0)) / 2.0;
  double m1 = lo + g * (up - lo), m2 = lo + (1.0 - g) * (up - lo);
  double q_m1 = quality(m1, tau), q_m2 = quality(m2, tau);
  for (int it = 0; up - lo >= kSigmaTol * up && it < kSectionSteps; ++it) {
    if (q_m1 > q_m2) {
      lo = m1, q_lo = q_m1, m1 = m2, q_m1 = q_m2;
      m2 = lo + (1.0 - g) * (up - lo);
      q_m2 = quality(m2, tau);
    } else {
      up = m2, q_up = q_m2, m2 = m1, q_m2 = q_m1;
      m1 = lo + g * (up - lo);
      q_m1 = quality(m1, tau);
    }
  }
  double q = std::min(q_m1, q_m2);
  double sigma = q_m1 < q_m2 ? m1 : m2;
  // An end the search never left may be the minimum (Ipopt looks there too).
  if (up == up_in) {
    const double q_end = q_up < 0.0 ? quality(up, tau) : q_up;
    if (q_end < q) sigma = up, q = q_end;
  } else if (lo == lo_in) {
    const double q_end = q_lo < 0.0 ? quality(lo, tau) : q_lo;
    if (q_end < q) sigma = lo;
  }
  return sigma;
}

// σ for the mean complementarity: searched above 1 where the quality falls beyond 1, else
// below it, within [sigma_min, sigma_max] and under mu_max.
double Solver::Impl::centering(double mean_compl) const {
  const double tau = std::max(0.99, 1.0 - mean_compl);
  const double q1 = quality(1.0, tau);
  const double s1m = 1.0 - kSigmaTol;
  const double q1m = quality(s1m, tau);
  if (q1m > q1) {
    const double up = std::min(kSigmaMax, mu_max / mean_compl);
    return 1.0 >= up ? up : section(1.0, up, q1, -1.0, tau);
  }
  const double lo = std::max(kSigmaMin, kMuMin / mean_compl);
  const double up = std::min(std::max(lo, s1m), mu_max / mean_compl);
  return lo >= up ? lo : section(lo, up, -1.0, q1m, tau);
}

// Mehrotra's σ = (μ_aff / μ)³ from the affine step in dwb, dzb: the barrier target before the
// warm start's cap.
double Solver::Impl::mehrotra_target(double mu) const {
  const std::size_t nb = bterm.size();
  const double ap = to_boundary(wb, dwb, 1.0);
  const double ad = to_boundary(zb, dzb, 1.0);
  double mu_aff = 0.0;
  for (std::size_t k = 0; k < nb; ++k) mu_aff += (wb[k] + ap * dwb[k]) * (zb[k] + ad * dzb[k]);
  mu_aff = nb > 0 ? mu_aff / static_cast<double>(nb) : 0.0;
  const double sigma = mu > 0.0 ? std::clamp(std::pow(mu_aff / mu, 3.0), 0.0, 1.0) : 0.0;
  // At most a tenfold decrease a step, superlinear near the end (Ipopt's monotone rule): far
  // from the solution the affine step's prediction is a linear model's, and a barrier dropped
  // at once leaves the iterates at the boundary.
  return std::max({sigma * mu, std::min(0.1 * mu, std::pow(mu, 1.5)), kMuMin});
}

// Ipopt's quality-function oracle from the affine step in dwb, dzb: the centering step (the
// step for the mean complementarity, less the affine one), then σ by Ipopt's golden-section
// search on the quality function, below 1 or above it as its slope at 1 says. Leaves the
// affine step in dwb, dzb.
double Solver::Impl::oracle_target(double mean_compl) {
  const std::size_t nb = bterm.size();
  dwb_aff = dwb, dzb_aff = dzb;
  std::fill(target.begin(), target.end(), mean_compl);
  step(target, re, ri);
  for (std::size_t k = 0; k < nb; ++k) {
    cen_w[k] = dwb[k] - dwb_aff[k];
    cen_z[k] = dzb[k] - dzb_aff[k];
  }
  dwb = dwb_aff, dzb = dzb_aff;
  if (mu_max <= 0.0) mu_max = kMuMaxFactor * mean_compl;
  const double sigma = mean_compl > 0.0 ? centering(mean_compl) : 1.0;
  return std::max(sigma * mean_compl, kMuMin);
}

// Mehrotra's predictor: the affine step (μ = 0), left in dwb, dzb for the corrector, and the
// barrier parameter for the step, by Mehrotra's rule or, in a rescue start, Ipopt's oracle.
// From a warm start, the first target at most mu_init: a warm point's mean complementarity is
// that of the pairs whose activity changed, and a target that large over a distance pushed to
// 1e-9 is a step of millions.
double Solver::Impl::predict(double mean_compl, double& mu_cap) {
  std::fill(target.begin(), target.end(), 0.0);
  step(target, re, ri);
  const double mu_t =
      std::min(oracle ? oracle_target(mean_compl) : mehrotra_target(mean_compl), mu_cap);
  mu_cap = std::numeric_limits<double>::infinity();
  return mu_t;
}

// The merit function's slope along the step, without its penalty term.
double Solver::Impl::slope(double mu_t) const {
  double d = 0.0;
  for (int i = 0; i < sz.n; ++i) d += grad[i] * dx[i];
  for (std::size_t k = 0; k < bterm.size(); ++k) d -= mu_t * dwb[k] / wb[k];
  return d;
}

// The corrector for mu_t, or the plain Newton step where the correction makes it no descent
// direction of the merit (the plain step is one, the inertia being right). Sets the merit's
// penalty nu and returns the slope.
double Solver::Impl::correct(double mu_t, double theta0, double& nu) {
  const std::size_t nb = bterm.size();
  dwb_aff = dwb;
  dzb_aff = dzb;
  for (std::size_t k = 0; k < nb; ++k) target[k] = mu_t - dwb_aff[k] * dzb_aff[k];
  step(target, re, ri);
  double lmax = 0.0;
  for (int r = 0; r < sz.m; ++r) lmax = std::max(lmax, std::abs(lam[r] + dlam[r]));
  // Above the multipliers of the step, this iteration's: a penalty kept from an iteration with
  // a wild dual step would make every later step look like an increase.
  nu = 1.1 * lmax + 1.0;
  double dphi = slope(mu_t) - nu * theta0;
  if (dphi >= 0.0) {
    std::fill(target.begin(), target.end(), mu_t);
    step(target, re, ri);
    dphi = slope(mu_t) - nu * theta0;
  }
  return dphi;
}

// The merit at x + a dx, s + a ds (into the trial vectors); infinite where not evaluated.
double Solver::Impl::trial(Problem& p, double a, double mu_t, double nu, double& f_trial) {
  for (int i = 0; i < sz.n; ++i) x_trial[i] = x[i] + a * dx[i];
  for (std::size_t k = 0; k < ineq.size(); ++k) s_trial[k] = s[k] + a * ds[k];
  if (!evaluate(p, x_trial, true, f_trial, g_trial)) return std::numeric_limits<double>::infinity();
  trial_theta = infeasibility(g_trial, s_trial);
  trial_barrier = barrier(f_trial, mu_t, x_trial, s_trial, logw_trial);
  const double phi = trial_barrier + nu * trial_theta;
  return std::isfinite(phi) ? phi : std::numeric_limits<double>::infinity();
}

// Whether the trial point at alpha (merit phi) is taken. Free mode: enough decrease of the
// merit, or the filter conditions against the iterate; fixed mode: the filter conditions and
// the filter's memory.
bool Solver::Impl::acceptable(const Search& ls, double alpha, double phi) {
  f_type = false;
  if (!fixed && phi <= ls.phi0 + kArmijo * alpha * ls.dphi) return true;
  return progress(ls, alpha) && (!fixed || in_filter(trial_theta, trial_barrier));
}

// Ipopt's second-order correction, against the Maratos effect (a full step that the rows'
// curvature makes look worse): the step again for the rows' values at the trial point, through
// the same factorization. Keeps it (true) if its point is acceptable.
bool Solver::Impl::second_order(Problem& p, const Search& ls, double& alpha, double& f_trial) {
  residuals(g_trial, s_trial, re_soc, ri_soc);
  for (std::size_t k = 0; k < re.size(); ++k) re_soc[k] += alpha * re[k];
  for (std::size_t k = 0; k < ri.size(); ++k) ri_soc[k] += alpha * ri[k];
  dx_keep = dx, ds_keep = ds, dlam_keep = dlam, dwb_keep = dwb, dzb_keep = dzb;
  step(target, re_soc, ri_soc);
  const double a_soc = to_boundary(wb, dwb, ls.tau);
  if (acceptable(ls, alpha, trial(p, a_soc, ls.mu_t, ls.nu, f_trial))) {
    alpha = a_soc;
    return true;
  }
  dx.swap(dx_keep), ds.swap(ds_keep), dlam.swap(dlam_keep), dwb.swap(dwb_keep), dzb.swap(dzb_keep);
  return false;
}

// Backtracking from the largest step to the boundary until the trial point is acceptable.
// The step length taken, or 0.
double Solver::Impl::line_search(Problem& p, const Search& ls, double& f_trial, int& backtracks) {
  double alpha = to_boundary(wb, dwb, ls.tau);
  for (int bt = 0; bt <= kMaxBacktracks; ++bt) {
    if (acceptable(ls, alpha, trial(p, alpha, ls.mu_t, ls.nu, f_trial))) return alpha;
    if (bt == 0 && infeasibility(g_trial, s_trial) > 0.0 && second_order(p, ls, alpha, f_trial))
      return alpha;
    ++backtracks;
    alpha *= 0.5;
  }
  return 0.0;
}

// Ipopt's filter conditions against the iterate: where the step is downhill enough for the
// infeasibility (its switching condition) and the iterate nearly feasible, Armijo on the
// barrier function (an f-type step); elsewhere enough progress in either the infeasibility or
// the barrier function.
bool Solver::Impl::progress(const Search& ls, double alpha) {
  if (!std::isfinite(trial_barrier) || trial_theta > theta_max) return false;
  if (ls.theta0 <= theta_min && ls.dbar < 0.0 &&
      alpha * std::pow(-ls.dbar, kSPhi) > std::pow(ls.theta0, kSTheta)) {
    f_type = true;
    return trial_barrier <= ls.bar0 + kArmijo * alpha * ls.dbar;
  }
  return trial_theta <= (1.0 - kGammaTheta) * ls.theta0 ||
         trial_barrier <= ls.bar0 - kGammaPhi * ls.theta0;
}

// The trial point as the iterate; the multipliers by alpha, the bound duals by their own step
// to the boundary, kept within a factor kappa_sigma of mu_t / w (Ipopt's safeguard).
void Solver::Impl::accept(double alpha, double f_trial, double tau, double mu_t) {
  x.swap(x_trial);
  s.swap(s_trial);
  logw.swap(logw_trial);  // the accepted point is the last trial point
  logw_valid = true;
  gval.swap(g_trial);
  fval = f_trial;
  for (int r = 0; r < sz.m; ++r) lam[r] += alpha * dlam[r];
  distances(x, s, wb_trial);
  const double a_dual = to_boundary(zb, dzb, tau);
  for (std::size_t k = 0; k < bterm.size(); ++k)
    zb[k] = std::clamp(zb[k] + a_dual * dzb[k], mu_t / (kKappaSigma * wb_trial[k]),
                       kKappaSigma * mu_t / wb_trial[k]);
}

// One iteration from the iterate whose derivatives are taken: nullopt to go on.
std::optional<Status> Solver::Impl::iterate(Problem& p, double mu, double& mu_cap, Result& res) {
  if (!curvature(p)) return Status::eval_error;
  double delta_w = 0.0;
  if (!factor(std::max(fixed ? mu_fixed : mu, kMuMin), delta_w, res.regularizations))
    return Status::failed;
  Search ls;
  const double theta0 = infeasibility(gval, s);
  if (fixed) {
    ls.mu_t = mu_fixed;
    std::fill(target.begin(), target.end(), mu_fixed);
    step(target, re, ri);
  } else {
    ls.mu_t = predict(mu, mu_cap);
    ls.dphi = std::min(correct(ls.mu_t, theta0, ls.nu), 0.0);
  }
  ls.tau = std::max(0.99, 1.0 - ls.mu_t);
  ls.bar0 = iterate_barrier(ls.mu_t);
  ls.phi0 = ls.bar0 + ls.nu * theta0;
  ls.theta0 = theta0;
  ls.dbar = slope(ls.mu_t);
  double f_trial = 0.0;
  const double alpha = line_search(p, ls, f_trial, res.backtracks);
  if (alpha == 0.0) {
    (void)evaluate(p, x, true, fval, gval);  // back to the iterate's own values
    if (fixed) return Status::failed;
    to_fixed(mu, 0.0);  // the free step found no point: the same iterate, μ held
    return std::nullopt;
  }
  if (fixed && !f_type)
    filter.emplace_back((1.0 - kGammaTheta) * theta0, ls.bar0 - kGammaPhi * theta0);
  accept(alpha, f_trial, ls.tau, ls.mu_t);
  // Short steps one after another in the fixed mode: the iterates crawl along a boundary. From
  // a warm start that is a jam a cold start avoids (see solve): five under 1%, or (a slower
  // crawl, as Ipopt's watchdog counts shortened steps) ten under 2%.
  short_steps = fixed && alpha < kShortStep ? short_steps + 1 : 0;
  slow_steps = fixed && alpha < kSlowStep ? slow_steps + 1 : 0;
  free_slow_steps = !fixed && alpha < kSlowStep ? free_slow_steps + 1 : 0;
  if (crawl_stops && (short_steps >= kShortSteps || slow_steps >= kSlowSteps))
    return Status::failed;
  return std::nullopt;
}

// The point reached, unscaled, in Ipopt's layout.
void Solver::Impl::finish(Point& pt, Result& res) const {
  const int n = sz.n;
  std::copy(x.begin(), x.end(), pt.x.begin());
  std::fill(pt.z_l.begin(), pt.z_l.end(), 0.0);
  std::fill(pt.z_u.begin(), pt.z_u.end(), 0.0);
  for (std::size_t k = 0; k < bterm.size(); ++k) {
    const BoundTerm& bt = bterm[k];
    if (bt.var < n) (bt.sign > 0 ? pt.z_l : pt.z_u)[bt.var] = zb[k] / sf;
  }
  for (int r = 0; r < sz.m; ++r) pt.lambda[r] = lam[r] * sg[r] / sf;
  res.objective = fval / sf;
}

// From the start given by o and pt, iterations from `first` on.
Status Solver::Impl::run(Problem& p, const Options& o, const Point& pt, int first, Result& res) {
  delta_w_last = 0.0;  // a solve depends on its inputs alone (a restored session's too)
  fixed = false;
  nrefs = 0;
  short_steps = 0;
  slow_steps = 0;
  free_slow_steps = 0;
  acceptable_run = 0;
  filter.clear();
  mu_max = 0.0;
  if (!start(p, o, pt)) return Status::eval_error;
  const double theta_start = std::max(1.0, infeasibility(gval, s));
  theta_max = 1e4 * theta_start;
  theta_min = 1e-4 * theta_start;
  double mu_cap = o.warm ? o.mu_init : std::numeric_limits<double>::infinity();
  for (int iter = first;; ++iter) {
    res.iterations = iter;
    double mu = 0.0;
    if (!p.between_iterations()) return Status::stopped;
    if (!derivatives(p)) return Status::eval_error;
    if ((res.kkt_error = kkt_error(mu)) <= o.tol) return Status::solved;
    acceptable_run = res.kkt_error <= o.acceptable_tol ? acceptable_run + 1 : 0;
    if (acceptable_run >= o.acceptable_iter) return Status::acceptable;
    if (iter >= o.max_iter) return Status::max_iter;
    update_mu(res.kkt_error, mu, o.tol);
    if (const std::optional<Status> end = iterate(p, mu, mu_cap, res)) return *end;
  }
}

Result Solver::solve(Problem& p, const Options& o, Point& pt) {
  Impl& im = *impl_;
  Result res;
  if (!im.analyse(p)) {
    res.status = Status::structure;
    return res;
  }
  pt.x.resize(im.sz.n), pt.z_l.resize(im.sz.n), pt.z_u.resize(im.sz.n);
  pt.lambda.resize(im.sz.m);
  // Each start but the last gives up where it crawls, for the next one.
  im.oracle = false;
  im.crawl_stops = true;
  res.status = im.run(p, o, pt, 0, res);
  // A warm start can leave the iterates jammed against bounds whose activity the new data
  // changes (no step makes progress): start again from the caller's x as a cold start does,
  // within what is left of the budget, centred by Ipopt's quality-function oracle, which can
  // raise μ above the mean complementarity to re-centre jammed iterates; where that fails too,
  // with Mehrotra's centering once more (a cold solve has had that start: the oracle's only).
  Options cold = o;
  cold.warm = false;
  const int starts = o.warm ? 2 : 1;
  for (int again = 0; again < starts && res.status == Status::failed && res.iterations < o.max_iter;
       ++again) {
    im.oracle = again == 0;
    im.crawl_stops = again < starts - 1;
    im.classify();  // the barrier terms unscaled again
    res.status = im.run(p, cold, pt, res.iterations + 1, res);
    ++res.restarts;
  }
  if (res.status != Status::eval_error || res.iterations > 0) im.finish(pt, res);
  return res;
}

}  // namespace tubeguard::ipm
