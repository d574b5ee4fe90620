// The channel between plant and controller (engine/channel.hpp): what a path delivers, and what
// the loop does with a lost, late or withheld packet on either path.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "engine/channel.hpp"
#include "engine/session.hpp"
#include "tests/engine/fixtures.hpp"

namespace tubeguard::engine {
namespace {

using testing::attack;
using testing::quadruple_config;
using testing::tanks_config;

std::vector<Sample> run(RunConfig c, long steps) {
  Session s(std::move(c));
  std::vector<Sample> out;
  while (s.k() < steps) out.push_back(s.step());
  return out;
}

long step_of(double t) { return std::lround(t / 0.1); }

TEST(ChannelPath, DeliversTheNewestArrivedAndDropsOlderOnes) {
  ChannelPath p(1);
  double v = 0.0;
  auto send = [&](long k, bool lost, int delay) {
    v = static_cast<double>(k);
    p.send(k, &v, {lost, delay});
  };
  send(0, false, 0);
  EXPECT_TRUE(p.deliver(0));
  EXPECT_EQ(p.held_step(), 0);
  EXPECT_EQ(p.age(0), 0);
  send(1, false, 3);  // arrives at 4
  EXPECT_FALSE(p.deliver(1));
  EXPECT_EQ(p.age(1), 1);
  send(2, false, 1);  // arrives at 3, before the one sent at 1
  EXPECT_FALSE(p.deliver(2));
  send(3, true, 0);
  EXPECT_TRUE(p.deliver(3));
  EXPECT_EQ(p.held_step(), 2);
  EXPECT_EQ(p.held()[0], 2.0);
  EXPECT_EQ(p.age(3), 1);
  send(4, false, 5);
  EXPECT_FALSE(p.deliver(4)) << "the packet of step 1 arrives older than the one held";
  EXPECT_EQ(p.held_step(), 2);
  ChannelPath never(1);
  EXPECT_EQ(never.age(5), 6);
  EXPECT_EQ(never.held_step(), -1);
}

TEST(Channel, WithoutChannelEffectsEveryPacketIsFresh) {
  RunConfig c = tanks_config(0.002);
  c.attacks.push_back(attack(Channel::sensor, 0, 5.0, Ramp{-0.02, -0.8}));
  for (const Sample& s : run(c, 150)) {
    EXPECT_EQ(s.y_age, 0);
    EXPECT_FALSE(s.y_lost);
    EXPECT_EQ(s.u_age, 0);
    EXPECT_FALSE(s.u_lost);
  }
}

TEST(Channel, ASensorDosHoldsTheLastMeasurementAndTheStatistic) {
  RunConfig c = tanks_config(0.002);
  c.attacks.push_back(attack(Channel::sensor, 0, 5.0, Dos{}, 8.0));
  const std::vector<Sample> s = run(c, 120);
  const long a = step_of(5.0), b = step_of(8.0);
  for (long k = 0; k < 120; ++k) {
    const Sample& x = s[static_cast<std::size_t>(k)];
    const bool in = k >= a && k < b;
    EXPECT_EQ(x.y_lost, in) << "k = " << k;
    EXPECT_EQ(x.y_age, in ? k - a + 1 : 0) << "k = " << k;
    EXPECT_EQ(x.attacks_active, in ? 1 : 0);
    if (!in) continue;
    EXPECT_EQ(x.residual, 0.0);
    EXPECT_FALSE(x.alarm);
    EXPECT_EQ(x.cusum, s[static_cast<std::size_t>(a - 1)].cusum) << "held through the DoS";
    for (int i = 0; i < 2; ++i) EXPECT_EQ(x.y[i], s[static_cast<std::size_t>(a - 1)].y[i]);
  }
  EXPECT_FALSE(s[static_cast<std::size_t>(b)].y_lost);
  for (const Sample& x : s) EXPECT_TRUE(x.x.allFinite() && x.u.allFinite());
}

// Without noise the tanks' measurement is the level itself, so a late one is x of its step.
TEST(Channel, AConstantSensorDelayDeliversEachMeasurementDStepsLateAndJudgesIt) {
  constexpr int d = 4;
  RunConfig c = tanks_config();
  c.attacks.push_back(attack(Channel::sensor, 0, 3.0, Delay{d, d}));
  const std::vector<Sample> s = run(c, 200);
  const long a = step_of(3.0);
  for (long k = a; k < 200; ++k) {
    const Sample& x = s[static_cast<std::size_t>(k)];
    if (k < a + d) {
      EXPECT_TRUE(x.y_lost) << "k = " << k;
      EXPECT_EQ(x.y_age, k - a + 1);
      continue;
    }
    EXPECT_FALSE(x.y_lost) << "k = " << k;
    EXPECT_EQ(x.y_age, d);
    const Sample& then = s[static_cast<std::size_t>(k - d)];
    for (int i = 0; i < 2; ++i) EXPECT_EQ(x.y[i], then.x[i]) << "k = " << k;
    // Judged against the reference of its own step.
    EXPECT_EQ(x.residual, (x.y - x.ref).norm());
  }
  // The controller propagates a late measurement with its model, which is the plant here: it
  // steers the tanks as without the delay, and nothing alarms.
  const std::vector<Sample> plain = run(tanks_config(), 200);
  for (std::size_t k = 0; k < 200; ++k) {
    EXPECT_FALSE(s[k].alarm) << "k = " << k;
    EXPECT_NEAR(s[k].x[1], plain[k].x[1], 1e-6) << "k = " << k;
  }
}

TEST(Channel, BernoulliLossLosesAboutItsProbabilityOfThePackets) {
  for (double p : {0.0, 0.1, 0.3, 1.0}) {
    RunConfig c = tanks_config(0.002);
    c.attacks.push_back(attack(Channel::sensor, 0, 1.0, Loss{p}));
    const std::vector<Sample> s = run(c, 1000);
    long lost = 0, active = 0;
    for (const Sample& x : s) {
      if (x.k < 10) {
        EXPECT_FALSE(x.y_lost);
        continue;
      }
      ++active;
      lost += x.y_lost ? 1 : 0;
      if (!x.y_lost) {
        EXPECT_EQ(x.y_age, 0) << "a packet that arrives is fresh";
      }
    }
    const double rate = static_cast<double>(lost) / static_cast<double>(active);
    EXPECT_NEAR(rate, p, 0.05) << "p = " << p;
  }
}

TEST(Channel, TheNoiseIsDrawnAsWithoutTheChannel) {
  RunConfig c = tanks_config(0.002);
  const std::vector<Sample> plain = run(c, 300);
  c.attacks.push_back(attack(Channel::sensor, 0, 2.0, Loss{0.3}));
  const std::vector<Sample> lossy = run(c, 300);
  long compared = 0;
  for (std::size_t k = 0; k < 300; ++k) {
    if (lossy[k].y_lost) continue;
    for (int i = 0; i < 2; ++i)
      EXPECT_NEAR(lossy[k].y[i] - lossy[k].x[i], plain[k].y[i] - plain[k].x[i], 1e-12);
    ++compared;
  }
  EXPECT_GT(compared, 150);
}

TEST(Channel, GilbertElliottStartsGoodAndLosesOnlyInTheBadState) {
  RunConfig c = tanks_config();
  c.attacks.push_back(attack(Channel::sensor, 0, 1.0, GilbertElliott{1.0, 0.0, 0.0, 1.0}));
  std::vector<Sample> s = run(c, 100);
  EXPECT_FALSE(s[10].y_lost) << "the first packet goes in the good state";
  for (std::size_t k = 11; k < 100; ++k) EXPECT_TRUE(s[k].y_lost) << "k = " << k;

  c = tanks_config();
  c.attacks.push_back(attack(Channel::sensor, 0, 1.0, GilbertElliott{0.1, 0.3}));
  s = run(c, 2000);
  long lost = 0, bursts = 0;
  for (std::size_t k = 10; k < 2000; ++k) {
    lost += s[k].y_lost ? 1 : 0;
    bursts += s[k].y_lost && !s[k - 1].y_lost ? 1 : 0;
  }
  // Stationary share of the bad state 0.1 / (0.1 + 0.3) = 0.25; bursts of 1 / 0.3 packets.
  EXPECT_NEAR(static_cast<double>(lost) / 1990.0, 0.25, 0.06);
  EXPECT_NEAR(static_cast<double>(lost) / static_cast<double>(bursts), 1.0 / 0.3, 0.8);
}

TEST(Channel, ARandomDelayStaysWithinItsBounds) {
  RunConfig c = tanks_config(0.002);
  c.attacks.push_back(attack(Channel::sensor, 0, 1.0, Delay{2, 5}));
  const std::vector<Sample> s = run(c, 600);
  std::vector<int> seen(6, 0);
  for (std::size_t k = 15; k < 600; ++k) {
    EXPECT_GE(s[k].y_age, 2) << "k = " << k;
    EXPECT_LE(s[k].y_age, 5) << "k = " << k;
    ++seen[static_cast<std::size_t>(s[k].y_age)];
  }
  for (int age = 2; age <= 5; ++age) EXPECT_GT(seen[static_cast<std::size_t>(age)], 0);
}

TEST(Channel, AnActuatorDosHoldsTheInputTheActuatorApplies) {
  RunConfig c = tanks_config();
  c.attacks.push_back(attack(Channel::actuator, 0, 5.0, Dos{}, 7.0));
  const std::vector<Sample> s = run(c, 120);
  const long a = step_of(5.0), b = step_of(7.0);
  const double held = s[static_cast<std::size_t>(a - 1)].u_applied[0];
  for (long k = a; k < b; ++k) {
    const Sample& x = s[static_cast<std::size_t>(k)];
    EXPECT_TRUE(x.u_lost);
    EXPECT_EQ(x.u_age, k - a + 1);
    EXPECT_EQ(x.u_applied[0], held);
    EXPECT_FALSE(x.y_lost);
  }
  EXPECT_FALSE(s[static_cast<std::size_t>(b)].u_lost);
  EXPECT_EQ(s[static_cast<std::size_t>(b)].u_applied[0], s[static_cast<std::size_t>(b)].u[0]);
}

TEST(Channel, AnActuatorThatNeverHeardACommandAppliesZeroWithinItsBounds) {
  RunConfig c = tanks_config();
  c.controller.u_bounds = {{0.1, 1.0}};
  c.attacks.push_back(attack(Channel::actuator, 0, 0.0, Dos{}, 0.5));
  const std::vector<Sample> s = run(c, 10);
  for (std::size_t k = 0; k < 5; ++k) {
    EXPECT_EQ(s[k].u_applied[0], 0.1);
    EXPECT_EQ(s[k].u_age, static_cast<int>(k) + 1);
  }
  EXPECT_EQ(s[5].u_applied[0], s[5].u[0]);
}

TEST(Channel, AnActuatorDelayAppliesTheCommandOfDStepsBefore) {
  RunConfig c = tanks_config();
  c.attacks.push_back(attack(Channel::actuator, 0, 2.0, Delay{3, 3}));
  const std::vector<Sample> s = run(c, 100);
  for (std::size_t k = 23; k < 100; ++k) {
    EXPECT_EQ(s[k].u_age, 3);
    EXPECT_EQ(s[k].u_applied[0], std::clamp(s[k - 3].u[0], 0.0, 1.0)) << "k = " << k;
  }
}

TEST(Channel, TheEkfAndTheQuadrupleTankRunThroughLossAndDelay) {
  RunConfig c = quadruple_config(0.002);
  c.controller.estimator.type = EstimatorConfig::Type::ekf;
  c.attacks.push_back(attack(Channel::sensor, 0, 5.0, Loss{0.3}));
  c.attacks.push_back(attack(Channel::sensor, 0, 20.0, Delay{1, 4}, 40.0));
  c.attacks.push_back(attack(Channel::actuator, 0, 30.0, GilbertElliott{0.2, 0.5}));
  const std::vector<Sample> s = run(c, 200);
  long lost = 0, late = 0, held = 0;
  for (const Sample& x : s) {
    EXPECT_TRUE(x.x.allFinite() && x.u_applied.allFinite());
    lost += x.y_lost ? 1 : 0;
    late += !x.y_lost && x.y_age > 0 ? 1 : 0;
    held += x.u_lost ? 1 : 0;
  }
  EXPECT_GT(lost, 0);
  EXPECT_GT(late, 0);
  EXPECT_GT(held, 0);
  EXPECT_FALSE(s.back().alarm);
}

TEST(Channel, AnExternalPlantsMeasurementsGoThroughTheSensorPath) {
  RunConfig c = tanks_config();
  c.attacks.push_back(attack(Channel::sensor, 0, 1.0, Dos{}, 2.0));
  Session sim(c), ext(c);
  for (long k = 0; k < 40; ++k) {
    const Sample a = sim.step();
    const Sample& b = ext.step_external(a.x.data(), a.x.data());
    EXPECT_EQ(b.y_lost, a.y_lost) << "k = " << k;
    EXPECT_EQ(b.u_applied[0], a.u_applied[0]) << "k = " << k;
  }
}

// A late packet sent before a missed step is carried over it with the input the miss held.
TEST(Channel, AnExternalPlantsMissIsPartOfWhatALatePacketIsPropagatedWith) {
  RunConfig c = tanks_config();
  c.attacks.push_back(attack(Channel::sensor, 0, 1.0, Delay{3, 3}));
  Session sim(c), ext(c);
  for (long k = 0; k < 60; ++k) {
    const Sample a = sim.step();
    if (k == 30) {
      const double hold = a.u_applied[0];
      const Sample& m = ext.miss(&hold);
      EXPECT_TRUE(m.missed && m.y_lost);
      continue;
    }
    const Sample& b = ext.step_external(a.x.data(), a.x.data());
    EXPECT_TRUE(b.u_applied.allFinite());
    if (k > 34) {
      EXPECT_EQ(b.y_age, 3) << "k = " << k;
    }
    // Without the miss the two would agree; with it, the external one stays close.
    EXPECT_NEAR(b.u_applied[0], a.u_applied[0], 0.05) << "k = " << k;
  }
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

TEST(Channel, ACheckpointTakesThePacketsInFlightAndTheDraws) {
  RunConfig c = tanks_config(0.002, 5);
  c.attacks.push_back(attack(Channel::sensor, 0, 1.0, Delay{1, 6}));
  c.attacks.push_back(attack(Channel::sensor, 1, 2.0, GilbertElliott{0.1, 0.4}));
  c.attacks.push_back(attack(Channel::actuator, 0, 3.0, Loss{0.2}));
  c.attacks.push_back(attack(Channel::actuator, 0, 4.0, Delay{2, 2}, 9.0));
  c.attacks.push_back(attack(Channel::sensor, 0, 6.0, Bias{0.05}, 8.0));
  Session whole(c);
  std::vector<std::pair<long, std::vector<unsigned char>>> saved;
  std::vector<std::vector<double>> histories;
  std::vector<Sample> samples;
  for (long k = 0; k < 150; ++k) {
    if (k == 50 || k == 77 || k == 120) {
      saved.emplace_back(k, whole.save());
      histories.emplace_back();
      whole.history_rows(0, histories.back());
    }
    if (k == 60) whole.add_attack(attack(Channel::sensor, 0, whole.t(), Dos{}, whole.t() + 1.0));
    samples.push_back(whole.step());
  }
  for (std::size_t i = 0; i < saved.size(); ++i) {
    Session restored(c);
    restored.restore(saved[i].second, histories[i]);
    for (long k = saved[i].first; k < 150; ++k) {
      if (k == 60)
        restored.add_attack(attack(Channel::sensor, 0, restored.t(), Dos{}, restored.t() + 1.0));
      const Sample& a = restored.step();
      const Sample& b = samples[static_cast<std::size_t>(k)];
      for (const SampleField& f : sample_fields)
        for (int j = 0; j < f.size(a); ++j)
          ASSERT_TRUE(same_bits(f.get(a, j), f.get(b, j)))
              << f.name << " at k = " << k << " from the checkpoint at " << saved[i].first;
    }
  }
}

}  // namespace
}  // namespace tubeguard::engine
