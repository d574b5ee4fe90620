// The output bounds y_bounds, for j = 1..N and each output i. Soft (with y_bounds_penalty), as
// one constraint family of the NLP like the tube (engine/tube.hpp: rows, bounds, values,
// Jacobian, slacks), per stage j:
//   lo_i <= y_{j,i} + s_lo,i - s_hi,i <= hi_i        slacks (lo, hi) >= 0 per output i
// with the slacks weighted by the penalty in the cost. Hard, they are the bounds of the output
// variables themselves: no rows and no slacks.
#pragma once

#include <optional>
#include <vector>

#include "engine/types.hpp"

namespace tubeguard::engine {

class OutputBox {
 public:
  // Beyond Ipopt's nlp_{lower,upper}_bound_inf: no bound.
  static constexpr double kInf = 1e20;

  OutputBox() = default;
  // One bound per output; penalty: soft bounds (its value is the cost's), nullopt: hard.
  OutputBox(const std::vector<Interval>& bounds, const std::optional<double>& penalty);

  bool soft() const { return soft_; }
  bool same_shape(const OutputBox& o) const { return soft_ == o.soft_ && ny_ == o.ny_; }

  // Per stage: rows, slack variables and Jacobian entries.
  int rows() const { return soft_ ? ny_ : 0; }
  int slacks() const { return soft_ ? 2 * ny_ : 0; }
  int nnz_jac() const { return soft_ ? 3 * ny_ : 0; }

  // Output i's own variable bounds: the box when hard, none when soft.
  Interval variable_bounds(int i) const { return soft_ ? Interval{-kInf, kInf} : box_[i]; }

  // Every pointer below is one stage's block: y (ny values), s (slacks()), rows (rows());
  // slacks are ordered (lo, hi) per output.
  void bounds(double* lo, double* hi) const;
  void values(const double* y, const double* s, double* g) const;
  // The Jacobian's entries (all constant): put(row, var, value) with var < ny for y_{j,var}
  // and var >= ny for slack var - ny.
  template <class Put>
  void jacobian(Put&& put) const;
  // The smallest feasible slacks at y.
  void slack_start(const double* y, double* s) const;

 private:
  bool soft_ = false;
  int ny_ = 0;
  Interval box_[kMaxDim] = {};
};

template <class Put>
void OutputBox::jacobian(Put&& put) const {
  for (int i = 0; i < ny_ && soft_; ++i) {
    put(i, i, 1.0);
    put(i, ny_ + 2 * i, 1.0);
    put(i, ny_ + 2 * i + 1, -1.0);
  }
}

}  // namespace tubeguard::engine
