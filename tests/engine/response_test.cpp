// The response after detection: the controller's initial state from its own model once a
// trigger detector alarms, the samples saying so, the model's anchor, and the release rules.
#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <optional>
#include <stdexcept>
#include <vector>

#include "engine/session.hpp"
#include "fixtures.hpp"

namespace tubeguard::engine {
namespace {

using testing::attack;
using testing::tanks_config;
using testing::vec;

// At steady state from 0.8, 0.8, a bias of -0.3 on tank 1's reading from 1 s.
RunConfig biased(ResponseConfig::Mode mode) {
  RunConfig c = tanks_config(0.0);
  c.plant.x0 = vec({0.8, 0.8});
  c.attacks.push_back(attack(Channel::sensor, 0, 1.0, Bias{-0.3}));
  c.response.mode = mode;
  return c;
}

TEST(Response, EngagesAtTheAlarmAndKeepsTheTankBelowTheBrim) {
  Session s(biased(ResponseConfig::Mode::model));
  long first_alarm = -1;
  double highest = 0.0;
  for (int k = 0; k < 150; ++k) {
    const Sample& x = s.step();
    if (x.alarm && first_alarm < 0) first_alarm = k;
    ASSERT_EQ(x.response, first_alarm >= 0 ? 1 : 0)
        << "step " << k << ": the response engages at the first alarm, and the bias holds it";
    highest = std::max(highest, x.x[0]);
  }
  EXPECT_EQ(first_alarm, 10) << "the bias is detected at once";
  EXPECT_LT(highest, 1.0);
}

TEST(Response, NoneLetsTheAttackOverfillTheTank) {
  Session s(biased(ResponseConfig::Mode::none));
  double highest = 0.0;
  for (int k = 0; k < 150; ++k) {
    const Sample& x = s.step();
    ASSERT_EQ(x.response, 0);
    highest = std::max(highest, x.x[0]);
  }
  EXPECT_GT(highest, 1.0) << "without the response the same run must overflow, or the test "
                             "above proves nothing";
}

// While responding, the solve starts from the model: with the model exact (no noise, the
// tanks away from empty) that is the true state, whatever the sensor says.
TEST(Response, TheControllerStartsFromTheModelNotTheSensors) {
  RunConfig c = biased(ResponseConfig::Mode::model);
  Session with(c);
  RunConfig honest = c;
  honest.attacks.clear();
  Session without(honest);
  for (int k = 0; k < 60; ++k) {
    const Sample& a = with.step();
    const Sample& b = without.step();
    if (a.response) {
      EXPECT_NEAR(a.x[0], b.x[0], 2e-3) << "step " << k << ": the attacked run follows the honest";
    }
  }
}

TEST(Response, AutoReleaseReturnsToTheSensorsAfterTheHold) {
  RunConfig c = biased(ResponseConfig::Mode::model);
  c.attacks[0].end = 3.0;
  c.response.hold = 2.0;
  Session s(c);
  std::vector<int> mode;
  for (int k = 0; k < 80; ++k) mode.push_back(s.step().response);
  long engaged = -1, released = -1;
  for (long k = 0; k < 80; ++k) {
    if (mode[k] && engaged < 0) engaged = k;
    if (engaged >= 0 && !mode[k] && released < 0) released = k;
  }
  ASSERT_GE(engaged, 0);
  ASSERT_GT(released, 30) << "not before the attack ends at step 30";
  EXPECT_LE(released, 30 + 20 + 5) << "2 s of agreement after the attack's end, and no more";
  for (long k = released; k < 80; ++k) EXPECT_EQ(mode[k], 0) << "step " << k;
}

TEST(Response, ManualReleaseWaitsForTheCommand) {
  RunConfig c = biased(ResponseConfig::Mode::model);
  c.attacks[0].end = 3.0;
  c.response.auto_release = false;
  c.response.hold = 0.5;
  Session s(c);
  for (int k = 0; k < 80; ++k) s.step();
  EXPECT_TRUE(s.responding()) << "no auto release";
  s.release_response();
  EXPECT_EQ(s.step().response, 0);
  s.engage_response();
  EXPECT_EQ(s.step().response, 1) << "a command engages it whatever the mode";
}

TEST(Response, IsDeterministic) {
  const RunConfig c = biased(ResponseConfig::Mode::model);
  Session a(c), b(c);
  for (int k = 0; k < 40; ++k) {
    const Sample& x = a.step();
    const Sample& y = b.step();
    ASSERT_EQ(x.u[0], y.u[0]) << "step " << k;
    ASSERT_EQ(x.response, y.response);
  }
}

// ---- triggers and the anchor ------------------------------------------------------------------

// At steady state from 0.8, 0.8 without noise, a ramp of -0.065/s on tank 1's reading from 1 s:
// the Kalman filter's chi2 test alarms at 1.4 s, the tube's CUSUM at 2.9 s.
RunConfig ramped() {
  RunConfig c = tanks_config(0.0);
  c.plant.x0 = vec({0.8, 0.8});
  c.attacks.push_back(attack(Channel::sensor, 0, 1.0, Ramp{-0.065, std::nullopt}));
  c.response.mode = ResponseConfig::Mode::model;
  return c;
}

// The Kalman filter's innovation, chi2 over 10 steps (the compare-* scenarios' baseline).
DetectorSpec observer_chi2() {
  DetectorSpec d;
  d.name = "observer_chi2";
  d.type = DetectorSpec::Type::chi2;
  d.residual = DetectorSpec::Residual::observer;
  d.window = 10;
  d.threshold = 65.0;
  d.sensor_std = vec({0.002, 0.002});
  return d;
}

// A watching CUSUM on the tube residual that never alarms and never rests (delta 0): as a
// trigger it holds the anchor where it was at step 0.
DetectorSpec restless_cusum() {
  DetectorSpec d;
  d.name = "restless";
  d.type = DetectorSpec::Type::cusum;
  d.delta = 0.0;
  d.threshold = 1e12;
  return d;
}

// The contract's rule, read off the sample: a CUSUM trigger is at rest when its statistic is 0,
// any other when it does not alarm.
bool at_rest(const RunConfig& c, const Sample& s) {
  bool rest = !c.response.trigger_primary || s.cusum == 0.0;
  for (int i : c.response.trigger_detectors) {
    const DetectorReading& d = s.detectors[static_cast<std::size_t>(i)];
    rest = rest && (c.detectors[static_cast<std::size_t>(i)].type == DetectorSpec::Type::cusum
                        ? d.statistic == 0.0
                        : !d.alarm);
  }
  return rest;
}

struct AnchorCheck {
  long engaged = -1;         // the first step solved from the model
  long anchor = -1;          // the last step anchored before it
  long responding_rest = 0;  // steps solved from the model at which every trigger was at rest
  double highest = 0.0;      // tank 1's true level
};

// Runs `steps` steps and checks every solve from the model against the contract's model state:
// max(y_j, 0) at the last step j at rest (or step 0) while not responding, propagated with the
// commanded inputs since, x^_{k+1} = f(x^_k, u_k), and clipped at 0 where the solve starts.
AnchorCheck check_anchor(const RunConfig& c, int steps) {
  Session s(c);
  const std::unique_ptr<Plant> model = make_plant(c.plant);
  AnchorCheck out;
  Vec x(2);
  int was_responding = 0;
  for (int k = 0; k < steps; ++k) {
    const Sample& a = s.step();
    if (!was_responding && (k == 0 || at_rest(c, a))) {
      x = a.y;
      model->project(x.data());
      if (out.engaged < 0) out.anchor = k;
    }
    if (a.response) {
      if (out.engaged < 0) out.engaged = k;
      if (at_rest(c, a)) ++out.responding_rest;
      Vec start = x;
      model->project(start.data());
      for (int i = 0; i < 2; ++i)
        EXPECT_EQ(s.controller().x(0)[i], start[i]) << "step " << k << ", state " << i;
    }
    double next[2];
    model->f(x.data(), a.u.data(), next);
    x = vec({next[0], next[1]});
    was_responding = a.response;
    out.highest = std::max(out.highest, a.x[0]);
  }
  return out;
}

// The first step at which watching detector `i` (or the primary, -1) alarms, or -1.
long first_alarm(const RunConfig& c, int i, int steps) {
  Session s(c);
  for (int k = 0; k < steps; ++k) {
    const Sample& a = s.step();
    if (i < 0 ? a.alarm : a.detectors[static_cast<std::size_t>(i)].alarm) return k;
  }
  return -1;
}

TEST(ResponseTrigger, ThePrimaryAloneByDefaultAWatchingDetectorOnlyWatches) {
  RunConfig c = ramped();
  c.detectors.push_back(observer_chi2());
  EXPECT_TRUE(c.response.trigger_primary);
  EXPECT_TRUE(c.response.trigger_detectors.empty());
  const long primary = first_alarm(c, -1, 80), chi2 = first_alarm(c, 0, 80);
  ASSERT_GE(chi2, 10);
  ASSERT_GT(primary, chi2 + 10) << "the chi2 test must alarm well before the CUSUM, or the "
                                   "tests of a watching trigger prove nothing";
  const AnchorCheck r = check_anchor(c, 80);
  EXPECT_EQ(r.engaged, primary) << "the chi2 alarm engages nothing";
  EXPECT_GT(r.highest, 0.9) << "engaged 1.5 s later than by the chi2 test (next test, 0.82)";
}

TEST(ResponseTrigger, AWatchingDetectorEngagesAtItsAlarmFromTheStepBefore) {
  RunConfig c = ramped();
  c.detectors.push_back(observer_chi2());
  c.response.trigger_primary = false;
  c.response.trigger_detectors = {0};
  const long chi2 = first_alarm(c, 0, 80);
  const AnchorCheck r = check_anchor(c, 80);
  EXPECT_EQ(r.engaged, chi2);
  EXPECT_EQ(r.anchor, chi2 - 1) << "a chi2 test is at rest at every step it does not alarm";
  EXPECT_LT(r.highest, 0.85) << "engaged in time, the model keeps tank 1 near its setpoint";
}

TEST(ResponseTrigger, AnyTriggerEngagesAndTheAnchorWaitsForAllToRest) {
  RunConfig c = ramped();
  c.detectors.push_back(observer_chi2());
  c.detectors.push_back(restless_cusum());
  c.response.trigger_detectors = {1, 0};  // and the primary
  const AnchorCheck r = check_anchor(c, 60);
  EXPECT_EQ(r.engaged, first_alarm(c, 0, 60)) << "the first trigger to alarm engages";
  EXPECT_EQ(r.anchor, 0) << "the restless CUSUM is never at rest: the anchor stays at step 0";
}

TEST(ResponseTrigger, AWatchingCusumRestsAtZero) {
  RunConfig c = ramped();
  DetectorSpec d = observer_chi2();
  d.name = "observer_cusum";
  d.type = DetectorSpec::Type::cusum;
  d.delta = 0.006;
  d.threshold = 0.01;
  c.detectors.push_back(d);
  c.response.trigger_primary = false;
  c.response.trigger_detectors = {0};
  const AnchorCheck r = check_anchor(c, 60);
  EXPECT_EQ(r.engaged, first_alarm(c, 0, 60));
  EXPECT_GE(r.anchor, 10);
  EXPECT_LT(r.anchor, r.engaged);
}

// The anchor follows the sensors only while the response is off: an S back at 0 while
// responding (here after the attack ends, the release manual) leaves the model running on.
TEST(ResponseTrigger, TheModelIsNotReanchoredWhileResponding) {
  RunConfig c = biased(ResponseConfig::Mode::model);
  c.attacks[0].end = 3.0;
  c.response.auto_release = false;
  const AnchorCheck r = check_anchor(c, 80);
  EXPECT_EQ(r.engaged, 10);
  EXPECT_EQ(r.anchor, 9);
  EXPECT_GT(r.responding_rest, 20) << "steps while responding with S = 0, or this proves nothing";
}

TEST(ResponseTrigger, ASessionRefusesATriggerThatIsNoWatchingDetector) {
  RunConfig c = ramped();
  c.response.trigger_detectors = {0};
  EXPECT_THROW(Session{c}, std::invalid_argument);
}

}  // namespace
}  // namespace tubeguard::engine
