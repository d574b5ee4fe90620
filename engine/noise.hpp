// Seeded Gaussian sensor noise. The generator and the transform are written out here (not
// std::normal_distribution, whose algorithm differs between standard libraries) so that the
// same seed gives the same run everywhere.
#pragma once

#include <cstdint>

#include "engine/checkpoint.hpp"

namespace tubeguard::engine {

// xoshiro256** seeded through splitmix64.
class Rng {
 public:
  explicit Rng(std::uint64_t seed);
  std::uint64_t next();
  // Uniform in (0, 1): never 0, so log() is safe.
  double uniform();
  void save(ByteWriter& w) const;
  void restore(ByteReader& r);

 private:
  std::uint64_t s_[4];
};

// Standard normal draws by the Box-Muller transform, one pair at a time.
class Gaussian {
 public:
  explicit Gaussian(std::uint64_t seed) : rng_(seed) {}
  double next();
  void save(ByteWriter& w) const;
  void restore(ByteReader& r);

 private:
  Rng rng_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace tubeguard::engine
