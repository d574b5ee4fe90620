#include "engine/tube.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace tubeguard::engine {

void Tube::bounds(const double* r, double* lo, double* hi) const {
  if (l2_) {
    lo[0] = -kInf;
    hi[0] = 0.0;
    return;
  }
  for (int i = 0; i < ny_; ++i) {
    lo[i] = r[i] - eps_;
    hi[i] = r[i] + eps_;
  }
}

void Tube::values(const double* x, const double* s, const double* r, double* g) const {
  if (l2_) {
    double d2 = 0.0;
    for (int i = 0; i < ny_; ++i) {
      const double d = x[i] - r[i];
      d2 += d * d;
    }
    g[0] = (d2 - eps_ * eps_) / (2.0 * eps_) - (soft_ ? s[0] : 0.0);
    return;
  }
  for (std::ptrdiff_t i = 0; i < ny_; ++i) g[i] = x[i] + (soft_ ? s[2 * i] - s[2 * i + 1] : 0.0);
}

void Tube::slack_start(const double* x, const double* r, double* s) const {
  if (l2_) {
    double d2 = 0.0;
    for (int i = 0; i < ny_; ++i) d2 += (x[i] - r[i]) * (x[i] - r[i]);
    s[0] = std::max(0.0, (d2 - eps_ * eps_) / (2.0 * eps_));
    return;
  }
  for (std::ptrdiff_t i = 0; i < ny_; ++i) {
    const double d = x[i] - r[i];
    s[2 * i] = std::max(0.0, -d - eps_);
    s[2 * i + 1] = std::max(0.0, d - eps_);
  }
}

double Tube::distance(const double* y, const double* r) const {
  double acc = 0.0;
  for (int i = 0; i < ny_; ++i) {
    const double d = y[i] - r[i];
    acc = l2_ ? acc + d * d : std::max(acc, std::abs(d));
  }
  return l2_ ? std::sqrt(acc) : acc;
}

}  // namespace tubeguard::engine
