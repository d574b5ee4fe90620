#include <algorithm>
#include <iterator>
#include <type_traits>
#include <variant>

#include "api/live.hpp"

namespace tubeguard::api {

// A row holds every value of engine::sample_fields, in its order (k first).

SampleStore::SampleStore(const engine::Dims& dims, std::size_t capacity, int detectors)
    : dims_(dims),
      detectors_(detectors),
      width_(engine::sample_width(dims) + engine::kReadingWidth * detectors),
      capacity_(std::max<std::size_t>(capacity, 1)) {}

void SampleStore::push(const engine::Sample& s) {
  if (data_.size() < capacity_ * width_) data_.resize(std::min(capacity_, size_ + 1) * width_);
  const std::size_t slot = (head_ + size_) % capacity_;
  if (size_ == capacity_) {
    head_ = (head_ + 1) % capacity_;
    ++dropped_;
  } else {
    ++size_;
  }
  double* r = data_.data() + slot * width_;
  for (const engine::SampleField& f : engine::sample_fields)
    for (int i = 0, n = f.width(dims_); i < n; ++i) *r++ = f.get(s, i);
  for (int i = 0; i < detectors_; ++i)
    for (const engine::ReadingField& f : engine::reading_fields)
      *r++ = f.get(s.detectors[static_cast<std::size_t>(i)]);
}

engine::Sample SampleStore::at(std::size_t i) const {
  const double* r = data_.data() + ((head_ + i) % capacity_) * width_;
  engine::Sample s;
  for (const engine::SampleField& f : engine::sample_fields) {
    f.resize(s, dims_);
    for (int j = 0, n = f.width(dims_); j < n; ++j) f.set(s, j, *r++);
  }
  s.detectors.resize(static_cast<std::size_t>(detectors_));
  for (engine::DetectorReading& d : s.detectors)
    for (const engine::ReadingField& f : engine::reading_fields) f.set(d, *r++);
  return s;
}

std::size_t SampleStore::lower_bound(long k0) const {
  if (size_ == 0) return 0;
  const long first = static_cast<long>(data_[head_ * width_]);
  if (k0 <= first) return 0;
  return std::min(size_, static_cast<std::size_t>(k0 - first));  // rows are consecutive steps
}

long SampleStore::rows(long from, std::vector<double>& out) const {
  const std::size_t first = lower_bound(from);
  for (std::size_t i = first; i < size_; ++i) {
    const double* r = data_.data() + ((head_ + i) % capacity_) * width_;
    out.insert(out.end(), r, r + width_);
  }
  return first < size_ ? static_cast<long>(data_[((head_ + first) % capacity_) * width_]) : from;
}

void SampleStore::restore(std::span<const double> rows, long dropped) {
  const std::size_t n = rows.size() / static_cast<std::size_t>(width_);
  data_.assign(rows.begin(), rows.begin() + static_cast<std::ptrdiff_t>(n * width_));
  head_ = 0;
  size_ = std::min(n, capacity_);
  dropped_ = dropped;
}

// ---- LiveSession ----------------------------------------------------------------------------

}  // namespace tubeguard::api
