// The closed loop: determinism, the tube and the reference commit, solver failures, events and
// live settings, and detection of sensor and actuator attacks. Runs are kept short (closed-loop
// steps cost milliseconds each).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <sstream>
#include <thread>
#include <utility>
#include <vector>

#include "engine/controller.hpp"
#include "engine/noise.hpp"
#include "engine/session.hpp"
#include "tests/engine/fixtures.hpp"

namespace tubeguard::engine {
namespace {

using testing::attack;
using testing::quadruple_config;
using testing::str;
using testing::tanks_config;
using testing::vec;

std::vector<Sample> run(Session& s, int steps) {
  std::vector<Sample> out;
  out.reserve(static_cast<std::size_t>(steps));
  for (int i = 0; i < steps; ++i) out.push_back(s.step());
  return out;
}

std::vector<Sample> run(const RunConfig& c, int steps) {
  Session s(c);
  return run(s, steps);
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool same_bits(const Vec& a, const Vec& b) {
  return a.size() == b.size() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0;
}

// Every field of two samples (engine::sample_fields) and of every watching detector's reading
// (engine::reading_fields), bit for bit; the message names each field that differs.
::testing::AssertionResult identical(const Sample& a, const Sample& b) {
  std::ostringstream why;
  why.precision(17);  // values one bit apart print apart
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
  for (std::size_t d = 0; d < std::min(a.detectors.size(), b.detectors.size()); ++d)
    for (const ReadingField& f : reading_fields)
      if (!same_bits(f.get(a.detectors[d]), f.get(b.detectors[d])))
        why << "detectors[" << d << "]." << f.name << ": expected " << f.get(a.detectors[d])
            << ", got " << f.get(b.detectors[d]) << "; ";
  // Not a column, so not in the table; a campaign's swept statistics read it.
  for (std::size_t d = 0; d < std::min(a.detectors.size(), b.detectors.size()); ++d)
    if (!same_bits(a.detectors[d].input, b.detectors[d].input))
      why << "detectors[" << d << "].input: expected " << a.detectors[d].input << ", got "
          << b.detectors[d].input << "; ";
  if (why.str().empty()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << why.str();
}

std::vector<long> alarm_steps(const std::vector<Sample>& samples) {
  std::vector<long> out;
  for (const Sample& s : samples)
    if (s.alarm) out.push_back(s.k);
  return out;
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

TEST(Session, SameConfigGivesBitIdenticalSamples) {
  RunConfig c = tanks_config(/*sensor_std=*/0.002, /*seed=*/7);
  c.attacks.push_back(attack(Channel::sensor, 0, 5.0, Ramp{-0.02, -0.3}));
  c.attacks.push_back(attack(Channel::actuator, 0, 10.0, Sine{0.05, 2.0, 0.3}));
  watch_every_residual(c);
  const std::vector<Sample> a = run(c, 150), b = run(c, 150);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) ASSERT_TRUE(identical(a[k], b[k])) << "step " << k;
  ASSERT_EQ(a.back().detectors.size(), 3u) << "expected a reading of every watching detector";
  // The run did exercise noise and both attacks.
  EXPECT_NE(a[30].y[1], a[30].x[1]) << "expected sensor noise on y";
  EXPECT_LT(a[120].sensor_attack[0], 0.0) << "expected the ramp active at k=120";
  EXPECT_NE(a[120].actuator_attack[0], 0.0) << "expected the sine active at k=120";
}

// Runs each config on a thread of its own, all at once, `rounds` times (sessions made, solved
// and ended concurrently), against their solo runs, bit for bit.
void expect_threaded_runs_match_solo(const std::vector<RunConfig>& configs, int steps,
                                     int rounds = 1) {
  std::vector<std::vector<Sample>> solo, threaded(configs.size());
  for (const RunConfig& c : configs) solo.push_back(run(c, steps));
  for (int round = 0; round < rounds; ++round) {
    std::vector<std::thread> threads;
    for (std::size_t i = 0; i < configs.size(); ++i)
      threads.emplace_back([&, i] { threaded[i] = run(configs[i], steps); });
    for (auto& t : threads) t.join();
    for (std::size_t i = 0; i < configs.size(); ++i) {
      ASSERT_EQ(threaded[i].size(), solo[i].size());
      for (std::size_t k = 0; k < solo[i].size(); ++k)
        ASSERT_TRUE(identical(solo[i][k], threaded[i][k]))
            << "round " << round << ", session " << i << ", step " << k;
    }
  }
}

// Ipopt applications with the reentrant KKT solver share nothing mutable: sessions stepped on
// four threads at once give, bit for bit, the samples of their solo runs.
TEST(Session, SessionsSteppedOnSeveralThreadsMatchTheirSoloRuns) {
  std::vector<RunConfig> configs;
  for (int i = 0; i < 4; ++i) {
    RunConfig c = tanks_config(0.002, 30 + i);
    c.controller.solver.linear_solver = SolverConfig::Linear::ldl;
    c.attacks.push_back(
        attack(i % 2 ? Channel::sensor : Channel::actuator, 0, 3.0 + i, Bias{i % 2 ? -0.05 : 0.1}));
    watch_every_residual(c);
    configs.push_back(c);
  }
  expect_threaded_runs_match_solo(configs, 120);
}

// MUMPS is not reentrant: the controller serializes its calls, so MUMPS sessions on several
// threads neither crash the process nor differ from their solo runs (they did both when two
// campaign runners solved with MUMPS at once).
TEST(Session, MumpsSessionsSteppedOnSeveralThreadsMatchTheirSoloRuns) {
  std::vector<RunConfig> configs;
  for (int i = 0; i < 3; ++i) {
    RunConfig c = tanks_config(0.002, 40 + i);
    c.controller.solver.linear_solver = SolverConfig::Linear::mumps;
    c.attacks.push_back(attack(Channel::sensor, 0, 2.0 + i, Bias{-0.05}));
    configs.push_back(c);
  }
  expect_threaded_runs_match_solo(configs, 80, 3);
}

// A campaign runner gives way between Ipopt iterations: the hook is called in every solve,
// and what it does (here it counts and sleeps) changes no number of the run.
TEST(Session, BetweenIterationsHookIsCalledInEverySolveAndChangesNothing) {
  RunConfig c = tanks_config(0.002, 11);
  c.attacks.push_back(attack(Channel::sensor, 0, 2.0, Bias{-0.05}));
  constexpr int kSteps = 40;
  const std::vector<Sample> plain = run(c, kSteps);
  Session s(c);
  long calls = 0;
  s.set_between_iterations([&calls] {
    ++calls;
    std::this_thread::sleep_for(std::chrono::microseconds(50));
  });
  for (int k = 0; k < kSteps; ++k) ASSERT_TRUE(identical(plain[k], s.step())) << "step " << k;
  EXPECT_GE(calls, kSteps) << "expected a call at least before every solve's first iteration";
}

TEST(Session, DifferentNoiseSeedsGiveDifferentRuns) {
  const std::vector<Sample> a = run(tanks_config(0.002, 1), 5), b = run(tanks_config(0.002, 2), 5);
  EXPECT_NE(a[0].y[0], b[0].y[0]) << "expected different measurement noise at k=0";
}

TEST(Session, FirstStepHasNoResidualAndReadsItsOwnMeasurement) {
  RunConfig c = tanks_config(0.002, 3);
  c.plant.x0 = vec({0.3, 0.2});
  Session s(c);
  const Sample& first = s.step();
  EXPECT_EQ(first.k, 0);
  EXPECT_EQ(first.t, 0.0);
  EXPECT_EQ(first.residual, 0.0) << "expected residual 0 at k=0, got " << first.residual;
  EXPECT_TRUE(same_bits(first.ref, first.y))
      << "expected ref == y = " << str(first.y) << " at k=0, got " << str(first.ref);
  EXPECT_EQ(first.cusum, 0.0);
  EXPECT_FALSE(first.alarm);
  EXPECT_FALSE(first.tube_active) << "expected a plain solve (no tube) at k=0";
  EXPECT_EQ(first.slack, 0.0);
  EXPECT_TRUE(same_bits(first.x, vec({0.3, 0.2}))) << "expected x0, got " << str(first.x);
  EXPECT_EQ(s.k(), 1);
  const Sample& second = s.step();
  EXPECT_TRUE(second.tube_active) << "expected the tube active from k=1";
  EXPECT_NEAR(second.t, 0.1, 1e-15);
}

TEST(Session, TimesSolvesOnlyWithTheGivenClock) {
  double now = 0.0;
  Session timed(tanks_config(), [&now] { return now += 2.5; });
  EXPECT_EQ(timed.step().solve_ms, 2.5) << "expected the clock difference around the solve";
  Session untimed(tanks_config());
  EXPECT_EQ(untimed.step().solve_ms, 0.0) << "expected 0 without a clock";
}

TEST(Session, NominalRunStaysInsideTheTubeWithoutAlarms) {
  const RunConfig c = tanks_config();
  const std::vector<Sample> samples = run(c, 300);
  int failures = 0;
  double worst = 0.0;
  for (const Sample& s : samples) {
    if (s.k >= 1) {
      EXPECT_TRUE(s.tube_active) << "k=" << s.k;
      EXPECT_LE(s.residual, c.controller.tube.radius + 1e-6)
          << "k=" << s.k << ": expected residual <= radius " << c.controller.tube.radius << ", got "
          << s.residual;
      worst = std::max(worst, s.residual);
    }
    EXPECT_FALSE(s.alarm) << "k=" << s.k << ": expected no alarm, got one (S=" << s.cusum << ")";
    failures += !s.solver_ok;
  }
  EXPECT_EQ(failures, 0) << "expected every solve to succeed";
  // The run does what it is for: it fills the tanks towards the setpoint.
  EXPECT_GT(samples.back().x[1], 0.5) << "expected tank 2 filling, got " << samples.back().x[1];
  RecordProperty("worst_residual", std::to_string(worst));
}

// ref[k+N] := y*_{N|k}. The plan is not part of the sample, so a shadow controller is fed the
// same initial states and references as the session's; Ipopt being deterministic, it solves
// the same problems, and its plan x(N) at k must be the ref that sample k+N shows.
TEST(Session, ReferenceIsThePlanCommittedHorizonStepsEarlier) {
  RunConfig c = tanks_config(0.002, 11);
  c.plant.x0 = vec({0.5, 0.3});
  const int N = c.controller.horizon, K = 60;
  const std::vector<Sample> samples = run(c, K);

  std::unique_ptr<Plant> plant = make_plant(c.plant);
  Nmpc shadow(*plant, c.controller);
  std::vector<double> refs(static_cast<std::size_t>((N - 1) * 2));
  for (int k = 0; k + N - 1 < K; ++k) {
    double x0[2] = {samples[k].y[0], samples[k].y[1]};
    plant->project(x0);
    const bool tube = k > 0;
    if (tube)
      for (int j = 1; j < N; ++j)
        for (int i = 0; i < 2; ++i) refs[(j - 1) * 2 + i] = samples[k + j].ref[i];
    shadow.solve(x0, tube ? refs.data() : nullptr);
    ASSERT_TRUE(same_bits(shadow.u(0)[0], samples[k].u[0]))
        << "k=" << k << ": the shadow controller diverged from the session (u expected "
        << samples[k].u[0] << ", got " << shadow.u(0)[0] << ")";
    if (k == 0) {
      for (int j = 1; j <= N; ++j)
        for (int i = 0; i < 2; ++i)
          EXPECT_TRUE(same_bits(samples[j].ref[i], shadow.x(j)[i]))
              << "ref[" << j << "][" << i << "]: expected y*_{" << j << "|0} = " << shadow.x(j)[i]
              << ", got " << samples[j].ref[i];
    } else if (k + N < K) {
      for (int i = 0; i < 2; ++i)
        EXPECT_TRUE(same_bits(samples[k + N].ref[i], shadow.x(N)[i]))
            << "ref[" << k + N << "][" << i << "]: expected y*_{N|" << k << "} = " << shadow.x(N)[i]
            << ", got " << samples[k + N].ref[i];
    }
    if (tube) {
      double slack = 0.0;
      for (int j = 1; j < N; ++j) {
        const double d =
            std::hypot(shadow.x(j)[0] - refs[(j - 1) * 2], shadow.x(j)[1] - refs[(j - 1) * 2 + 1]);
        slack += std::max(0.0, d - c.controller.tube.radius);
      }
      EXPECT_NEAR(samples[k].slack, slack, 1e-12) << "k=" << k << ": slack of the applied plan";
    }
  }
  // The residual is the distance of the measurement to that reference.
  for (int k = 1; k < K; ++k)
    EXPECT_DOUBLE_EQ(samples[k].residual, (samples[k].y - samples[k].ref).norm()) << "k=" << k;
}

TEST(Session, SolverFailuresFallBackToAFiniteBoundedPlan) {
  RunConfig c = tanks_config(0.002, 5);
  c.controller.solver.max_iter = 1;
  Session s(c);
  std::vector<Sample> samples;
  ASSERT_NO_THROW(samples = run(s, 100));
  int failures = 0;
  for (const Sample& x : samples) {
    failures += !x.solver_ok;
    ASSERT_TRUE(std::isfinite(x.u[0])) << "k=" << x.k << ": expected a finite u, got " << x.u[0];
    EXPECT_GE(x.u[0], 0.0) << "k=" << x.k;
    EXPECT_LE(x.u[0], 1.0) << "k=" << x.k;
    EXPECT_GE(x.u_applied[0], 0.0) << "k=" << x.k;
    EXPECT_LE(x.u_applied[0], 1.0) << "k=" << x.k;
    for (int i = 0; i < 2; ++i) {
      EXPECT_TRUE(std::isfinite(x.x[i])) << "k=" << x.k;
      EXPECT_TRUE(std::isfinite(x.ref[i])) << "k=" << x.k;
    }
    EXPECT_TRUE(std::isfinite(x.residual)) << "k=" << x.k;
    EXPECT_TRUE(std::isfinite(x.slack)) << "k=" << x.k;
  }
  EXPECT_GT(failures, 50) << "expected most solves to fail with max_iter=1, got " << failures
                          << " failures in 100";
}

TEST(Session, EventsApplyAtTheFirstStepAtOrAfterTheirTime) {
  RunConfig c = tanks_config();
  // Given out of order: the session sorts them by time.
  c.events.push_back({1.5, {{Param::detector_threshold, -1.0}}});
  c.events.push_back({1.0, {{Param::tube_radius, 0.05}, {Param::setpoint, vec({0.5, 0.5})}}});
  c.events.push_back({0.25, {{Param::detector_delta, 0.02}}});
  c.events.push_back({2.0 + 5e-10, {{Param::terminal_weight, 3.0}}});  // within tolerance of k=20
  Session s(c);
  for (long k = 0; k < 22; ++k) {
    const Sample& x = s.step();
    const RunConfig& now = s.config();
    const double radius = k >= 10 ? 0.05 : 0.01;
    EXPECT_EQ(now.controller.tube.radius, radius)
        << "k=" << k << ": expected radius " << radius << ", got " << now.controller.tube.radius;
    const double sp = k >= 10 ? 0.5 : 0.8;
    EXPECT_EQ(x.setpoint[0], sp) << "k=" << k << ": expected setpoint " << sp << ", got "
                                 << x.setpoint[0];
    const double delta = k >= 3 ? 0.02 : 0.01;
    EXPECT_EQ(now.detector.delta, delta) << "k=" << k;
    const double threshold = k >= 15 ? -1.0 : 0.1;
    EXPECT_EQ(now.detector.threshold, threshold) << "k=" << k;
    EXPECT_EQ(x.alarm, k >= 15) << "k=" << k << ": expected alarms exactly from k=15 (t=1.5)";
    const double w = k >= 20 ? 3.0 : 10.0;
    EXPECT_EQ(now.controller.terminal_weight, w) << "k=" << k;
  }
}

TEST(Session, LiveSettingsApplyFromTheNextStep) {
  RunConfig c = tanks_config(0.0, 21);
  c.plant.x0 = vec({0.8, 0.8});
  Session s(c);
  Gaussian draws(21);  // noise is drawn every step, whatever its size
  auto next_noise = [&] { return std::array<double, 2>{draws.next(), draws.next()}; };
  for (int k = 0; k < 5; ++k) {
    const Sample& x = s.step();
    next_noise();
    EXPECT_FALSE(x.alarm);
    EXPECT_TRUE(same_bits(x.y, x.x)) << "k=" << k << ": expected y == x without noise";
  }
  s.apply({Param::detector_threshold, -1.0});
  EXPECT_TRUE(s.step().alarm) << "expected an alarm right after threshold := -1";
  next_noise();
  s.apply({Param::detector_threshold, 0.1});
  s.apply({Param::tube_enabled, false});
  {
    const Sample& x = s.step();
    next_noise();
    EXPECT_FALSE(x.alarm);
    EXPECT_FALSE(x.tube_active) << "expected the tube off after tube_enabled := false";
    EXPECT_EQ(x.slack, 0.0);
  }
  s.apply({Param::tube_enabled, true});
  s.apply({Param::setpoint, vec({0.6, 0.6})});
  s.apply({Param::noise_sensor_std, vec({0.01, 0.02})});
  for (int k = 0; k < 5; ++k) {
    const Sample& x = s.step();
    const auto g = next_noise();
    EXPECT_TRUE(x.tube_active) << "k=" << x.k;
    EXPECT_EQ(x.setpoint[0], 0.6) << "k=" << x.k;
    EXPECT_NEAR(x.y[0] - x.x[0], 0.01 * g[0], 1e-15)
        << "k=" << x.k << ": expected the draw of step k, unshifted by the earlier zero std";
    EXPECT_NEAR(x.y[1] - x.x[1], 0.02 * g[1], 1e-15) << "k=" << x.k;
  }
  EXPECT_EQ(s.config().controller.setpoint[1], 0.6);
  EXPECT_EQ(s.config().noise.sensor_std[1], 0.02);
}

TEST(Session, AttacksOnOneChannelAddUpAndTheActuatorSaturates) {
  RunConfig c = tanks_config();
  c.plant.x0 = vec({0.8, 0.8});
  c.attacks.push_back(attack(Channel::sensor, 1, 0.0, Bias{0.05}));
  c.attacks.push_back(attack(Channel::sensor, 1, 0.2, Bias{-0.02}));
  c.attacks.push_back(attack(Channel::actuator, 0, 0.0, Bias{5.0}, 0.2));
  Session s(c);
  for (long k = 0; k < 4; ++k) {
    const Sample& x = s.step();
    const double sensor = k >= 2 ? 0.05 - 0.02 : 0.05;
    EXPECT_DOUBLE_EQ(x.sensor_attack[1], sensor) << "k=" << k;
    EXPECT_EQ(x.sensor_attack[0], 0.0) << "k=" << k;
    EXPECT_DOUBLE_EQ(x.y[1], x.x[1] + sensor) << "k=" << k;
    if (k < 2) {
      EXPECT_EQ(x.actuator_attack[0], 5.0) << "k=" << k;
      EXPECT_EQ(x.u_applied[0], 1.0)
          << "k=" << k << ": expected u saturated at 1, got " << x.u_applied[0];
    } else {
      EXPECT_EQ(x.actuator_attack[0], 0.0) << "k=" << k;
      EXPECT_EQ(x.u_applied[0], x.u[0]) << "k=" << k;
    }
  }
  const std::size_t idx = s.add_attack(attack(Channel::actuator, 0, 0.0, Scale{0.0}));
  EXPECT_EQ(idx, 3u);
  EXPECT_EQ(s.attacks().size(), 4u);
  const Sample& x = s.step();
  EXPECT_DOUBLE_EQ(x.actuator_attack[0], -x.u[0]) << "expected scale 0 to cancel u";
  EXPECT_EQ(x.u_applied[0], 0.0);
}

TEST(Session, SensorReplayReadsTheRecordedCleanValuesInALoop) {
  RunConfig c = tanks_config();
  c.plant.x0 = vec({0.2, 0.1});
  // Record t in [0, 0.3) (steps 0, 1, 2), play back from t = 0.5 (step 5).
  c.attacks.push_back(attack(Channel::sensor, 0, 0.5, Replay{0.0, 0.3}));
  const std::vector<Sample> samples = run(c, 12);
  for (long k = 0; k < 5; ++k) {
    EXPECT_EQ(samples[k].sensor_attack[0], 0.0) << "k=" << k;
    EXPECT_EQ(samples[k].y[0], samples[k].x[0]) << "k=" << k;
  }
  for (long k = 5; k < 12; ++k) {
    const long played = (k - 5) % 3;
    EXPECT_DOUBLE_EQ(samples[k].y[0], samples[played].x[0])
        << "k=" << k << ": expected the clean reading of step " << played;
    EXPECT_EQ(samples[k].y[1], samples[k].x[1]) << "k=" << k << ": the other sensor is clean";
  }
}

TEST(Session, SensorScaleReadsFactorTimesTheNoisyCleanValue) {
  RunConfig c = tanks_config(0.002, 13);
  c.plant.x0 = vec({0.4, 0.3});
  c.attacks.push_back(attack(Channel::sensor, 1, 0.0, Scale{2.0}));
  Gaussian draws(13);
  Session s(c);
  for (long k = 0; k < 3; ++k) {
    const Sample& x = s.step();
    const double n0 = draws.next(), n1 = draws.next();
    EXPECT_NEAR(x.y[0], x.x[0] + 0.002 * n0, 1e-15) << "k=" << k;
    EXPECT_NEAR(x.y[1], 2.0 * (x.x[1] + 0.002 * n1), 1e-15) << "k=" << k;
  }
}

TEST(Session, SensorBiasAttackIsDetectedWithinSecondsAndNotBefore) {
  RunConfig c = tanks_config(0.002, 7);
  c.attacks.push_back(attack(Channel::sensor, 1, 5.0, Bias{0.05}));
  const std::vector<Sample> samples = run(c, 80);
  const std::vector<long> alarms = alarm_steps(samples);
  ASSERT_FALSE(alarms.empty()) << "expected an alarm after the attack at t=5 s, got none";
  EXPECT_GE(alarms.front(), 50) << "expected no alarm before t=5 s, got one at k="
                                << alarms.front();
  EXPECT_LT(alarms.front(), 80) << "expected an alarm within 3 s of the attack";
  RecordProperty("first_alarm_k", std::to_string(alarms.front()));
}

TEST(Session, ActuatorBiasAttackIsDetected) {
  RunConfig c = tanks_config(0.002, 8);
  c.attacks.push_back(attack(Channel::actuator, 0, 5.0, Bias{0.3}));
  const std::vector<Sample> samples = run(c, 90);
  const std::vector<long> alarms = alarm_steps(samples);
  ASSERT_FALSE(alarms.empty()) << "expected an alarm after the actuator attack at t=5 s, got none";
  EXPECT_GE(alarms.front(), 50) << "expected no alarm before t=5 s, got one at k="
                                << alarms.front();
  EXPECT_LT(alarms.front(), 90) << "expected an alarm within 4 s of the attack";
  RecordProperty("first_alarm_k", std::to_string(alarms.front()));
}

TEST(Session, PlainMpcReportsNoTubeSlack) {
  RunConfig c = tanks_config(0.002, 9);
  c.controller.tube.enabled = false;
  const std::vector<Sample> samples = run(c, 40);
  for (const Sample& s : samples) {
    EXPECT_FALSE(s.tube_active) << "k=" << s.k;
    EXPECT_EQ(s.slack, 0.0) << "k=" << s.k << ": expected no slack with the tube off, got "
                            << s.slack;
    EXPECT_TRUE(std::isfinite(s.residual)) << "k=" << s.k;
  }
}

TEST(Session, BoundedHistoryReplaysTheSameAsUnboundedWithinItsWindow) {
  RunConfig unbounded = tanks_config(0.002, 5);
  // Record t in [6, 7) and play it back from t = 8: inside the last 30 steps at every step.
  unbounded.attacks.push_back(attack(Channel::sensor, 0, 8.0, Replay{6.0, 7.0}));
  RunConfig bounded = unbounded;
  bounded.history_limit = 30;
  Session a(unbounded), b(bounded);
  for (int k = 0; k < 100; ++k) {
    const Sample& sa = a.step();
    const Sample& sb = b.step();
    ASSERT_EQ(sa.y[0], sb.y[0]) << "k=" << k << ": bounding the history changed the replay";
    ASSERT_EQ(sa.u[0], sb.u[0]) << "k=" << k;
  }
  EXPECT_EQ(a.history_first_step(), 0);
  EXPECT_GE(b.history_first_step(), 100 - 2 * 30) << "old clean values were not dropped";
  EXPECT_LE(b.history_first_step(), 100 - 30) << "values inside the limit were dropped";
}

// ---- fewer outputs than states: the quadruple tank -----------------------------------------

TEST(SessionOfFewerOutputsThanStates, SamplesHoldStatesOutputsAndInputsEachAtTheirSize) {
  RunConfig c = quadruple_config(/*sensor_std=*/0.002);
  c.attacks.push_back(attack(Channel::sensor, 1, 2.0, Bias{-0.05}));
  c.attacks.push_back(attack(Channel::actuator, 1, 2.0, Bias{0.05}));
  const std::vector<Sample> samples = run(c, 8);
  for (const Sample& s : samples) {
    EXPECT_EQ(s.x.size(), 4) << "k=" << s.k;
    for (const Vec* v : {&s.y, &s.ref, &s.setpoint, &s.sensor_attack})
      EXPECT_EQ(v->size(), 2) << "k=" << s.k;
    for (const Vec* v : {&s.u, &s.u_applied, &s.actuator_attack})
      EXPECT_EQ(v->size(), 2) << "k=" << s.k;
  }
  const Sample& s = samples.back();
  EXPECT_EQ(s.sensor_attack[1], -0.05);
  EXPECT_NE(s.y[1], s.x[1]) << "expected tank 2's reading deceived";
  EXPECT_EQ(s.actuator_attack[1], 0.05);
  EXPECT_DOUBLE_EQ(s.residual, (s.y - s.ref).norm()) << "expected the residual over the outputs";
}

TEST(SessionOfFewerOutputsThanStates, UnmeasuredStatesStartFromTheControllersOwnPrediction) {
  RunConfig c = quadruple_config(/*sensor_std=*/0.002);
  c.plant.x0 = vec({0.6, 0.6, 0.05, 0.09});  // off the steady state: the upper tanks move
  Session session(c);
  session.step();
  const Nmpc& nmpc = session.controller();
  // k = 0: the measured levels from y_0, the others from the document's x0.
  EXPECT_EQ(nmpc.x(0)[2], 0.05);
  EXPECT_EQ(nmpc.x(0)[3], 0.09);
  for (int k = 1; k < 6; ++k) {
    const double predicted[4] = {nmpc.x(1)[0], nmpc.x(1)[1], nmpc.x(1)[2], nmpc.x(1)[3]};
    const Sample& s = session.step();
    EXPECT_EQ(nmpc.x(0)[0], std::max(s.y[0], 0.0)) << "k=" << k << ": h1 from the measurement";
    EXPECT_EQ(nmpc.x(0)[1], std::max(s.y[1], 0.0)) << "k=" << k << ": h2 from the measurement";
    EXPECT_EQ(nmpc.x(0)[2], predicted[2]) << "k=" << k << ": h3 from x*_{1|k-1}";
    EXPECT_EQ(nmpc.x(0)[3], predicted[3]) << "k=" << k << ": h4 from x*_{1|k-1}";
    EXPECT_NE(nmpc.x(0)[0], predicted[0]) << "k=" << k << ": expected the noisy reading, not h1's";
    // The model is the plant away from empty: the prediction is the true level to solver
    // tolerance.
    EXPECT_NEAR(nmpc.x(0)[2], s.x[2], 1e-6) << "k=" << k;
    EXPECT_NEAR(nmpc.x(0)[3], s.x[3], 1e-6) << "k=" << k;
  }
}

TEST(SessionOfFewerOutputsThanStates, ReferenceIsThePlannedOutputsNotTheStates) {
  const RunConfig c = quadruple_config();
  Session session(c);
  const int N = c.controller.horizon;
  session.step();
  // ref[1..N] from the first plan's outputs, h1 and h2 of x*_{j|0}.
  std::vector<std::array<double, 2>> planned;
  for (int j = 1; j <= N; ++j)
    planned.push_back({session.controller().x(j)[0], session.controller().x(j)[1]});
  for (int k = 1; k <= 3; ++k) {
    const Sample& s = session.step();
    ASSERT_EQ(s.ref.size(), 2);
    EXPECT_EQ(s.ref[0], planned[k - 1][0]) << "k=" << k;
    EXPECT_EQ(s.ref[1], planned[k - 1][1]) << "k=" << k;
  }
}

TEST(SessionOfFewerOutputsThanStates, RefusesAnAttackOnAStateThatIsNotMeasured) {
  RunConfig c = quadruple_config();
  c.attacks.push_back(attack(Channel::sensor, 2, 0.0, Bias{0.1}));
  EXPECT_THROW(Session{c}, std::invalid_argument);
  Session session(quadruple_config());
  EXPECT_THROW(session.add_attack(attack(Channel::sensor, 2, 0.0, Bias{0.1})),
               std::invalid_argument);
  EXPECT_THROW(session.add_attack(attack(Channel::actuator, 2, 0.0, Bias{0.1})),
               std::invalid_argument);
  EXPECT_EQ(session.add_attack(attack(Channel::actuator, 1, 0.0, Bias{0.1})), 0u);
}

TEST(SessionOfFewerOutputsThanStates, RefusesAConfigurationSizedForTheWrongPlant) {
  RunConfig c = quadruple_config();
  c.controller.Q = vec({1.0, 1.0, 1.0, 1.0});  // per state, not per output
  EXPECT_THROW(Session{c}, std::invalid_argument);
  c = quadruple_config();
  c.plant.x0 = vec({0.6, 0.6});  // per output, not per state
  EXPECT_THROW(Session{c}, std::invalid_argument);
}

}  // namespace
}  // namespace tubeguard::engine
