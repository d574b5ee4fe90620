// The tube, the paper's proximity constraint: for j = 1..N-1 the predicted output x_{j|k}
// stays within radius eps of ref[k+j], the plan committed N steps earlier. As one constraint
// family of the NLP (acados' interface: rows, bounds, values, Jacobian, Hessian, slacks), per
// stage j, with r = ref[k+j]:
//   l2:   one row   (|x_j - r|^2 - eps^2) / (2 eps) - s <= 0             slack s >= 0
//   linf: ny rows   r_i - eps <= x_{j,i} + s_lo,i - s_hi,i <= r_i + eps   slacks (lo, hi) per i
// The slacks (weighted by soft_penalty in the cost) exist only for a soft tube; a hard tube is
// the same rows without them. The l2 row is scaled by 1/(2 eps) so that near the tube's edge it
// reads like |x - r| - eps, which keeps the slack (and the exact-penalty weight) in units of the
// output.
#pragma once

#include "engine/config.hpp"

namespace tubeguard::engine {

class Tube {
 public:
  // Beyond Ipopt's nlp_{lower,upper}_bound_inf: no bound.
  static constexpr double kInf = 1e20;

  Tube() = default;
  Tube(const TubeConfig& config, int ny)
      : l2_(config.norm == TubeNorm::l2),
        soft_(config.soft_penalty.has_value()),
        ny_(ny),
        eps_(config.radius) {}

  bool l2() const { return l2_; }
  bool soft() const { return soft_; }
  bool same_shape(const Tube& o) const { return l2_ == o.l2_ && soft_ == o.soft_ && ny_ == o.ny_; }

  // Per stage: rows, slack variables and Jacobian entries.
  int rows() const { return l2_ ? 1 : ny_; }
  int slacks() const { return soft_ ? (l2_ ? 1 : 2 * ny_) : 0; }
  int nnz_jac() const { return l2_ ? ny_ + (soft_ ? 1 : 0) : ny_ * (soft_ ? 3 : 1); }

  // Every pointer below is one stage's block: x and r (ny values), s (slacks()), rows
  // (rows()); slacks are ordered (lo, hi) per output.
  void bounds(const double* r, double* lo, double* hi) const;
  void values(const double* x, const double* s, const double* r, double* g) const;
  // The Jacobian's entries, the structure and the values in one walk so that they cannot
  // drift apart: put(row, var, value) with var < ny for x_{j,var} and var >= ny for slack
  // var - ny. Without x (structure only) every value is 0.
  template <class Put>
  void jacobian(const double* x, const double* r, Put&& put) const;
  // Multipliers lam (rows()) times the rows' second derivatives: a diagonal in x_j (linear
  // rows and slacks contribute nothing), the same for every output.
  double hessian_diagonal(const double* lam) const { return l2_ ? lam[0] / eps_ : 0.0; }
  // The smallest feasible slacks at x.
  void slack_start(const double* x, const double* r, double* s) const;

  // |y - r| in the tube's norm.
  double distance(const double* y, const double* r) const;

 private:
  bool l2_ = true, soft_ = false;
  int ny_ = 0;
  double eps_ = 0.0;
};

template <class Put>
void Tube::jacobian(const double* x, const double* r, Put&& put) const {
  if (l2_) {
    for (int c = 0; c < ny_; ++c) put(0, c, x ? (x[c] - r[c]) / eps_ : 0.0);
    if (soft_) put(0, ny_, -1.0);
    return;
  }
  for (int i = 0; i < ny_; ++i) {
    put(i, i, 1.0);
    if (soft_) {
      put(i, ny_ + 2 * i, 1.0);
      put(i, ny_ + 2 * i + 1, -1.0);
    }
  }
}

}  // namespace tubeguard::engine
