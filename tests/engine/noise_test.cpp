// Seeded sensor noise: xoshiro256** (splitmix64-seeded) and Box-Muller, written out so that a
// seed gives the same run with every standard library.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include "engine/noise.hpp"

namespace tubeguard::engine {
namespace {

TEST(Rng, MatchesTheReferenceXoshiro256StarStar) {
  // From an independent implementation of splitmix64 seeding + xoshiro256** (Blackman, Vigna).
  const std::uint64_t seed0[] = {0x99ec5f36cb75f2b4ULL, 0xbf6e1f784956452aULL,
                                 0x1a5f849d4933e6e0ULL, 0x6aa594f1262d2d2cULL};
  const std::uint64_t seed7[] = {0xb358faf74ef9765aULL, 0x475c3d964f482cd2ULL,
                                 0xd6f1d349952c7996ULL, 0xfb2938731e807240ULL};
  Rng a(0), b(7);
  for (int i = 0; i < 4; ++i) {
    const std::uint64_t ga = a.next(), gb = b.next();
    EXPECT_EQ(ga, seed0[i]) << "seed 0, draw " << i << ": expected 0x" << std::hex << seed0[i]
                            << ", got 0x" << ga;
    EXPECT_EQ(gb, seed7[i]) << "seed 7, draw " << i << ": expected 0x" << std::hex << seed7[i]
                            << ", got 0x" << gb;
  }
}

TEST(Gaussian, SameSeedGivesTheSameSequence) {
  Gaussian a(42), b(42);
  for (int i = 0; i < 10000; ++i) {
    const double x = a.next(), y = b.next();
    ASSERT_EQ(x, y) << "draw " << i << ": expected " << x << ", got " << y;
  }
}

TEST(Gaussian, DifferentSeedsGiveDifferentSequences) {
  for (std::uint64_t s : {1ULL, 2ULL, 43ULL, 0xdeadbeefULL}) {
    Gaussian a(0), b(s);
    int same = 0;
    for (int i = 0; i < 1000; ++i) same += a.next() == b.next();
    EXPECT_EQ(same, 0) << "seed 0 vs " << s << ": expected no equal draws, got " << same;
  }
}

TEST(Gaussian, IsTheBoxMullerTransformOfTheUniforms) {
  Gaussian g(7);
  Rng r(7);
  for (int pair = 0; pair < 1000; ++pair) {
    const double u1 = r.uniform(), u2 = r.uniform();
    const double rad = std::sqrt(-2.0 * std::log(u1));
    const double theta = 2.0 * std::numbers::pi * u2;
    EXPECT_DOUBLE_EQ(g.next(), rad * std::cos(theta)) << "pair " << pair << ", first";
    EXPECT_DOUBLE_EQ(g.next(), rad * std::sin(theta)) << "pair " << pair << ", second";
  }
}

TEST(Gaussian, HasZeroMeanAndUnitStandardDeviation) {
  Gaussian g(2024);
  const int n = 200000;
  double sum = 0.0, sum2 = 0.0, sum4 = 0.0;
  int beyond3 = 0;
  for (int i = 0; i < n; ++i) {
    const double x = g.next();
    ASSERT_TRUE(std::isfinite(x)) << "draw " << i;
    sum += x;
    sum2 += x * x;
    sum4 += x * x * x * x;
    beyond3 += std::abs(x) > 3.0;
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  // Standard errors: mean 0.0022, std 0.0016; the bounds are ~5 of them.
  EXPECT_NEAR(mean, 0.0, 0.012) << "expected mean ~0, got " << mean;
  EXPECT_NEAR(std::sqrt(var), 1.0, 0.01) << "expected std ~1, got " << std::sqrt(var);
  EXPECT_NEAR(sum4 / n, 3.0, 0.1) << "expected a Gaussian kurtosis ~3";
  // P(|x| > 3) = 0.0027: ~540 of 200k.
  EXPECT_GT(beyond3, 400);
  EXPECT_LT(beyond3, 700);
}

TEST(Rng, UniformStaysStrictlyInsideTheUnitInterval) {
  Rng r(3);
  double lo = 1.0, hi = 0.0, sum = 0.0;
  const int n = 1000000;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform();
    ASSERT_GT(u, 0.0) << "draw " << i;
    ASSERT_LT(u, 1.0) << "draw " << i;
    lo = std::min(lo, u);
    hi = std::max(hi, u);
    sum += u;
  }
  EXPECT_NEAR(sum / n, 0.5, 0.002);
  EXPECT_LT(lo, 1e-4);
  EXPECT_GT(hi, 1.0 - 1e-4);
}

// The extremes of the 53-bit draw, reached by seeds built by inverting splitmix64 and the
// xoshiro256** output function (the first next() depends on the second seeding word only).
constexpr std::uint64_t kSeedFirstDrawAllOnes = 0x1b224c3d76e778f7ULL;

TEST(Rng, ConstructedSeedReachesTheLargestDraw) {
  Rng r(kSeedFirstDrawAllOnes);
  const std::uint64_t got = r.next();
  EXPECT_EQ(got, ~0ULL) << "expected an all-ones first draw, got 0x" << std::hex << got;
}

// BUG (engine/noise.cpp:36): (next() >> 11) + 0.5 is not exact for values >= 2^52 (only 53
// significant bits), so it rounds half to even: the largest draw 2^53 - 1 becomes 2^53 and
// uniform() returns exactly 1.0 (probability 2^-53 per draw, and every odd value >= 2^52 is
// shifted up by half a step). Fix: use 52 bits, ((next() >> 12) + 0.5) * 0x1.0p-52, which is
// exact and lies in [2^-53, 1 - 2^-53].
TEST(Rng, UniformNeverReturnsOne) {
  Rng r(kSeedFirstDrawAllOnes);
  const double u = r.uniform();
  EXPECT_LT(u, 1.0) << "expected uniform() < 1, got " << u << " (== 1: " << (u == 1.0) << ")";
}

}  // namespace
}  // namespace tubeguard::engine
