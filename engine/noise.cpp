#include "engine/noise.hpp"

#include <cmath>
#include <numbers>

namespace tubeguard::engine {
namespace {

std::uint64_t splitmix64(std::uint64_t& x) {
  std::uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

}  // namespace

Rng::Rng(std::uint64_t seed) {
  for (auto& s : s_) s = splitmix64(seed);
}

std::uint64_t Rng::next() {
  const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
  const std::uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = rotl(s_[3], 45);
  return result;
}

// 52 bits plus a half step: exact in a double, so the result lies in [2^-53, 1 - 2^-53].
double Rng::uniform() { return (static_cast<double>(next() >> 12) + 0.5) * 0x1.0p-52; }

double Gaussian::next() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  const double r = std::sqrt(-2.0 * std::log(rng_.uniform()));
  const double theta = 2.0 * std::numbers::pi * rng_.uniform();
  spare_ = r * std::sin(theta);
  has_spare_ = true;
  return r * std::cos(theta);
}

void Rng::save(ByteWriter& w) const {
  for (std::uint64_t s : s_) w.u64(s);
}

void Rng::restore(ByteReader& r) {
  for (std::uint64_t& s : s_) s = r.u64();
}

void Gaussian::save(ByteWriter& w) const {
  rng_.save(w);
  w.f64(spare_);
  w.flag(has_spare_);
}

void Gaussian::restore(ByteReader& r) {
  rng_.restore(r);
  spare_ = r.f64();
  has_spare_ = r.flag();
}

}  // namespace tubeguard::engine
