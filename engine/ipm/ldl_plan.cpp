#include "engine/ipm/ldl_plan.hpp"

#include <algorithm>
#include <cmath>

namespace tubeguard::ipm {

void LdlPlan::build(const kkt::Csc& a, const kkt::Symbolic& s, kkt::Factors& f) {
  const int n = a.n;
  const auto entries = static_cast<std::size_t>(s.rowptr[n]);
  start_.resize(entries);
  end_.resize(entries);
  std::vector<int> count(static_cast<std::size_t>(n), 0);  // kkt::factor's lcnt, as it grows
  for (int k = 0; k < n; ++k)
    for (int t = s.rowptr[k]; t < s.rowptr[k + 1]; ++t) {
      const int i = s.rowpat[t];
      start_[t] = s.lp[i];
      end_[t] = s.lp[i] + count[i]++;
      f.li[end_[t]] = k;
    }
}

// The loops and expressions of kkt::factor's scatter_row and eliminate_row, with lcnt's
// values read from the plan.
bool LdlPlan::factor(const kkt::Csc& a, const kkt::Symbolic& s, double pivtol, kkt::Factors& f,
                     double* y, int& negative) const {
  const int n = a.n;
  negative = 0;
  f.perturbed = 0;
  for (int k = 0; k < n; ++k) {
    double rowmax = 0.0;
    kkt::scatter_row(a, k, y, rowmax);
    double dk = y[k];
    y[k] = 0.0;
    for (int t = s.rowptr[k]; t < s.rowptr[k + 1]; ++t) {
      const int i = s.rowpat[t];
      const double yi = y[i];
      y[i] = 0.0;
      const int end = end_[t];
      for (int q = start_[t]; q < end; ++q) y[f.li[q]] -= f.lx[q] * yi;
      const double lki = yi / f.d[i];
      dk -= lki * yi;
      f.lx[end] = lki;
      rowmax = std::max(rowmax, std::abs(yi));
    }
    if (!std::isfinite(dk) || !(std::abs(dk) > pivtol * rowmax) || dk == 0.0) return false;
    f.d[k] = dk;
    if (dk < 0.0) ++negative;
  }
  return true;
}

}  // namespace tubeguard::ipm
