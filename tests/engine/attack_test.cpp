// Attack profiles (the additive signal injected into one channel) and their active window.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <span>
#include <vector>

#include "engine/attack.hpp"
#include "tests/engine/fixtures.hpp"

namespace tubeguard::engine {
namespace {

using testing::attack;
constexpr double kDt = 0.1;

Attack sensor(double start, Profile profile, std::optional<double> end = std::nullopt) {
  return Attack(attack(Channel::sensor, 0, start, std::move(profile), end), kDt);
}

const std::vector<double> kNoHistory;

TEST(AttackProfile, BiasIsConstant) {
  const Attack a = sensor(2.0, Bias{-0.25});
  for (long k : {20L, 21L, 57L, 1000L}) EXPECT_EQ(a.value(k, 0.7, kNoHistory), -0.25) << "k=" << k;
}

TEST(AttackProfile, RampWithoutLimitGrowsWithTimeSinceStart) {
  const Attack up = sensor(5.0, Ramp{0.02, std::nullopt});
  const Attack down = sensor(5.0, Ramp{-0.02, std::nullopt});
  for (long k : {50L, 51L, 60L, 150L, 1050L}) {
    const double tau = step_time(k, kDt) - 5.0;
    EXPECT_NEAR(up.value(k, 0.0, kNoHistory), 0.02 * tau, 1e-12) << "k=" << k;
    EXPECT_NEAR(down.value(k, 0.0, kNoHistory), -0.02 * tau, 1e-12) << "k=" << k;
  }
  EXPECT_EQ(up.value(50, 0.3, kNoHistory), 0.0) << "expected 0 at the first active step";
}

TEST(AttackProfile, RampSaturatesAtItsLimitForEitherSign) {
  // The paper's ramp: -0.02 per second, limited to -0.3 (reached 15 s after start).
  const Attack down = sensor(50.0, Ramp{-0.02, -0.3});
  const Attack up = sensor(50.0, Ramp{0.05, 0.2});
  EXPECT_NEAR(down.value(600, 0.0, kNoHistory), -0.2, 1e-12);  // tau = 10
  EXPECT_NEAR(down.value(650, 0.0, kNoHistory), -0.3, 1e-12);  // tau = 15
  EXPECT_EQ(down.value(700, 0.0, kNoHistory), -0.3);           // tau = 20: saturated
  EXPECT_EQ(down.value(5000, 0.0, kNoHistory), -0.3);
  EXPECT_NEAR(up.value(530, 0.0, kNoHistory), 0.15, 1e-12);  // tau = 3
  EXPECT_EQ(up.value(550, 0.0, kNoHistory), 0.2);            // tau = 5: 0.25 -> 0.2
  EXPECT_EQ(up.value(9999, 0.0, kNoHistory), 0.2);
}

TEST(AttackProfile, SineUsesTimeSinceStartAndPhase) {
  const Attack plain = sensor(1.0, Sine{0.1, 4.0, 0.0});
  const Attack shifted = sensor(1.0, Sine{0.1, 4.0, std::numbers::pi / 2});
  EXPECT_NEAR(plain.value(10, 0.5, kNoHistory), 0.0, 1e-15);    // tau = 0
  EXPECT_NEAR(plain.value(20, 0.5, kNoHistory), 0.1, 1e-12);    // tau = 1: quarter period
  EXPECT_NEAR(plain.value(30, 0.5, kNoHistory), 0.0, 1e-12);    // tau = 2
  EXPECT_NEAR(plain.value(40, 0.5, kNoHistory), -0.1, 1e-12);   // tau = 3
  EXPECT_NEAR(shifted.value(10, 0.5, kNoHistory), 0.1, 1e-12);  // cos at tau = 0
  EXPECT_NEAR(shifted.value(30, 0.5, kNoHistory), -0.1, 1e-12);
  for (long k = 10; k < 60; ++k) {
    const double tau = step_time(k, kDt) - 1.0;
    EXPECT_NEAR(shifted.value(k, 0.0, kNoHistory),
                0.1 * std::sin(2 * std::numbers::pi * tau / 4.0 + std::numbers::pi / 2), 1e-12)
        << "k=" << k;
  }
}

TEST(AttackProfile, ScaleMakesTheChannelReadFactorTimesClean) {
  const Attack a = sensor(0.0, Scale{1.5});
  const Attack off = sensor(0.0, Scale{0.0});
  for (double clean : {0.0, 0.4, 0.8, -0.2}) {
    EXPECT_DOUBLE_EQ(a.value(3, clean, kNoHistory), clean * 0.5) << "clean=" << clean;
    EXPECT_DOUBLE_EQ(clean + a.value(3, clean, kNoHistory), 1.5 * clean) << "clean=" << clean;
    EXPECT_DOUBLE_EQ(off.value(3, clean, kNoHistory), -clean) << "clean=" << clean;
  }
}

TEST(AttackProfile, ReplayPlaysTheRecordWindowInALoopMinusClean) {
  // Recorded steps [2, 5) (t in [0.2, 0.5)), played from the first active step 10.
  const Attack a = sensor(1.0, Replay{0.2, 0.5});
  std::vector<double> history;
  for (int k = 0; k <= 40; ++k) history.push_back(100.0 + k);  // clean value at step k
  const double clean = 0.75;
  const double expected[] = {102, 103, 104, 102, 103, 104, 102};
  for (long m = 0; m < 7; ++m) {
    const long k = 10 + m;
    const std::span<const double> seen(history.data(), static_cast<std::size_t>(k + 1));
    EXPECT_DOUBLE_EQ(a.value(k, clean, seen), expected[m] - clean)
        << "k=" << k << ": expected history[" << expected[m] - 100 << "] - clean";
    EXPECT_DOUBLE_EQ(clean + a.value(k, clean, seen), expected[m]) << "k=" << k;
  }
}

TEST(AttackProfile, ReplayOfAnEmptyOrUnrecordedWindowInjectsNothing) {
  std::vector<double> history(11, 1.0);  // steps 0..10 recorded
  const Attack empty = sensor(1.0, Replay{0.5, 0.5});
  EXPECT_EQ(empty.value(10, 0.3, history), 0.0);
  const Attack future = sensor(1.0, Replay{3.0, 4.0});  // not recorded yet at k = 10
  EXPECT_EQ(future.value(10, 0.3, history), 0.0);
}

TEST(AttackProfile, SeriesPlaysOneValuePerStepThenHolds) {
  const Attack a = sensor(1.0, Series{{0.1, 0.2, 0.3}, true});
  EXPECT_EQ(a.value(10, 0.0, kNoHistory), 0.1);
  EXPECT_EQ(a.value(11, 0.0, kNoHistory), 0.2);
  EXPECT_EQ(a.value(12, 0.0, kNoHistory), 0.3);
  EXPECT_EQ(a.value(13, 0.0, kNoHistory), 0.3) << "expected the last value held";
  EXPECT_EQ(a.value(500, 0.0, kNoHistory), 0.3) << "expected the last value held";
}

TEST(AttackProfile, SeriesWithoutHoldDropsToZeroAfterTheList) {
  const Attack a = sensor(1.0, Series{{0.1, 0.2, 0.3}, false});
  EXPECT_EQ(a.value(10, 0.0, kNoHistory), 0.1);
  EXPECT_EQ(a.value(12, 0.0, kNoHistory), 0.3);
  EXPECT_EQ(a.value(13, 0.0, kNoHistory), 0.0) << "expected 0 after the list";
  EXPECT_EQ(a.value(500, 0.0, kNoHistory), 0.0) << "expected 0 after the list";
}

TEST(AttackProfile, EmptySeriesInjectsNothing) {
  const Attack a = sensor(0.0, Series{{}, true});
  EXPECT_EQ(a.value(0, 0.4, kNoHistory), 0.0);
  EXPECT_EQ(a.value(9, 0.4, kNoHistory), 0.0);
}

TEST(AttackWindow, IsActiveFromStartUntilBeforeEnd) {
  const Attack a = sensor(1.0, Bias{1.0}, 2.0);
  EXPECT_FALSE(a.active(0));
  EXPECT_FALSE(a.active(9)) << "t=0.9 is before start 1.0";
  EXPECT_TRUE(a.active(10)) << "t=1.0 == start";
  EXPECT_TRUE(a.active(19)) << "t=1.9 < end 2.0";
  EXPECT_FALSE(a.active(20)) << "t=2.0 == end is outside [start, end)";
  EXPECT_FALSE(a.active(1000));
}

TEST(AttackWindow, WithoutEndLastsToTheEndOfTheRun) {
  const Attack a = sensor(0.0, Bias{1.0});
  EXPECT_TRUE(a.active(0));
  EXPECT_TRUE(a.active(1'000'000));
}

TEST(AttackWindow, ComparesTimesWithinTheTolerance) {
  EXPECT_TRUE(sensor(1.0 + 5e-10, Bias{1.0}).active(10)) << "start 1e-10 s late still counts";
  EXPECT_TRUE(sensor(1.0 - 5e-10, Bias{1.0}).active(10));
  EXPECT_FALSE(sensor(1.0 - 5e-10, Bias{1.0}).active(9));
  EXPECT_FALSE(sensor(1.0 + 2e-9, Bias{1.0}).active(10)) << "start beyond the tolerance";
  EXPECT_FALSE(sensor(0.0, Bias{1.0}, 2.0 + 5e-10).active(20)) << "end within tolerance";
  EXPECT_TRUE(sensor(0.0, Bias{1.0}, 2.0 + 2e-9).active(20)) << "end beyond the tolerance";
  // Grid times that are not exact in binary: t = 0.7 = 7 * 0.1.
  EXPECT_TRUE(sensor(0.7, Bias{1.0}).active(7));
  EXPECT_FALSE(sensor(0.7, Bias{1.0}).active(6));
  EXPECT_FALSE(sensor(0.0, Bias{1.0}, 0.7).active(7));
  EXPECT_TRUE(sensor(59.3, Bias{1.0}).active(593));
  EXPECT_FALSE(sensor(59.3, Bias{1.0}).active(592));
}

TEST(AttackWindow, FirstStepAtIsTheFirstGridStepAtOrAfterT) {
  EXPECT_EQ(first_step_at(0.0, 0.1), 0);
  EXPECT_EQ(first_step_at(-3.0, 0.1), 0);
  EXPECT_EQ(first_step_at(1e-10, 0.1), 0) << "within tolerance of step 0";
  EXPECT_EQ(first_step_at(0.05, 0.1), 1);
  EXPECT_EQ(first_step_at(0.1, 0.1), 1);
  EXPECT_EQ(first_step_at(0.3, 0.1), 3);
  EXPECT_EQ(first_step_at(0.7, 0.1), 7);
  EXPECT_EQ(first_step_at(0.3 + 5e-10, 0.1), 3) << "within tolerance";
  EXPECT_EQ(first_step_at(0.3 + 1e-6, 0.1), 4);
  EXPECT_EQ(first_step_at(0.3 - 1e-6, 0.1), 3);
  EXPECT_EQ(first_step_at(59.3, 0.1), 593);
  EXPECT_EQ(first_step_at(1.0, 0.01), 100);
  EXPECT_EQ(first_step_at(1.0, 0.25), 4);
  EXPECT_EQ(first_step_at(1.1, 0.25), 5);
}

TEST(AttackWindow, FirstStepAtAgreesWithActive) {
  for (double start : {0.0, 0.05, 0.1, 0.3, 0.7, 1.0, 2.35, 59.3, 123.4}) {
    const Attack a = sensor(start, Bias{1.0});
    const long k = first_step_at(start, kDt);
    EXPECT_TRUE(a.active(k)) << "start " << start << ": expected active at first step " << k;
    if (k > 0) {
      EXPECT_FALSE(a.active(k - 1)) << "start " << start << ": expected inactive at " << k - 1;
    }
  }
}

TEST(AttackWindow, FirstStepAtIsTheFirstActiveStepForRandomStarts) {
  std::mt19937_64 gen(31);
  std::uniform_int_distribution<long> grid(0, 2000);
  std::uniform_real_distribution<double> frac(0.0, 1.0);
  const double offsets[] = {0.0, 5e-10, -5e-10, 2e-9, -2e-9};
  for (int trial = 0; trial < 2000; ++trial) {
    const double start =
        trial % 2 ? (grid(gen) + frac(gen)) * kDt : grid(gen) * kDt + offsets[trial / 2 % 5];
    const Attack a = sensor(start, Bias{1.0});
    const long k = first_step_at(start, kDt);
    ASSERT_TRUE(a.active(k)) << "start " << start << ": expected active at first_step_at = " << k;
    if (k > 0) {
      ASSERT_FALSE(a.active(k - 1)) << "start " << start << ": expected inactive at " << k - 1;
    }
  }
}

TEST(AttackProfile, SeriesAndReplayCountFromTheFirstActiveStep) {
  // start 0.25 is between grid steps: the first active step is 3 (t = 0.3).
  const Attack s = sensor(0.25, Series{{1.0, 2.0}, false});
  EXPECT_FALSE(s.active(2));
  EXPECT_TRUE(s.active(3));
  EXPECT_EQ(s.value(3, 0.0, kNoHistory), 1.0);
  EXPECT_EQ(s.value(4, 0.0, kNoHistory), 2.0);
  EXPECT_EQ(s.value(5, 0.0, kNoHistory), 0.0);
}

}  // namespace
}  // namespace tubeguard::engine
