#include "engine/ipopt_mirror.hpp"

#include <IpIpoptData.hpp>
#include <IpUtils.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace tubeguard::engine::ipopt_mirror {
namespace {

// Ipopt's defaults for what Derived mirrors (the controller leaves them as they are):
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

}  // namespace

bool Derived::consistent() const {
  auto ok = [](const std::vector<signed char>& v) {
    return std::find(v.begin(), v.end(), kInconsistent) == v.end();
  };
  return ok(var) && ok(row);
}

Derived Deriver::derive(Ipopt::TNLP& nlp, Ipopt::Index vars, Ipopt::Index rows,
                        Ipopt::Index nnz_jac, const double* z, bool new_structure) {
  const auto n = static_cast<std::size_t>(vars), m = static_cast<std::size_t>(rows);
  xl_.resize(n), xu_.resize(n), gl_.resize(m), gu_.resize(m), grad_.resize(n);
  nlp.get_bounds_info(vars, xl_.data(), xu_.data(), rows, gl_.data(), gu_.data());
  Derived d;
  d.var.resize(n);
  d.row.resize(m);
  xs_.assign(z, z + n);
  double gmax = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    d.var[i] = kind(xl_[i], xu_[i]);
    if (d.var[i] == kEqual) xs_[i] = xl_[i];
  }
  for (std::size_t r = 0; r < m; ++r) d.row[r] = kind(gl_[r], gu_[r]);
  nlp.eval_grad_f(vars, xs_.data(), true, grad_.data());
  for (std::size_t i = 0; i < n; ++i)
    if (d.var[i] != kEqual) gmax = std::max(gmax, std::abs(grad_[i]));
  d.df = std::max(gmax > kMaxGradient ? kMaxGradient / gmax : 1.0, kMinScaling);

  if (new_structure || jac_row_.empty()) {
    const auto nnz = static_cast<std::size_t>(nnz_jac);
    jac_row_.resize(nnz), jac_col_.resize(nnz), jac_.resize(nnz);
    nlp.eval_jac_g(vars, nullptr, true, rows, nnz_jac, jac_row_.data(), jac_col_.data(), nullptr);
  }
  nlp.eval_jac_g(vars, xs_.data(), true, rows, nnz_jac, nullptr, nullptr, jac_.data());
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

Ipopt::TaggedObject::Tag next_tag() {
  const Ipopt::TaggedObject probe;
  return probe.GetTag() + 1;
}

double max_cpu_time(Ipopt::IpoptApplication& app, double limit, bool reuse) {
  if (reuse) limit += Ipopt::CpuTime() - app.IpoptDataObject()->cpu_time_start();
  return limit;
}

}  // namespace tubeguard::engine::ipopt_mirror
