// The primary detector's non-parametric CUSUM: S <- max(0, S + r - delta), alarm when
// S > threshold, then reset.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "engine/detector.hpp"

namespace tubeguard::engine {
namespace {

Statistic cusum(double delta, double threshold) {
  return Statistic(primary_detector(DetectorConfig{delta, threshold}));
}

TEST(Cusum, StartsAtZero) { EXPECT_EQ(cusum(0.01, 0.1).statistic(), 0.0); }

TEST(Cusum, AccumulatesResidualMinusDelta) {
  // Residuals and deltas that are exact in binary, so the arithmetic is exact too.
  Statistic c = cusum(0.25, 100.0);
  const double r[] = {1.0, 0.5, 0.25, 2.0};
  const double s[] = {0.75, 1.0, 1.0, 2.75};
  for (int i = 0; i < 4; ++i) {
    const Statistic::Update u = c.update(r[i]);
    EXPECT_EQ(u.statistic, s[i]) << "step " << i << ": expected S=" << s[i] << ", got "
                                 << u.statistic;
    EXPECT_FALSE(u.alarm);
    EXPECT_EQ(c.statistic(), s[i]);
  }
}

TEST(Cusum, NeverGoesNegative) {
  Statistic c = cusum(0.5, 10.0);
  c.update(0.75);                             // S = 0.25
  const Statistic::Update u = c.update(0.0);  // 0.25 - 0.5 < 0
  EXPECT_EQ(u.statistic, 0.0) << "expected max(0, -0.25) = 0, got " << u.statistic;
  EXPECT_EQ(c.update(0.0).statistic, 0.0);
  EXPECT_EQ(c.update(0.5).statistic, 0.0) << "r == delta adds nothing";
}

TEST(Cusum, MatchesTheRecursionOnARandomResidual) {
  Statistic c = cusum(0.01, 0.1);
  double s = 0.0;
  unsigned x = 12345;
  for (int i = 0; i < 10000; ++i) {
    x = x * 1103515245u + 12345u;
    const double r = ((x >> 8) % 1000) * 2.5e-5;  // 0 .. 0.025
    const double next = std::max(0.0, s + r - 0.01);
    const Statistic::Update u = c.update(r);
    ASSERT_EQ(u.statistic, next) << "step " << i;
    ASSERT_EQ(u.alarm, next > 0.1) << "step " << i;
    s = u.alarm ? 0.0 : next;
    ASSERT_EQ(c.statistic(), s) << "step " << i;
  }
}

TEST(Cusum, AlarmsOnlyWhenStrictlyAboveThreshold) {
  Statistic c = cusum(0.0, 1.0);
  Statistic::Update u = c.update(1.0);  // S = 1.0 == threshold: no alarm
  EXPECT_EQ(u.statistic, 1.0);
  EXPECT_FALSE(u.alarm) << "expected no alarm at S == threshold";
  EXPECT_EQ(c.statistic(), 1.0);
  u = c.update(0.25);  // S = 1.25 > 1.0
  EXPECT_TRUE(u.alarm) << "expected an alarm at S=1.25 > 1.0";
}

TEST(Cusum, ReportsTheStatisticBeforeResettingAfterAnAlarm) {
  Statistic c = cusum(0.5, 1.0);
  c.update(1.25);                             // S = 0.75
  const Statistic::Update u = c.update(1.0);  // S = 1.25 > 1
  EXPECT_TRUE(u.alarm);
  EXPECT_EQ(u.statistic, 1.25) << "expected the pre-reset statistic 1.25, got " << u.statistic;
  EXPECT_EQ(c.statistic(), 0.0) << "expected S reset to 0 after the alarm, got " << c.statistic();
  const Statistic::Update next = c.update(0.75);  // restarts from 0
  EXPECT_EQ(next.statistic, 0.25);
  EXPECT_FALSE(next.alarm);
}

TEST(Cusum, KeepsAlarmingUnderAPersistentResidual) {
  Statistic c = cusum(0.0, 1.0);
  int alarms = 0;
  for (int i = 0; i < 12; ++i) alarms += c.update(0.5).alarm;  // alarm every 3rd step
  EXPECT_EQ(alarms, 4) << "expected 4 alarms in 12 steps of r=0.5, got " << alarms;
}

TEST(Cusum, LiveConfigChangesApplyToTheNextUpdate) {
  Statistic c = cusum(0.5, 10.0);
  EXPECT_EQ(c.update(1.0).statistic, 0.5);
  c.retune(DetectorConfig{0.25, 10.0});
  EXPECT_EQ(c.update(1.0).statistic, 1.25) << "expected the new delta 0.25 used";
  c.retune(DetectorConfig{0.25, 1.5});
  const Statistic::Update u = c.update(0.5);  // 1.5: not above 1.5
  EXPECT_EQ(u.statistic, 1.5);
  EXPECT_FALSE(u.alarm);
  c.retune(DetectorConfig{0.25, 1.0});
  EXPECT_TRUE(c.update(0.25).alarm) << "expected the new threshold 1.0 used";
}

TEST(Cusum, NegativeThresholdAlarmsEveryStep) {
  Statistic c = cusum(0.01, -1.0);
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(c.update(0.0).alarm) << "S=0 > -1 at step " << i;
}

}  // namespace
}  // namespace tubeguard::engine
