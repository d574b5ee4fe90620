#include "engine/output_box.hpp"

#include <algorithm>
#include <cstddef>

namespace tubeguard::engine {

OutputBox::OutputBox(const std::vector<Interval>& bounds, const std::optional<double>& penalty)
    : soft_(penalty.has_value()), ny_(static_cast<int>(bounds.size())) {
  std::copy(bounds.begin(), bounds.end(), box_);
}

void OutputBox::bounds(double* lo, double* hi) const {
  for (int i = 0; i < rows(); ++i) {
    lo[i] = box_[i].lo;
    hi[i] = box_[i].hi;
  }
}

void OutputBox::values(const double* y, const double* s, double* g) const {
  for (std::ptrdiff_t i = 0; i < rows(); ++i) g[i] = y[i] + s[2 * i] - s[2 * i + 1];
}

void OutputBox::slack_start(const double* y, double* s) const {
  for (std::ptrdiff_t i = 0; i < rows(); ++i) {
    s[2 * i] = std::max(0.0, box_[i].lo - y[i]);
    s[2 * i + 1] = std::max(0.0, y[i] - box_[i].hi);
  }
}

}  // namespace tubeguard::engine
