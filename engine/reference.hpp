// The reference trajectory ref[k]: committed N steps ahead (ref[k+N] := y*_{N|k}) and read
// back by the tube constraint and by the residual. A ring of N+1+past slots holds
// ref[k-past..k+N]: the past ones judge late measurements (engine/channel.hpp).
#pragma once

#include <cstddef>
#include <vector>

#include "engine/checkpoint.hpp"
#include "engine/types.hpp"

namespace tubeguard::engine {

class ReferenceBuffer {
 public:
  ReferenceBuffer(int horizon, int ny, int past = 0)
      : slots_(horizon + 1 + past),
        ny_(ny),
        data_(static_cast<std::size_t>(horizon + 1 + past) * ny) {}

  void set(long k, const double* y) {
    double* dst = slot(k);
    for (int i = 0; i < ny_; ++i) dst[i] = y[i];
  }
  const double* get(long k) const { return const_cast<ReferenceBuffer*>(this)->slot(k); }
  void save(ByteWriter& w) const { w.doubles(data_); }
  void restore(ByteReader& r) { r.doubles_into(data_.data(), data_.size()); }

 private:
  double* slot(long k) { return data_.data() + (k % slots_) * ny_; }

  long slots_;
  int ny_;
  std::vector<double> data_;
};

}  // namespace tubeguard::engine
