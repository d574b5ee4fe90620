// Tests of the plot geometry that needs no OpenGL (render/layout.hpp): 1-2-5 axis ticks, tick
// labels with a real minus sign, and the per-column envelope that keeps long series cheap.
#include "render/layout.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace tubeguard::render {
namespace {

const std::string kMinus = "\u2212";

// step = m * 10^k with m in {1, 2, 5}.
bool OneTwoFive(double step) {
  const double mag = std::pow(10.0, std::floor(std::log10(step) + 1e-9));
  const double m = step / mag;
  for (double want : {1.0, 2.0, 5.0})
    if (std::fabs(m - want) < 1e-9 * want) return true;
  return false;
}

std::string Join(const std::vector<double>& v) {
  std::string s;
  for (double x : v) s += (s.empty() ? "" : " ") + std::to_string(x);
  return s;
}

TEST(NiceTicks, UnitRangeGetsStepsOfAFifth) {
  const Ticks t = nice_ticks(0.0, 1.0, 5);
  EXPECT_DOUBLE_EQ(t.step, 0.2) << "ticks: " << Join(t.values);
  ASSERT_EQ(t.values.size(), 6u) << "expected 0, 0.2, ..., 1; got " << Join(t.values);
  EXPECT_DOUBLE_EQ(t.values.front(), 0.0);
  EXPECT_DOUBLE_EQ(t.values.back(), 1.0);
  EXPECT_EQ(t.decimals, 1);
}

TEST(NiceTicks, StepsAreOneTwoOrFiveTimesAPowerOfTen) {
  const std::vector<std::pair<double, double>> ranges = {
      {0, 1},       {0, 10},  {0, 100},   {-1, 1},       {0.013, 0.027}, {-3.7, 12.9},
      {1e-9, 3e-9}, {0, 7e8}, {-250, -3}, {99.5, 100.5}, {0, 0.3},       {-0.05, 0.08}};
  for (const auto& [lo, hi] : ranges)
    for (int target : {2, 3, 4, 5, 6, 8, 10, 12}) {
      const Ticks t = nice_ticks(lo, hi, target);
      EXPECT_TRUE(OneTwoFive(t.step)) << "[" << lo << ", " << hi << "] target " << target
                                      << ": expected a 1-2-5 step, got " << t.step;
    }
}

TEST(NiceTicks, TicksAreEvenlySpacedAndCoverTheRange) {
  const std::vector<std::pair<double, double>> ranges = {
      {0, 1}, {-1, 1}, {0.013, 0.027}, {-3.7, 12.9}, {1e-9, 3e-9}, {0, 7e8}, {-250, -3}, {0, 150}};
  for (const auto& [lo, hi] : ranges)
    for (int target : {2, 4, 5, 8, 12}) {
      const Ticks t = nice_ticks(lo, hi, target);
      const std::string where = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "] target " +
                                std::to_string(target) + ": " + Join(t.values);
      ASSERT_FALSE(t.values.empty()) << where;
      const double eps = 1e-9 * t.step;
      EXPECT_GE(t.values.front(), lo - eps) << "expected no tick below lo; " << where;
      EXPECT_LE(t.values.back(), hi + eps) << "expected no tick above hi; " << where;
      EXPECT_LT(t.values.front() - lo, t.step + eps)
          << "expected the first tick within a step of lo; " << where;
      EXPECT_LT(hi - t.values.back(), t.step + eps)
          << "expected the last tick within a step of hi; " << where;
      for (std::size_t i = 1; i < t.values.size(); ++i)
        EXPECT_NEAR(t.values[i] - t.values[i - 1], t.step, 1e-9 * t.step)
            << "expected even spacing; " << where;
    }
}

TEST(NiceTicks, CountIsCloseToTheTarget) {
  // A 1-2-5 step is at most 2.5 times the raw step (hi - lo) / target, so there are between
  // target / 2.5 and target + 1 ticks.
  for (const auto& [lo, hi] : std::vector<std::pair<double, double>>{
           {0, 1}, {0, 1.01}, {0, 2.1}, {0, 5.01}, {-3.7, 12.9}, {0, 600}, {0.001, 0.0023}})
    for (int target = 2; target <= 12; ++target) {
      const Ticks t = nice_ticks(lo, hi, target);
      const int n = static_cast<int>(t.values.size());
      EXPECT_GE(n, static_cast<int>(std::floor(target / 2.5)))
          << "[" << lo << ", " << hi << "] target " << target << ": " << Join(t.values);
      EXPECT_LE(n, target + 1) << "[" << lo << ", " << hi << "] target " << target << ": "
                               << Join(t.values);
    }
}

TEST(NiceTicks, TicksAreExactMultiplesOfTheStep) {
  const Ticks t = nice_ticks(0.0, 0.35, 4);
  ASSERT_DOUBLE_EQ(t.step, 0.1);
  for (double v : t.values)
    EXPECT_EQ(tick_label(v, t.decimals).find("0000"), std::string::npos)
        << "expected a short label for " << v << "; got " << tick_label(v, t.decimals);
  EXPECT_EQ(tick_label(t.values.at(3), t.decimals), "0.3")
      << "expected 3 * 0.1 to print as 0.3, not 0.30000000000000004";
}

TEST(NiceTicks, DecimalsFollowTheStep) {
  EXPECT_EQ(nice_ticks(0, 100, 5).decimals, 0);
  EXPECT_EQ(nice_ticks(0, 1, 5).decimals, 1);
  EXPECT_EQ(nice_ticks(0, 0.1, 5).decimals, 2);
  EXPECT_EQ(nice_ticks(0, 0.001, 5).decimals, 4);
}

TEST(NiceTicks, EmptyOrInvalidRangesGiveNoTicks) {
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const auto& [lo, hi] : std::vector<std::pair<double, double>>{
           {1, 1}, {2, 1}, {nan, 1}, {0, nan}, {-inf, 1}, {0, inf}})
    EXPECT_TRUE(nice_ticks(lo, hi, 5).values.empty())
        << "[" << lo << ", " << hi << "]: expected no ticks; got "
        << Join(nice_ticks(lo, hi, 5).values);
}

// Bug: when hi - lo overflows to infinity (a range near +-DBL_MAX, e.g. `tubeguard plot
// --from -1e308 --to 1e308`, which validate() accepts), the step is inf, the decimals come from
// static_cast<int>(-inf) and its negation (undefined behaviour: UBSan aborts at layout.cpp:18)
// and the one tick is NaN (0 * inf).
TEST(NiceTicks, RangeNearTheLargestDoubleGivesFiniteTicks) {
  const Ticks t = nice_ticks(-1e308, 1e308, 5);
  EXPECT_TRUE(std::isfinite(t.step)) << "step " << t.step;
  for (double v : t.values) EXPECT_TRUE(std::isfinite(v)) << "tick " << v;
}

TEST(NiceTicks, TickCountIsBoundedForAHugeTarget) {
  const Ticks t = nice_ticks(0, 1, 1000000);
  EXPECT_LE(t.values.size(), 200u) << "expected the list capped; got " << t.values.size();
}

TEST(TickLabel, NegativeNumbersUseTheMinusSign) {
  EXPECT_EQ(tick_label(-1.5, 1), kMinus + "1.5");
  EXPECT_EQ(tick_label(-250, 0), kMinus + "250");
  EXPECT_EQ(tick_label(-0.25, 2), kMinus + "0.25");
  EXPECT_EQ(tick_label(0.25, 2), "0.25");
  EXPECT_EQ(tick_label(3, 0), "3");
}

TEST(TickLabel, ZeroNeverHasASign) {
  EXPECT_EQ(tick_label(0.0, 0), "0");
  EXPECT_EQ(tick_label(-0.0, 0), "0") << "expected negative zero to print as 0";
  EXPECT_EQ(tick_label(-0.0, 2), "0.00");
  EXPECT_EQ(tick_label(-1e-17, 1), "0.0") << "expected a rounding residue to print as 0.0";
  EXPECT_EQ(tick_label(-0.004, 2), "0.00") << "expected -0.004 rounded to 2 decimals to be 0.00";
}

TEST(TickLabel, TicksAcrossZeroNeverPrintAnAsciiMinusOrMinusZero) {
  for (const auto& [lo, hi] : std::vector<std::pair<double, double>>{
           {-1, 1}, {-0.3, 0.7}, {-1e-3, 1e-3}, {-7, 0.2}, {-0.55, 0.45}})
    for (int target : {3, 5, 7}) {
      const Ticks t = nice_ticks(lo, hi, target);
      for (double v : t.values) {
        const std::string s = tick_label(v, t.decimals);
        EXPECT_EQ(s.find('-'), std::string::npos) << "tick " << v << " printed as " << s;
        if (s.rfind(kMinus, 0) == 0) {
          EXPECT_NE(s.find_first_not_of("0.", kMinus.size()), std::string::npos)
              << "tick " << v << " printed as minus zero: " << s;
        }
      }
    }
}

TEST(TickLabel, DecimalsAreClamped) {
  EXPECT_EQ(tick_label(2.5, -3), "2") << "expected negative decimals to mean none";
  EXPECT_EQ(tick_label(0.5, 40), "0.500000000000") << "expected at most 12 decimals";
}

// ---- envelope --------------------------------------------------------------------------------

// A deterministic noisy signal: a slow sine plus LCG noise.
std::vector<double> Noisy(std::size_t n) {
  std::vector<double> y(n);
  std::uint64_t s = 12345;
  for (std::size_t i = 0; i < n; ++i) {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    const double noise = static_cast<double>(s >> 11) / 9007199254740992.0 - 0.5;
    y[i] = std::sin(static_cast<double>(i) * 2e-5) + 0.3 * noise;
  }
  return y;
}

std::vector<double> Iota(std::size_t n) {
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = static_cast<double>(i);
  return x;
}

struct Mapping {
  double ax, bx, ay, by;
};

// 1e6 samples on 500 columns (2000 a column), y up: pixel y = 200 - 100 y.
constexpr Mapping kMillion{500.0 / 1e6, 0.5, -100.0, 200.0};

class MillionSamples : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    x_ = new std::vector<double>(Iota(1000000));
    y_ = new std::vector<double>(Noisy(1000000));
    runs_ = new Runs(
        envelope(*x_, *y_, 0.0, 999999.0, kMillion.ax, kMillion.bx, kMillion.ay, kMillion.by));
  }
  static void TearDownTestSuite() {
    delete x_;
    delete y_;
    delete runs_;
  }
  static long PixelColumn(double px) { return static_cast<long>(std::floor(px)); }
  static float Py(double y) { return static_cast<float>(kMillion.ay * y + kMillion.by); }

  static std::vector<double>* x_;
  static std::vector<double>* y_;
  static Runs* runs_;
};
std::vector<double>* MillionSamples::x_ = nullptr;
std::vector<double>* MillionSamples::y_ = nullptr;
Runs* MillionSamples::runs_ = nullptr;

TEST_F(MillionSamples, AreReducedToAtMostFourPointsAPixelColumn) {
  std::map<long, int> per_column;
  for (const Point& p : runs_->points) ++per_column[PixelColumn(p.x)];
  int worst = 0;
  for (const auto& [c, n] : per_column) worst = std::max(worst, n);
  EXPECT_LE(worst, 4) << "expected at most 4 points in any column";
  EXPECT_LE(runs_->points.size(), 4u * 501u)
      << "expected at most 4 points for each of the 500 columns; got " << runs_->points.size();
  EXPECT_GE(per_column.size(), 500u) << "expected every column to have points";
  EXPECT_EQ(runs_->starts, std::vector<std::size_t>{0})
      << "expected one run for a series without NaN";
}

TEST_F(MillionSamples, KeepTheGlobalMinimumAndMaximum) {
  const auto [lo, hi] = std::minmax_element(y_->begin(), y_->end());
  float out_lo = std::numeric_limits<float>::infinity(), out_hi = -out_lo;
  for (const Point& p : runs_->points)
    out_lo = std::min(out_lo, p.y), out_hi = std::max(out_hi, p.y);
  // y up: the data maximum is the smallest pixel y.
  EXPECT_FLOAT_EQ(out_lo, Py(*hi)) << "expected the global maximum " << *hi << " kept";
  EXPECT_FLOAT_EQ(out_hi, Py(*lo)) << "expected the global minimum " << *lo << " kept";
}

TEST_F(MillionSamples, VisitTheMinimumAndMaximumOfEveryColumn) {
  std::map<long, std::pair<float, float>> want;  // column -> (min py, max py) of the input
  for (std::size_t i = 0; i < x_->size(); ++i) {
    const long c = PixelColumn(kMillion.ax * (*x_)[i] + kMillion.bx);
    const float py = Py((*y_)[i]);
    auto [it, fresh] = want.try_emplace(c, py, py);
    if (!fresh) it->second = {std::min(it->second.first, py), std::max(it->second.second, py)};
  }
  std::map<long, std::pair<float, float>> got;
  for (const Point& p : runs_->points) {
    auto [it, fresh] = got.try_emplace(PixelColumn(p.x), p.y, p.y);
    if (!fresh) it->second = {std::min(it->second.first, p.y), std::max(it->second.second, p.y)};
  }
  int wrong = 0;
  for (const auto& [c, mm] : want) {
    const auto it = got.find(c);
    if (it == got.end() || it->second != mm) {
      if (++wrong <= 5)
        ADD_FAILURE() << "column " << c << ": expected min/max py " << mm.first << "/" << mm.second
                      << "; got "
                      << (it == got.end() ? std::string("no points")
                                          : std::to_string(it->second.first) + "/" +
                                                std::to_string(it->second.second));
    }
  }
  EXPECT_EQ(wrong, 0) << "columns whose extremes were lost";
}

TEST_F(MillionSamples, KeepTheirOrderAlongX) {
  for (std::size_t i = 1; i < runs_->points.size(); ++i)
    ASSERT_LE(runs_->points[i - 1].x, runs_->points[i].x)
        << "expected points in the order they occur; point " << i << " goes backwards";
  EXPECT_FLOAT_EQ(runs_->points.front().x, 0.5f) << "expected the first sample kept";
  EXPECT_FLOAT_EQ(runs_->points.back().x, static_cast<float>(kMillion.ax * 999999.0 + 0.5))
      << "expected the last sample kept";
}

TEST_F(MillionSamples, AsBandsGiveOneColumnAPixelCoveringItsSamples) {
  const Bands b =
      bands(*x_, *y_, 0.0, 999999.0, kMillion.ax, kMillion.bx, kMillion.ay, kMillion.by);
  EXPECT_EQ(b.samples, 1000000u) << "expected every sample counted in the window";
  EXPECT_EQ(b.starts, std::vector<std::size_t>{0});
  ASSERT_EQ(b.columns.size(), 501u) << "expected one column for each pixel column 0..500";
  std::map<long, std::pair<float, float>> want;  // column -> (min py, max py) of its samples
  for (std::size_t i = 0; i < x_->size(); ++i) {
    const long c = PixelColumn(kMillion.ax * (*x_)[i] + kMillion.bx);
    const float py = Py((*y_)[i]);
    auto [it, fresh] = want.try_emplace(c, py, py);
    if (!fresh) it->second = {std::min(it->second.first, py), std::max(it->second.second, py)};
  }
  int wrong = 0;
  for (const Column& c : b.columns) {
    const long k = PixelColumn(c.x);
    EXPECT_FLOAT_EQ(c.x, static_cast<float>(k) + 0.5f) << "expected columns at pixel centres";
    const auto& [lo, hi] = want.at(k);
    if ((c.lo > lo || c.hi < hi) && ++wrong <= 5)
      ADD_FAILURE() << "column " << k << ": expected [" << c.lo << ", " << c.hi
                    << "] to cover its samples' [" << lo << ", " << hi << "]";
  }
  EXPECT_EQ(wrong, 0);
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (const Column& c : b.columns) lo = std::min(lo, c.lo), hi = std::max(hi, c.hi);
  const auto [ymin, ymax] = std::minmax_element(y_->begin(), y_->end());
  EXPECT_FLOAT_EQ(lo, Py(*ymax)) << "expected the global maximum kept";
  EXPECT_FLOAT_EQ(hi, Py(*ymin)) << "expected the global minimum kept";
}

TEST(Bands, ColumnCoversItsSamplesAndTheSegmentArrivingFromTheLast) {
  // One pixel a unit: samples 0 and 1 in column 0, 2 and 3 in column 1, 4 in column 3.
  const std::vector<double> x = {0.1, 0.6, 1.2, 1.7, 3.5};
  const std::vector<double> y = {5, 7, 2, 3, 9};
  const Bands b = bands(x, y, 0, 4, 1.0, 0.0, 1.0, 0.0);
  ASSERT_EQ(b.columns.size(), 3u);
  EXPECT_FLOAT_EQ(b.columns[0].x, 0.5f);
  EXPECT_FLOAT_EQ(b.columns[0].lo, 5);
  EXPECT_FLOAT_EQ(b.columns[0].hi, 7);
  EXPECT_FLOAT_EQ(b.columns[1].x, 1.5f);
  EXPECT_FLOAT_EQ(b.columns[1].lo, 2);
  EXPECT_FLOAT_EQ(b.columns[1].hi, 7) << "expected the segment from y 7 included";
  EXPECT_FLOAT_EQ(b.columns[2].x, 3.5f);
  EXPECT_FLOAT_EQ(b.columns[2].lo, 3) << "expected the segment from y 3 included";
  EXPECT_FLOAT_EQ(b.columns[2].hi, 9);
  EXPECT_EQ(b.samples, 5u);
}

TEST(Bands, NanEndsARunAndItsSegment) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<double> x = {0, 1, 2, 3, 4, 5};
  const std::vector<double> y = {1, 2, nan, 8, 9, nan};
  const Bands b = bands(x, y, 0, 5, 1.0, 0.0, 1.0, 0.0);
  ASSERT_EQ(b.starts, (std::vector<std::size_t>{0, 2}));
  ASSERT_EQ(b.columns.size(), 4u);
  EXPECT_FLOAT_EQ(b.columns[2].lo, 8) << "expected no segment across the NaN (from y 2)";
  EXPECT_FLOAT_EQ(b.columns[2].hi, 8);
}

TEST(Bands, EmptyAllNanAndOutOfWindowSeries) {
  EXPECT_TRUE(bands({}, {}, 0, 1, 1, 0, 1, 0).columns.empty());
  const std::vector<double> nans(10, std::numeric_limits<double>::quiet_NaN());
  const Bands b = bands(Iota(10), nans, 0, 9, 1, 0, 1, 0);
  EXPECT_TRUE(b.columns.empty());
  EXPECT_TRUE(b.starts.empty());
  const Bands outside = bands(Iota(10), std::vector<double>(10, 1.0), 20, 30, 1, 0, 1, 0);
  EXPECT_EQ(outside.samples, 0u);
  EXPECT_LE(outside.columns.size(), 1u) << "expected at most the sample next to the window";
}

TEST(CountIn, CountsTheSamplesInTheClosedWindow) {
  const std::vector<double> x = {0, 1, 2, 3, 4};
  EXPECT_EQ(count_in(x, 1, 3), 3u);
  EXPECT_EQ(count_in(x, 0.5, 0.7), 0u);
  EXPECT_EQ(count_in(x, -10, 10), 5u);
  EXPECT_EQ(count_in(x, 5, 9), 0u);
  EXPECT_EQ(count_in({}, 0, 1), 0u);
}

TEST(Envelope, KeepsFirstMinMaxLastOfAColumnInTheirOrder) {
  // Eight samples in one column (x 0..0.7 at 1 pixel per unit): first, max at 2, min at 5,
  // last.
  const std::vector<double> x = {0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7};
  const std::vector<double> y = {5, 6, 9, 4, 3, 1, 2, 7};
  const Runs r = envelope(x, y, 0, 0.7, 1.0, 10.0, 1.0, 0.0);
  std::vector<float> ys;
  for (const Point& p : r.points) ys.push_back(p.y);
  EXPECT_EQ(ys, (std::vector<float>{5, 9, 1, 7}))
      << "expected first, maximum, minimum, last in the order they occur";
}

TEST(Envelope, NanSplitsTheSeriesIntoRuns) {
  std::vector<double> x = Iota(100), y(100, 0.5);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  y[30] = nan;
  for (int i = 60; i < 65; ++i) y[i] = nan;
  const Runs r = envelope(x, y, 0, 99, 1.0, 0.0, -100.0, 100.0);
  ASSERT_EQ(r.starts.size(), 3u) << "expected runs 0..29, 31..59, 65..99";
  const std::vector<std::pair<float, float>> want = {{0, 29}, {31, 59}, {65, 99}};
  for (std::size_t k = 0; k < 3; ++k) {
    const std::size_t b = r.starts[k], e = k + 1 < 3 ? r.starts[k + 1] : r.points.size();
    ASSERT_LT(b, e) << "run " << k << " is empty";
    EXPECT_FLOAT_EQ(r.points[b].x, want[k].first) << "run " << k << " starts elsewhere";
    EXPECT_FLOAT_EQ(r.points[e - 1].x, want[k].second) << "run " << k << " ends elsewhere";
  }
}

TEST(Envelope, NanInsideAColumnSplitsItToo) {
  // Ten samples a column; the NaN at 5 ends the run in the middle of column 0.
  std::vector<double> x = Iota(20), y(20, 1.0);
  y[5] = std::numeric_limits<double>::quiet_NaN();
  const Runs r = envelope(x, y, 0, 19, 0.1, 0.0, 1.0, 0.0);
  ASSERT_EQ(r.starts.size(), 2u);
  EXPECT_FLOAT_EQ(r.points[r.starts[1] - 1].x, 0.4f) << "expected the first run to end at x 4";
  EXPECT_FLOAT_EQ(r.points[r.starts[1]].x, 0.6f) << "expected the second run to start at x 6";
}

TEST(Envelope, LeadingTrailingAndRepeatedNansMakeNoEmptyRuns) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<double> x = Iota(10);
  const std::vector<double> y = {nan, nan, 1, 2, nan, nan, nan, 3, nan, nan};
  const Runs r = envelope(x, y, 0, 9, 1.0, 0.0, 1.0, 0.0);
  ASSERT_EQ(r.starts.size(), 2u) << "expected runs {2, 3} and {7}";
  EXPECT_EQ(r.starts[0], 0u);
  EXPECT_EQ(r.starts[1], 2u);
  EXPECT_EQ(r.points.size(), 3u);
}

TEST(Envelope, InfinityBreaksTheLineLikeNan) {
  const double inf = std::numeric_limits<double>::infinity();
  const Runs r = envelope(Iota(5), {0, 1, inf, 1, 0}, 0, 4, 1.0, 0.0, 1.0, 0.0);
  EXPECT_EQ(r.starts.size(), 2u) << "expected the infinite sample to split the series";
  EXPECT_EQ(r.points.size(), 4u);
}

TEST(Envelope, AllNanGivesNoRuns) {
  const std::vector<double> y(50, std::numeric_limits<double>::quiet_NaN());
  const Runs r = envelope(Iota(50), y, 0, 49, 1.0, 0.0, 1.0, 0.0);
  EXPECT_TRUE(r.points.empty());
  EXPECT_TRUE(r.starts.empty());
}

TEST(Envelope, KeepsTheWindowAndOneSampleOnEitherSide) {
  const Runs r = envelope(Iota(100), std::vector<double>(100, 1.0), 20.0, 40.0, 1.0, 0.0, 1.0, 0.0);
  ASSERT_FALSE(r.points.empty());
  EXPECT_FLOAT_EQ(r.points.front().x, 19.0f) << "expected the sample before the window kept";
  EXPECT_FLOAT_EQ(r.points.back().x, 41.0f) << "expected the sample after the window kept";
  EXPECT_EQ(r.points.size(), 23u) << "expected samples 19..41, one a column";
}

TEST(Envelope, EmptyAndSingleSampleSeries) {
  EXPECT_TRUE(envelope({}, {}, 0, 1, 1, 0, 1, 0).points.empty());
  EXPECT_TRUE(envelope({}, {}, 0, 1, 1, 0, 1, 0).starts.empty());
  const Runs one = envelope({5.0}, {2.0}, 0, 10, 10.0, 1.0, -3.0, 100.0);
  ASSERT_EQ(one.points.size(), 1u);
  EXPECT_EQ(one.starts, std::vector<std::size_t>{0});
  EXPECT_FLOAT_EQ(one.points[0].x, 51.0f);
  EXPECT_FLOAT_EQ(one.points[0].y, 94.0f);
}

TEST(Envelope, UsesTheShorterOfXAndY) {
  const Runs r = envelope(Iota(10), {1, 2, 3}, 0, 9, 1.0, 0.0, 1.0, 0.0);
  EXPECT_EQ(r.points.size(), 3u);
}

TEST(Envelope, HugePixelCoordinatesAreClampedNotOverflowed) {
  const Runs r = envelope({0, 1, 2}, {0, 1e300, 0}, 0, 2, 1.0, 0.0, 1e10, 0.0);
  ASSERT_EQ(r.points.size(), 3u);
  for (const Point& p : r.points) EXPECT_TRUE(std::isfinite(p.y)) << "y " << p.y;
}

}  // namespace
}  // namespace tubeguard::render
