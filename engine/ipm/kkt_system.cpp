#include "engine/ipm/impl.hpp"

namespace tubeguard::ipm {

// Whether p's structure is the one analysed last; if not, it is taken as the new one.
bool Solver::Impl::same_structure(Problem& p) {
  const Sizes now = p.sizes();
  std::vector<int> njr(now.nnz_jac), njc(now.nnz_jac), nhr(now.nnz_hess), nhc(now.nnz_hess);
  std::vector<int> nvs(now.n), nrs(now.m);
  p.jacobian_structure(njr.data(), njc.data());
  p.hessian_structure(nhr.data(), nhc.data());
  p.stages(nvs.data(), nrs.data());
  xl.resize(now.n), xu.resize(now.n), gl.resize(now.m), gu.resize(now.m);
  p.bounds(xl.data(), xu.data(), gl.data(), gu.data());
  std::vector<int> neq;
  for (int r = 0; r < now.m; ++r)
    if (gl[r] == gu[r]) neq.push_back(r);
  const bool same = analysed && now.n == sz.n && now.m == sz.m && now.nnz_jac == sz.nnz_jac &&
                    now.nnz_hess == sz.nnz_hess && njr == jr && njc == jc && nhr == hr &&
                    nhc == hc && nvs == var_stage && nrs == row_stage && neq == eq;
  if (!same) {
    sz = now;
    jr = std::move(njr), jc = std::move(njc), hr = std::move(nhr), hc = std::move(nhc);
    var_stage = std::move(nvs), row_stage = std::move(nrs), eq = std::move(neq);
  }
  return same;
}

// The rows' kinds and the barrier terms, from the bounds (which may change between solves of
// one structure).
void Solver::Impl::classify() {
  const int n = sz.n, m = sz.m;
  ineq.clear();
  slack_of_row.assign(m, -1);
  for (int r = 0; r < m; ++r)
    if (gl[r] != gu[r]) {  // the complement of eq
      slack_of_row[r] = static_cast<int>(ineq.size());
      ineq.push_back(r);
    }
  bterm.clear();
  auto add_bounds = [&](int var, double lo, double hi) {
    if (lo > -kInf) bterm.push_back({var, 1, relax(lo, -1)});
    if (hi < kInf) bterm.push_back({var, -1, relax(hi, 1)});
  };
  for (int i = 0; i < n; ++i) add_bounds(i, xl[i], xu[i]);
  for (std::size_t k = 0; k < ineq.size(); ++k)
    add_bounds(n + static_cast<int>(k), gl[ineq[k]], gu[ineq[k]]);
  bterm_x.clear(), bterm_s.clear();
  for (std::size_t k = 0; k < bterm.size(); ++k)
    (bterm[k].var < n ? bterm_x : bterm_s).push_back(static_cast<int>(k));
  ineq_entry.clear(), ineq_slack.clear();
  for (int e = 0; e < sz.nnz_jac; ++e)
    if (slack_of_row[jr[e]] >= 0) {
      ineq_entry.push_back(e);
      ineq_slack.push_back(slack_of_row[jr[e]]);
    }
  rxs0.resize(n + ineq.size()), rxs.resize(n + ineq.size()), sigma_row.resize(ineq.size());
  sigma_b.resize(bterm.size()), t_over_w.resize(bterm.size());
  lone_bound.clear();
  for (std::size_t k = 0; k < bterm.size(); ++k) {
    const int var = bterm[k].var;
    if (var < n) continue;
    const bool lone =
        (k == 0 || bterm[k - 1].var != var) && (k + 1 == bterm.size() || bterm[k + 1].var != var);
    if (lone) lone_bound.push_back(static_cast<int>(k));
  }
}

// Stage by stage: a stage's variables, then its rows. Whether every entry joins stages at
// most one apart.
bool Solver::Impl::order_unknowns() {
  const int n = sz.n, m = sz.m;
  dim = n + m;
  std::vector<std::pair<long, int>> order;  // (key, unknown): variables < n, rows n + r
  order.reserve(dim);
  for (int i = 0; i < n; ++i) order.emplace_back(2L * var_stage[i] * (n + m + 1) + i, i);
  for (int r = 0; r < m; ++r) order.emplace_back((2L * row_stage[r] + 1) * (n + m + 1) + r, n + r);
  std::sort(order.begin(), order.end());
  pos_var.assign(n, 0);
  pos_row.assign(m, 0);
  for (int q = 0; q < dim; ++q) {
    const int u = order[q].second;
    (u < n ? pos_var[u] : pos_row[u - n]) = q;
  }
  bool join = true;
  auto joins = [](int a, int b) { return std::abs(a - b) <= 1; };
  for (int e = 0; e < sz.nnz_jac; ++e) join = join && joins(row_stage[jr[e]], var_stage[jc[e]]);
  for (int e = 0; e < sz.nnz_hess; ++e) join = join && joins(var_stage[hr[e]], var_stage[hc[e]]);
  return join;
}

namespace {

std::pair<int, int> upper(int a, int b) { return {std::max(a, b), std::min(a, b)}; }

}  // namespace

// The upper triangle's pattern by columns, and where every contribution goes in it.
void Solver::Impl::build_pattern() {
  const int n = sz.n, m = sz.m;
  std::vector<std::pair<int, int>> pattern;  // (column, row)
  pattern.reserve(static_cast<std::size_t>(dim) + hr.size() + jr.size());
  for (int q = 0; q < dim; ++q) pattern.emplace_back(q, q);
  for (int e = 0; e < sz.nnz_hess; ++e) pattern.push_back(upper(pos_var[hr[e]], pos_var[hc[e]]));
  for (int e = 0; e < sz.nnz_jac; ++e) pattern.push_back(upper(pos_row[jr[e]], pos_var[jc[e]]));
  std::sort(pattern.begin(), pattern.end());
  pattern.erase(std::unique(pattern.begin(), pattern.end()), pattern.end());
  cp.assign(dim + 1, 0);
  ci.resize(pattern.size());
  for (std::size_t k = 0; k < pattern.size(); ++k) {
    ++cp[pattern[k].first + 1];
    ci[k] = pattern[k].second;
  }
  for (int q = 0; q < dim; ++q) cp[q + 1] += cp[q];
  cx.assign(pattern.size(), 0.0);
  auto slot = [&](std::pair<int, int> key) {
    return static_cast<int>(std::lower_bound(pattern.begin(), pattern.end(), key) -
                            pattern.begin());
  };
  dslot_var.resize(n);
  for (int i = 0; i < n; ++i) dslot_var[i] = slot({pos_var[i], pos_var[i]});
  dslot_row.resize(m);
  for (int r = 0; r < m; ++r) dslot_row[r] = slot({pos_row[r], pos_row[r]});
  hslot.resize(sz.nnz_hess);
  for (int e = 0; e < sz.nnz_hess; ++e) hslot[e] = slot(upper(pos_var[hr[e]], pos_var[hc[e]]));
  jslot.resize(sz.nnz_jac);
  for (int e = 0; e < sz.nnz_jac; ++e) jslot[e] = slot(upper(pos_row[jr[e]], pos_var[jc[e]]));
  // Which contribution comes first to its entry, in the order assemble adds them.
  std::vector<char> touched(pattern.size(), 0);
  auto split = [&](const std::vector<int>& slots, std::vector<int>& first, std::vector<int>& rest) {
    first.clear(), rest.clear();
    for (std::size_t e = 0; e < slots.size(); ++e) {
      (touched[slots[e]] ? rest : first).push_back(static_cast<int>(e));
      touched[slots[e]] = 1;
    }
  };
  split(hslot, h_first, h_rest);
  split(jslot, j_first, j_rest);
  untouched.clear();
  for (std::size_t q = 0; q < pattern.size(); ++q)
    if (!touched[q]) untouched.push_back(static_cast<int>(q));
}

// The symbolic factorization and every workspace, once per structure.
bool Solver::Impl::symbolic() {
  const auto kp = static_cast<std::size_t>(kkt::kMaxPerturbed);
  const auto ud = static_cast<std::size_t>(dim);
  const kkt::Csc csc{dim, cp.data(), ci.data(), cx.data()};
  parent.resize(ud), lnz.resize(ud), iwork.resize(2 * ud);
  const auto nnz_l =
      static_cast<std::size_t>(kkt::etree(csc, parent.data(), lnz.data(), iwork.data()));
  lp.resize(ud + 1), rowptr.resize(ud + 1), rowpat.resize(nnz_l), li.resize(nnz_l);
  lx.resize(nnz_l), d.resize(ud), upos.resize(kp), delta.resize(kp), w.resize(kp * ud);
  cinv.resize(kp * kp), ywork.resize(ud);
  sym = {lp.data(), rowptr.data(), rowpat.data()};
  fac = {li.data(), lx.data(), d.data(), upos.data(), delta.data(), w.data(), cinv.data(), 0};
  if (!kkt::symbolic(csc, parent.data(), lnz.data(), sym, iwork.data())) return false;
  plan.build(csc, sym, fac);
  std::fill(ywork.begin(), ywork.end(), 0.0);
  const int n = sz.n, m = sz.m;
  const std::size_t ni = ineq.size();
  x.resize(n), s.resize(ni), lam.resize(m), grad.resize(n), gval.resize(m);
  jval.resize(sz.nnz_jac), hval.resize(sz.nnz_hess), sg.resize(m);
  dx.resize(n), ds.resize(ni), dlam.resize(m), rhs.resize(ud), sigma_s.resize(ni);
  x_trial.resize(n), s_trial.resize(ni), g_trial.resize(m);
  re.resize(eq.size()), ri.resize(ni), re_soc.resize(eq.size()), ri_soc.resize(ni);
  resid.resize(ud), corr.resize(ud);
  return true;
}

bool Solver::Impl::analyse(Problem& p) {
  const bool same = same_structure(p);
  classify();
  if (same) return stages_join;
  analysed = false;
  stages_join = order_unknowns();
  build_pattern();
  if (!symbolic()) return false;
  analysed = true;
  return stages_join;
}

// The KKT matrix at the current iterate, with the barrier's Σ (sigma_s for the slacks, the
// variables' from the bound terms) and the regularisation. An inequality row's diagonal is
// −1/Σ_s: near 0 where the row is active (it acts as an equality), large where it is not.
// Every entry is the sum of its contributions in one order (the Hessian's, the Jacobian's, then
// the diagonal's); the first is assigned rather than added to a cleared matrix, which differs
// at most in the sign of a zero, and no use of the matrix tells those apart.
void Solver::Impl::assemble(double delta_w, double delta_c) {
  for (const int q : untouched) cx[q] = 0.0;
  for (const int e : h_first) cx[hslot[e]] = hval[e];
  for (const int e : j_first) cx[jslot[e]] = jval[e];
  for (const int e : h_rest) cx[hslot[e]] += hval[e];
  for (const int e : j_rest) cx[jslot[e]] += jval[e];
  for (int i = 0; i < sz.n; ++i) cx[dslot_var[i]] += delta_w;
  for (const int k : bterm_x) cx[dslot_var[bterm[k].var]] += sigma_b[k];
  for (const int r : eq) cx[dslot_row[r]] -= delta_c;
  for (std::size_t k = 0; k < ineq.size(); ++k)
    cx[dslot_row[ineq[k]]] -= 1.0 / std::max(sigma_s[k], kMinSigma) + delta_c;
}

// The planned factorization, or kkt::factor where a pivot is to be replaced: the same factors
// either way. ywork is kept 0 between factorizations, as the plan needs it.
kkt::Factored Solver::Impl::factor_once(const kkt::Csc& csc) {
  kkt::Factored f;
  if (plan.factor(csc, sym, kPivtol, fac, ywork.data(), f.negative)) {
    f.rank = dim;
    return f;
  }
  f = kkt::factor(csc, sym, kPivtol, fac, iwork.data(), ywork.data());
  if (!f.ok) std::fill(ywork.begin(), ywork.end(), 0.0);
  return f;
}

// Factors with the inertia right (as many negative pivots as rows), regularising as
// Ipopt does. False if no regularisation gives it.
bool Solver::Impl::factor(double mu, double& delta_w, int& regularizations) {
  const kkt::Csc csc{dim, cp.data(), ci.data(), cx.data()};
  const int want = sz.m;
  double delta_c = 0.0;
  delta_w = 0.0;
  for (std::size_t k = 0; k < bterm.size(); ++k) sigma_b[k] = zb[k] / wb[k];
  for (int attempt = 0; attempt < kMaxRegularizations; ++attempt) {
    assemble(delta_w, delta_c);
    const kkt::Factored f = factor_once(csc);
    if (f.ok && f.negative == want) {
      if (delta_w > 0.0) delta_w_last = delta_w;
      prepare_steps();
      return true;
    }
    if (!f.ok && delta_c == 0.0) {
      delta_c = 1e-8 * std::pow(mu, 0.25);
      continue;
    }
    ++regularizations;
    if (delta_w == 0.0)
      delta_w = delta_w_last == 0.0 ? 1e-4 : std::max(1e-20, delta_w_last / 3.0);
    else
      delta_w *= delta_w_last == 0.0 ? 100.0 : 8.0;
    if (delta_w > 1e40) return false;
  }
  return false;
}

// K v by the upper triangle's columns. Each column's diagonal is its last entry, and out[c] is
// first written by column c, so every entry sums its terms in the order of the columns without
// a pass to clear out first.
void Solver::Impl::multiply(const std::vector<double>& v, std::vector<double>& out) const {
  for (int c = 0; c < dim; ++c) {
    const double vc = v[c];
    const int diag = cp[c + 1] - 1;
    double oc = 0.0;
    for (int q = cp[c]; q < diag; ++q) {
      const int r = ci[q];
      out[r] += cx[q] * vc;
      oc += cx[q] * v[r];
    }
    out[c] = oc + cx[diag] * vc;
  }
}

void Solver::Impl::solve_refined() {
  b_keep = rhs;
  kkt::solve(dim, sym, fac, rhs.data());
  double last = std::numeric_limits<double>::infinity();
  for (int pass = 0; pass < kRefinements; ++pass) {
    multiply(rhs, resid);
    double rn = 0.0, bn = 0.0;
    for (int i = 0; i < dim; ++i) {
      resid[i] = b_keep[i] - resid[i];
      rn = std::max(rn, std::abs(resid[i]));
      bn = std::max(bn, std::abs(b_keep[i]));
    }
    if (rn <= 1e-10 * std::max(1.0, bn) || rn >= 0.5 * last) break;
    last = rn;
    corr = resid;
    kkt::solve(dim, sym, fac, corr.data());
    for (int i = 0; i < dim; ++i) rhs[i] += corr[i];
  }
}

// What every step of an iteration shares, once its factorization stands: the dual residual
// without the bound terms (∇f + Jᵀλ over x, −λ_I over s) and the slacks' Σ as the rows'
// diagonal takes it. (Σ of each bound term, sigma_b, is the factorization's.)
void Solver::Impl::prepare_steps() {
  const int n = sz.n;
  for (int i = 0; i < n; ++i) rxs0[i] = grad[i];
  for (int e = 0; e < sz.nnz_jac; ++e) rxs0[jc[e]] += jval[e] * lam[jr[e]];
  for (std::size_t k = 0; k < ineq.size(); ++k) {
    rxs0[n + k] = -lam[ineq[k]];
    sigma_row[k] = std::max(sigma_s[k], kMinSigma);
  }
}

// The Newton step for the complementarity targets t (one per bound term) and the rows'
// residuals: dx, ds, dlam, dwb, dzb, from the factorization.
void Solver::Impl::step(const std::vector<double>& t, const std::vector<double>& e_res,
                        const std::vector<double>& ri) {
  const int n = sz.n;
  const std::size_t ni = ineq.size(), nb = bterm.size();
  // The barrier gradient in x and in s (r̃_x, r̃_s), one vector.
  std::copy(rxs0.begin(), rxs0.end(), rxs.begin());
  // (−sign·t)/w is −sign·(t/w) to the bit: the quotient is kept for Δz below.
  for (std::size_t k = 0; k < nb; ++k) {
    t_over_w[k] = t[k] / wb[k];
    rxs[bterm[k].var] += -bterm[k].sign * t_over_w[k];
  }
  // Rows: J_E Δx = −r_E; J_I Δx − Σ_s⁻¹ Δλ_I = −r_I − Σ_s⁻¹ r̃_s.
  for (int i = 0; i < n; ++i) rhs[pos_var[i]] = -rxs[i];
  for (std::size_t k = 0; k < eq.size(); ++k) rhs[pos_row[eq[k]]] = -e_res[k];
  for (std::size_t k = 0; k < ni; ++k) rhs[pos_row[ineq[k]]] = -ri[k] - rxs[n + k] / sigma_row[k];
  solve_refined();
  for (int i = 0; i < n; ++i) dx[i] = rhs[pos_var[i]];
  for (int r = 0; r < sz.m; ++r) dlam[r] = rhs[pos_row[r]];
  // Δs = J_I Δx + r_I, exact whatever Σ_s.
  for (std::size_t k = 0; k < ni; ++k) ds[k] = ri[k];
  for (std::size_t q = 0; q < ineq_entry.size(); ++q)
    ds[ineq_slack[q]] += jval[ineq_entry[q]] * dx[jc[ineq_entry[q]]];
  for (const int k : bterm_x) dwb[k] = bterm[k].sign * dx[bterm[k].var];
  for (const int k : bterm_s) dwb[k] = bterm[k].sign * ds[bterm[k].var - n];
  for (std::size_t k = 0; k < nb; ++k) dzb[k] = t_over_w[k] - zb[k] - sigma_b[k] * dwb[k];
  // A slack with one bound: its multiplier from the slack's dual row, −λ − sign·z = 0, which
  // the formula above meets only to Σ_s times the rounding of Δs (Σ_s reaches 1e10 at an
  // active soft bound, and the error floors the dual infeasibility near 1e-6). The
  // complementarity row takes that rounding instead, unscaled by Σ_s.
  for (const int k : lone_bound) {
    const int r = ineq[bterm[k].var - n];
    dzb[k] = -bterm[k].sign * (lam[r] + dlam[r]) - zb[k];
  }
}

}  // namespace tubeguard::ipm
