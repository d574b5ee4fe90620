// A plant outside the process (Session::step_external, Session::miss): a session fed the clean
// measurements and states of a simulated run is that run, bit for bit, attacks, noise, watching
// detectors and filter included; a miss holds the statistics and keeps the reference buffer
// whole; a checkpoint of an external session steps on as the saved one would.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "engine/session.hpp"
#include "tests/engine/fixtures.hpp"

namespace tubeguard::engine {
namespace {

using testing::attack;
using testing::quadruple_config;
using testing::tanks_config;
using testing::vec;

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Every field of two samples (engine::sample_fields) and of every watching detector's reading
// (engine::reading_fields, and its input), bit for bit; the message names each one that differs.
::testing::AssertionResult identical(const Sample& a, const Sample& b) {
  std::ostringstream why;
  why.precision(17);
  for (const SampleField& f : sample_fields) {
    if (f.size(a) != f.size(b)) {
      why << f.name << ": expected " << f.size(a) << " values, got " << f.size(b) << "; ";
      continue;
    }
    for (int i = 0; i < f.size(a); ++i)
      if (!same_bits(f.get(a, i), f.get(b, i)))
        why << f.name << (f.vector() ? "[" + std::to_string(i) + "]" : "") << ": expected "
            << f.get(a, i) << ", got " << f.get(b, i) << "; ";
  }
  if (a.detectors.size() != b.detectors.size())
    why << "detectors: expected " << a.detectors.size() << " readings, got " << b.detectors.size()
        << "; ";
  for (std::size_t d = 0; d < std::min(a.detectors.size(), b.detectors.size()); ++d) {
    for (const ReadingField& f : reading_fields)
      if (!same_bits(f.get(a.detectors[d]), f.get(b.detectors[d])))
        why << "detectors[" << d << "]." << f.name << ": expected " << f.get(a.detectors[d])
            << ", got " << f.get(b.detectors[d]) << "; ";
    if (!same_bits(a.detectors[d].input, b.detectors[d].input))
      why << "detectors[" << d << "].input: expected " << a.detectors[d].input << ", got "
          << b.detectors[d].input << "; ";
  }
  if (why.str().empty()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << why.str();
}

// A watching detector of every residual, so that the comparisons include their readings.
void watch_every_residual(RunConfig& c) {
  using R = DetectorSpec::Residual;
  for (const auto& [name, residual] :
       {std::pair{"tube", R::tube}, std::pair{"one_step", R::one_step},
        std::pair{"observer", R::observer}}) {
    DetectorSpec d;
    d.name = name;
    d.residual = residual;
    d.type = residual == R::observer ? DetectorSpec::Type::chi2 : DetectorSpec::Type::cusum;
    d.threshold = residual == R::observer ? 30.0 : 0.05;
    c.detectors.push_back(d);
  }
}

// The clean measurement (before any sensor attack, noise included) of the step a simulated
// session just ran: the first ny values of its last history row.
std::vector<double> clean_y(const Session& s) {
  std::vector<double> rows;
  s.history_rows(s.k() - 1, rows);
  const int ny = s.plant().ny();
  EXPECT_EQ(rows.size(), static_cast<std::size_t>(s.history_width()));
  return {rows.begin(), rows.begin() + ny};
}

// Steps a simulated session and an external one made from the same configuration, the latter on
// the former's clean measurements and true states, and expects the same samples.
void expect_external_is_the_simulated_run(const RunConfig& c, int steps,
                                          std::vector<Sample>* out = nullptr) {
  Session simulated(c), external(c);
  for (int k = 0; k < steps; ++k) {
    const Sample a = simulated.step();
    const std::vector<double> y = clean_y(simulated);
    const Sample& b = external.step_external(y.data(), a.x.data());
    ASSERT_TRUE(identical(a, b)) << "step " << k;
    if (out) out->push_back(a);
  }
  EXPECT_EQ(external.k(), simulated.k());
}

TEST(ExternalStep, MeasurementsOfASimulatedRunGiveItsSamplesBitForBit) {
  RunConfig c = tanks_config(/*sensor_std=*/0.002, /*seed=*/11);
  ASSERT_TRUE(c.controller.tube.enabled);
  std::vector<Sample> samples;
  expect_external_is_the_simulated_run(c, 300, &samples);
  ASSERT_EQ(samples.size(), 300u);
  EXPECT_NE(samples[100].y[0], samples[100].x[0]) << "expected sensor noise on y";
  EXPECT_TRUE(samples[100].tube_active);
}

// A sensor attack falsifies the received y as it falsifies the simulated one; an actuator attack
// the input answered; the watching detectors read the same.
TEST(ExternalStep, AttacksOnAReceivedMeasurementGiveTheSimulatedRunsSamples) {
  RunConfig c = tanks_config(0.002, 5);
  c.attacks.push_back(attack(Channel::sensor, 0, 8.0, Ramp{-0.02, -0.3}));
  c.attacks.push_back(attack(Channel::actuator, 0, 20.0, Bias{0.05}, 24.0));
  watch_every_residual(c);
  std::vector<Sample> samples;
  expect_external_is_the_simulated_run(c, 300, &samples);
  ASSERT_EQ(samples.size(), 300u);
  long alarms = 0;
  for (const Sample& s : samples) alarms += s.alarm;
  EXPECT_GT(alarms, 0) << "expected the ramp to raise an alarm";
  EXPECT_LT(samples[150].sensor_attack[0], 0.0) << "expected the ramp active at k = 150";
  EXPECT_NE(samples[220].actuator_attack[0], 0.0) << "expected the bias active at k = 220";
}

TEST(ExternalStep, AControllerFilterGivesTheSimulatedRunsSamples) {
  RunConfig c = quadruple_config(0.002, 3);
  c.controller.estimator.type = EstimatorConfig::Type::ekf;
  c.attacks.push_back(attack(Channel::sensor, 1, 10.0, Bias{0.05}));
  expect_external_is_the_simulated_run(c, 60);
}

// Without x_true the sample's x is what the controller believes: the measured states read from
// y (projected into the plant's domain), the others its own prediction (x0 at k = 0).
TEST(ExternalStep, WithoutTheTrueStateTheSampleShowsTheControllersEstimate) {
  RunConfig c = quadruple_config();
  Session s(c);
  const Plant& p = s.plant();
  ASSERT_EQ(p.nx(), 4);
  ASSERT_EQ(p.ny(), 2);
  const double y0[] = {0.61, 0.59};
  const Sample& a = s.step_external(y0, nullptr);
  ASSERT_EQ(a.x.size(), 4);
  ASSERT_TRUE(a.x.allFinite());
  EXPECT_EQ(a.x[p.measured(0)], 0.61);
  EXPECT_EQ(a.x[p.measured(1)], 0.59);
  for (int i = 0; i < 4; ++i) {
    if (i != p.measured(0) && i != p.measured(1)) {
      EXPECT_EQ(a.x[i], c.plant.x0[i]) << "state " << i << " at k = 0";
    }
  }
  // A level below the tank's bottom is read, then clamped to the plant's domain (h >= 0).
  const double y1[] = {-0.2, 0.6};
  const Sample& b = s.step_external(y1, nullptr);
  ASSERT_TRUE(b.x.allFinite());
  EXPECT_EQ(b.x[p.measured(0)], 0.0);
  EXPECT_EQ(b.x[p.measured(1)], 0.6);
  EXPECT_EQ(b.y[0], -0.2) << "y is what was received";
  EXPECT_TRUE(b.solver_ok);
}

// A closed loop with a plant the test steps itself (no noise): its measurement, or a miss where
// the plant applies the input held.
struct Loop {
  RunConfig config;
  Session session;
  std::unique_ptr<Plant> plant;
  Vec x;
  std::vector<Sample> samples;

  explicit Loop(const RunConfig& c)
      : config(c), session(c), plant(make_plant(c.plant)), x(c.plant.x0) {}
  void apply(const Sample& s) {
    Vec next(x.size());
    plant->true_step(x.data(), s.u_applied.data(), next.data());
    x = next;
    samples.push_back(s);
  }
  const Sample& measure() {
    double y[kMaxDim];
    plant->true_output(x.data(), y);
    apply(session.step_external(y, x.data()));
    return samples.back();
  }
  const Sample& miss(const std::vector<double>& hold) {
    apply(session.miss(hold.data()));
    return samples.back();
  }
};

TEST(ExternalStep, AMissHoldsTheInputAndTheStatisticsAndRaisesNoAlarm) {
  RunConfig c = tanks_config(0.002);  // the observer's chi2 needs a sensor_std
  watch_every_residual(c);
  Loop loop(c);
  for (int i = 0; i < 40; ++i) loop.measure();
  const Sample before = loop.samples.back();
  const long k = loop.session.k();
  const Sample& m = loop.miss({2.5});  // beyond u's upper bound 1
  EXPECT_EQ(loop.session.k(), k + 1);
  EXPECT_EQ(m.k, k);
  EXPECT_TRUE(m.missed);
  EXPECT_FALSE(m.alarm);
  EXPECT_EQ(m.cusum, before.cusum) << "the primary statistic holds";
  EXPECT_EQ(m.residual, 0.0);
  ASSERT_EQ(m.detectors.size(), before.detectors.size());
  for (std::size_t d = 0; d < m.detectors.size(); ++d) {
    EXPECT_EQ(m.detectors[d].statistic, before.detectors[d].statistic) << "detector " << d;
    EXPECT_FALSE(m.detectors[d].alarm) << "detector " << d;
  }
  ASSERT_EQ(m.u_applied.size(), 1);
  EXPECT_EQ(m.u[0], 2.5) << "u is the input held";
  EXPECT_EQ(m.u_applied[0], 1.0) << "u_applied is it saturated";
  EXPECT_TRUE(m.x.allFinite());
  EXPECT_TRUE(m.y.allFinite());
  EXPECT_EQ(m.iterations, 0) << "nothing is solved";
  EXPECT_FALSE(before.missed);
}

// The end the miss did not solve for repeats the one before, so that the steps after it find
// every reference they need: ref[m+N] = ref[m+N-1], and every solve succeeds.
TEST(ExternalStep, AMissKeepsTheReferenceBufferWhole) {
  RunConfig c = tanks_config();
  c.plant.x0 = vec({0.8, 0.8});  // at the setpoint, so that the loop has something to hold
  const int N = c.controller.horizon;
  Loop loop(c);
  for (int i = 0; i < 30; ++i) loop.measure();
  const long m = loop.session.k();
  const std::vector<double> hold(loop.samples.back().u_applied.begin(),
                                 loop.samples.back().u_applied.end());
  loop.miss(hold);
  loop.miss(hold);
  for (int i = 0; i < N + 10; ++i) {
    const Sample& s = loop.measure();
    EXPECT_TRUE(s.solver_ok) << "step " << s.k;
    EXPECT_TRUE(s.tube_active) << "step " << s.k;
    EXPECT_FALSE(s.missed) << "step " << s.k;
  }
  const auto at = [&](long k) -> const Sample& {
    return loop.samples[static_cast<std::size_t>(k)];
  };
  ASSERT_TRUE(at(m).missed && at(m + 1).missed);
  for (int i = 0; i < at(m + N).ref.size(); ++i) {
    EXPECT_EQ(at(m + N).ref[i], at(m + N - 1).ref[i]) << "ref[m+N][" << i << "]";
    EXPECT_EQ(at(m + N + 1).ref[i], at(m + N - 1).ref[i]) << "ref[m+N+1][" << i << "]";
  }
  // And the loop still tracks its setpoint after the misses.
  const Sample& last = loop.samples.back();
  for (int i = 0; i < last.y.size(); ++i) EXPECT_NEAR(last.y[i], 0.8, 0.01) << "y[" << i << "]";
}

TEST(ExternalStep, AMissAtTheFirstStepIsRefused) {
  Session s(tanks_config());
  const double hold[] = {0.1};
  EXPECT_THROW(s.miss(hold), std::logic_error);
  EXPECT_EQ(s.k(), 0);
  const double y[] = {0.0, 0.0};
  EXPECT_EQ(s.step_external(y, nullptr).k, 0) << "the session is still usable";
  EXPECT_EQ(s.k(), 1);
}

// An external session's checkpoint, with misses before it: the restored one answers the same
// measurements as the saved one, bit for bit.
TEST(ExternalStep, ACheckpointOfAnExternalSessionStepsOnBitForBit) {
  RunConfig c = tanks_config(0.002);
  c.attacks.push_back(attack(Channel::sensor, 1, 3.0, Bias{-0.05}));
  watch_every_residual(c);
  Loop loop(c);
  for (int i = 0; i < 35; ++i) loop.measure();
  loop.miss({0.2});
  for (int i = 0; i < 5; ++i) loop.measure();
  const std::vector<unsigned char> bytes = loop.session.save();
  std::vector<double> history;
  loop.session.history_rows(0, history);
  const Vec x_saved = loop.x;

  Session restored(c);
  restored.restore(bytes, history);
  ASSERT_EQ(restored.k(), loop.session.k());
  const std::size_t from = loop.samples.size();
  for (int i = 0; i < 40; ++i) {
    if (i == 10) {
      loop.miss({0.4});
    } else {
      loop.measure();
    }
  }
  // The same measurements (and misses) to the restored session.
  std::unique_ptr<Plant> plant = make_plant(c.plant);
  Vec x = x_saved;
  for (std::size_t i = from; i < loop.samples.size(); ++i) {
    const Sample& want = loop.samples[i];
    const double hold[] = {0.4};
    double y[kMaxDim];
    plant->true_output(x.data(), y);
    const Sample& got = want.missed ? restored.miss(hold) : restored.step_external(y, x.data());
    ASSERT_TRUE(identical(want, got)) << "step " << want.k;
    Vec next(x.size());
    plant->true_step(x.data(), got.u_applied.data(), next.data());
    x = next;
  }
  EXPECT_TRUE(restored.save() == loop.session.save());
}

}  // namespace
}  // namespace tubeguard::engine
