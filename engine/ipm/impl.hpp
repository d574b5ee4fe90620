// The stage-wise method's state and phases, private to engine/ipm: the structure and the KKT
// system (kkt_system.cpp), the iterations (ipm.cpp).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <utility>
#include <vector>

#include "engine/ipm/ipm.hpp"
#include "engine/ipm/ldl_plan.hpp"
#include "engine/kkt/ldl.hpp"

namespace tubeguard::ipm {

// Ipopt's values where it has one, so that the two methods mean the same by them.

inline constexpr double kMaxGradient = 100.0;  // Ipopt's nlp_scaling_max_gradient
inline constexpr double kBoundRelax = 1e-8;    // Ipopt's bound_relax_factor
inline constexpr double kPivtol = 1e-8;        // Ipopt's ma27_pivtol
inline constexpr double kSmax = 100.0;         // Ipopt's s_max, for the scaled error
inline constexpr double kMuMin = 1e-11;        // Ipopt's mu_min
inline constexpr double kKappaSigma = 1e10;    // Ipopt's kappa_sigma
inline constexpr double kArmijo = 1e-4;
inline constexpr int kMaxBacktracks = 30;
inline constexpr int kMaxRegularizations = 40;
inline constexpr int kRefinements = 5;
inline constexpr double kMinSigma = 1e-20;  // an inequality row without bounds
// The barrier parameter's update, Ipopt's values (adaptive_mu_*, barrier_tol_factor,
// mu_linear_decrease_factor, mu_superlinear_decrease_power) and its filter's (gamma_theta,
// gamma_phi, s_phi, s_theta, delta).
inline constexpr int kProgressRefs = 4;
inline constexpr double kProgressFactor = 0.9999;
inline constexpr double kMonotoneInit = 0.8;
inline constexpr double kKappaEps = 10.0;
inline constexpr double kKappaMu = 0.2;
inline constexpr double kThetaMu = 1.5;
inline constexpr double kGammaTheta = 1e-5;
inline constexpr double kGammaPhi = 1e-8;
inline constexpr double kSPhi = 2.3;
inline constexpr double kSTheta = 1.1;
inline constexpr double kShortStep = 1e-2;
inline constexpr int kShortSteps = 5;
inline constexpr double kSlowStep = 2e-2;
inline constexpr int kSlowSteps = 10;
// Ipopt's quality-function oracle (the rescue start's): sigma_min, sigma_max, mu_max_fact,
// quality_function_section_sigma_tol and quality_function_max_section_steps.
inline constexpr double kSigmaMin = 1e-6;
inline constexpr double kSigmaMax = 100.0;
inline constexpr double kMuMaxFactor = 1e3;
inline constexpr double kSigmaTol = 1e-2;
inline constexpr int kSectionSteps = 8;

inline double relax(double b, int sign) {
  if (std::abs(b) >= kInf) return b;
  return b + sign * kBoundRelax * std::max(1.0, std::abs(b));
}

// The largest step in (0, 1] that keeps w + a dw >= (1 - tau) w for every entry.
inline double to_boundary(const std::vector<double>& w, const std::vector<double>& dw, double tau) {
  double a = 1.0;
  for (std::size_t i = 0; i < w.size(); ++i)
    if (dw[i] < 0.0) a = std::min(a, -tau * w[i] / dw[i]);
  return a;
}

inline double inf_norm(const std::vector<double>& v) {
  double m = 0.0;
  for (const double e : v) m = std::max(m, std::abs(e));
  return m;
}

// A finite bound of a variable or of an inequality row's slack: one barrier term. `var` is the
// variable (< n) or n + the slack's index; lower bounds have sign +1 (w = v - b), upper -1
// (w = b - v).
struct BoundTerm {
  int var;
  int sign;
  double b;
};

struct Solver::Impl {
  // The structure, and what it was analysed for.
  Sizes sz;
  std::vector<int> jr, jc, hr, hc, var_stage, row_stage;
  bool analysed = false;
  bool stages_join = true;
  std::vector<double> xl, xu, gl, gu;
  std::vector<int> eq, ineq;      // rows
  std::vector<int> slack_of_row;  // ineq index, or -1
  std::vector<BoundTerm> bterm;   // every finite bound
  std::vector<int> lone_bound;    // the bound terms of slacks that have only one
  // The KKT matrix: its unknowns' positions, its upper triangle by columns, where each
  // contribution goes.
  int dim = 0;
  std::vector<int> pos_var, pos_row;
  std::vector<int> cp, ci;
  std::vector<double> cx;
  std::vector<int> hslot, jslot, dslot_var, dslot_row;
  // The Hessian's and the Jacobian's entries that come first to their place in cx, the others,
  // and the places that neither reaches.
  std::vector<int> h_first, h_rest, j_first, j_rest, untouched;
  // The factorization's workspace.
  std::vector<int> parent, lnz, iwork, lp, rowptr, rowpat, li, upos;
  std::vector<double> lx, d, delta, w, cinv, ywork;
  kkt::Symbolic sym;
  kkt::Factors fac;
  LdlPlan plan;

  // The iterate (scaled problem): x, slacks s, multipliers, bound duals (one per bound term).
  std::vector<double> x, s, lam, zb;
  double sf = 1.0;         // objective scale
  std::vector<double> sg;  // row scales
  std::vector<double> grad, gval, jval, hval;
  double fval = 0.0;
  bool start_derivatives = false;  // grad and jval hold the start's, unscaled
  // Steps and scratch.
  std::vector<double> dx, ds, dlam, dzb, rhs, sigma_s, wb, dwb, x_trial, s_trial, g_trial;
  std::vector<double> dwb_aff, dzb_aff, target;
  std::vector<double> dx_keep, ds_keep, dlam_keep, dwb_keep, dzb_keep;
  double delta_w_last = 0.0;
  double trial_theta = 0.0, trial_barrier = 0.0;
  double theta_max = 0.0, theta_min = 0.0;  // Ipopt's, from the start's infeasibility

  // The barrier parameter: free (Mehrotra's, each iteration's own) while the error keeps
  // falling, else fixed (monotone, reduced once its barrier problem is solved to kKappaEps·μ)
  // with a filter that remembers the iterations since μ last changed.
  bool fixed = false;
  double mu_fixed = 0.0;
  double refs[kProgressRefs] = {};
  int nrefs = 0;
  int short_steps = 0, slow_steps = 0, free_slow_steps = 0;
  int acceptable_run = 0;                         // iterations in a row at acceptable_tol
  bool crawl_stops = true;                        // a crawl fails the start (a later one follows)
  std::vector<std::pair<double, double>> filter;  // (θ, barrier function)
  double err_dual = 0.0, err_viol = 0.0, s_c = 1.0;
  double barrier_error(double mu) const;
  void update_mu(double err, double mean_compl, double tol);
  void to_fixed(double mean_compl, double tol);
  bool in_filter(double theta, double bar) const;
  Status run(Problem& p, const Options& o, const Point& pt, int first, Result& res);

  bool analyse(Problem& p);
  bool same_structure(Problem& p);
  void classify();
  bool order_unknowns();
  void build_pattern();
  bool symbolic();
  void assemble(double delta_w, double delta_c);
  kkt::Factored factor_once(const kkt::Csc& csc);
  bool factor(double mu, double& delta_w, int& regularizations);
  // The residuals of the rows the step is to zero: equality rows (c_E) and g_I − s.
  std::vector<double> re, ri, re_soc, ri_soc;
  void residuals(const std::vector<double>& g, const std::vector<double>& sv,
                 std::vector<double>& e, std::vector<double>& i) const {
    for (std::size_t k = 0; k < eq.size(); ++k) e[k] = g[eq[k]] - gu[eq[k]] * sg[eq[k]];
    for (std::size_t k = 0; k < ineq.size(); ++k) i[k] = g[ineq[k]] - sv[k];
  }
  // What the steps of one iteration share: the residual's part without the bound terms over x
  // then s and Σ of the rows (prepare_steps), Σ of the bound terms (factor, which assembles it),
  // and each step's t/w.
  std::vector<double> rxs0, rxs, sigma_row, sigma_b, t_over_w;
  std::vector<int> bterm_x, bterm_s;        // the bound terms of variables, of slacks
  std::vector<int> ineq_entry, ineq_slack;  // Jacobian entries of inequality rows, their slack
  void prepare_steps();
  void step(const std::vector<double>& t, const std::vector<double>& e,
            const std::vector<double>& i);
  // rhs := K⁻¹ rhs, refined against K itself while that reduces the residual: the barrier's
  // Σ spans many orders of magnitude at a warm start, where one solve is not accurate.
  std::vector<double> b_keep, resid, corr;
  void solve_refined();
  void multiply(const std::vector<double>& v, std::vector<double>& out) const;
  double slack_or_x(int var, const std::vector<double>& xv, const std::vector<double>& sv) const {
    return var < sz.n ? xv[var] : sv[var - sz.n];
  }
  void distances(const std::vector<double>& xv, const std::vector<double>& sv,
                 std::vector<double>& out) const {
    for (std::size_t k = 0; k < bterm.size(); ++k)
      out[k] = bterm[k].sign * (slack_or_x(bterm[k].var, xv, sv) - bterm[k].b);
  }
  bool evaluate(Problem& p, const std::vector<double>& xv, bool new_x, double& f,
                std::vector<double>& g);
  // The phases of a solve.
  struct Search {
    double mu_t = 0.0, nu = 0.0, dphi = 0.0, tau = 0.0, phi0 = 0.0;
    double bar0 = 0.0, theta0 = 0.0, dbar = 0.0;
  };
  std::vector<double> wb_trial;
  static double inside(double v, double lo, double hi, double push);
  bool scale(Problem& p);
  bool start(Problem& p, const Options& o, const Point& pt);
  bool derivatives(Problem& p);
  double kkt_error(double& mean_compl);
  bool curvature(Problem& p);
  double predict(double mean_compl, double& mu_cap);
  // Ipopt's quality function of σ: the next iterate's error in a linear model, the step for
  // μ = σ·(the mean complementarity) being the affine step plus σ times the centering one.
  double quality(double sigma, double tau) const;
  double section(double lo, double up, double q_lo, double q_up, double tau) const;
  double centering(double mean_compl) const;
  double mehrotra_target(double mu) const;
  double oracle_target(double mean_compl);
  std::vector<double> cen_w, cen_z;   // the centering step's bound-term part (dwb_aff: the affine)
  double dual2 = 0.0, primal2 = 0.0;  // ‖dual residual‖², ‖rows' residual‖²
  double mu_max = 0.0;                // Ipopt's: mu_max_fact times the start's mean complementarity
  bool oracle = false;                // σ from the quality function, not Mehrotra's rule
  double slope(double mu_t) const;
  double correct(double mu_t, double theta0, double& nu);
  double trial(Problem& p, double a, double mu_t, double nu, double& f_trial);
  bool f_type = false;  // the last trial point was judged as an f-type step
  bool progress(const Search& ls, double alpha);
  bool acceptable(const Search& ls, double alpha, double phi);
  bool second_order(Problem& p, const Search& ls, double& alpha, double& f_trial);
  double line_search(Problem& p, const Search& ls, double& f_trial, int& backtracks);
  void accept(double alpha, double f_trial, double tau, double mu_t);
  std::optional<Status> iterate(Problem& p, double mu, double& mu_cap, Result& res);
  void finish(Point& pt, Result& res) const;
  double infeasibility(const std::vector<double>& g, const std::vector<double>& sv) const;
  // f − μ Σ log w over the bound terms at (xv, sv), each log kept in `logs`; the iterate's from
  // the logs of the trial point it was accepted as, where there is one (the same bytes).
  double barrier(double f, double mu, const std::vector<double>& xv, const std::vector<double>& sv,
                 std::vector<double>& logs) const;
  double iterate_barrier(double mu);
  std::vector<double> logw, logw_trial;
  bool logw_valid = false;  // logw holds the iterate's
};

}  // namespace tubeguard::ipm
