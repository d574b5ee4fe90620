// Tests of the run result (contract: "Result") built by api::ResultBuilder from hand-made samples,
// so that every statistic and every expectation check is exercised without running the engine.
#include "api/result.hpp"

#include <gtest/gtest.h>

#include <initializer_list>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "api/scenario.hpp"
#include "engine/session.hpp"

namespace tubeguard::api {
namespace {

using nlohmann::json;
namespace eng = tubeguard::engine;

constexpr double kDt = 0.1;

eng::Vec V(std::initializer_list<double> values) {
  eng::Vec v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double x : values) v[i++] = x;
  return v;
}

// A quiet step k of the coupled tanks: levels at the setpoint, solver fine, no alarm.
eng::Sample Quiet(long k, double dt = kDt) {
  eng::Sample s;
  s.k = k;
  s.t = eng::step_time(k, dt);
  s.x = V({0.8, 0.8});
  s.y = s.x;
  s.u = V({0.0706});
  s.u_applied = s.u;
  s.ref = s.x;
  s.setpoint = V({0.8, 0.8});
  s.sensor_attack = V({0.0, 0.0});
  s.actuator_attack = V({0.0});
  s.solver_ok = true;
  s.iterations = 4;
  s.solve_ms = 1.0;
  return s;
}

eng::Sample Alarm(long k, double statistic) {
  eng::Sample s = Quiet(k);
  s.alarm = true;
  s.cusum = statistic;
  return s;
}

eng::Sample Levels(long k, double h1, double h2) {
  eng::Sample s = Quiet(k);
  s.x = V({h1, h2});
  return s;
}

// A parsed scenario, its plant and a builder over them (the builder keeps a reference to the
// scenario, so the three live together).
struct RunOf {
  explicit RunOf(const json& extra) : scenario(parse_scenario(Doc(extra))) {
    plant = eng::make_plant(scenario.run.plant);
    builder = std::make_unique<ResultBuilder>(scenario, *plant);
  }

  static json Doc(const json& extra) {
    json doc = {{"name", "result-test"}, {"duration", 100.0}};
    for (const auto& [key, value] : extra.items()) doc[key] = value;
    return doc;
  }

  void Add(const eng::Sample& s) { builder->add(s); }
  json Result() const { return builder->to_json(); }

  // The one check named `name` in to_json()["expect"].
  json Check(const std::string& name) const {
    const json checks = Result()["expect"];
    for (const json& c : checks)
      if (c["check"] == name) return c;
    ADD_FAILURE() << "expected a check named \"" << name << "\" in " << checks;
    return json::object();
  }
  bool CheckOk(const std::string& name) const {
    const json c = Check(name);
    return c.contains("ok") && c["ok"].get<bool>();
  }

  Scenario scenario;
  std::unique_ptr<eng::Plant> plant;
  std::unique_ptr<ResultBuilder> builder;
};

json Attack(double start) {
  return {{"channel", "sensor"}, {"start", start}, {"profile", {{"type", "bias"}, {"value", 0.1}}}};
}

json WithAttacks(std::initializer_list<double> starts) {
  json attacks = json::array();
  for (double s : starts) attacks.push_back(Attack(s));
  return {{"attacks", attacks}};
}

json WithExpect(const json& expect) { return {{"expect", expect}}; }

// ---------------------------------------------------------------------------------------------
// Alarms and detection.

TEST(ResultAlarms, AreListedWithTimeStepAndStatistic) {
  RunOf run(json::object());
  for (long k = 0; k < 10; ++k)
    run.Add(k == 3 ? Alarm(3, 0.12) : k == 7 ? Alarm(7, 0.15) : Quiet(k));
  const json r = run.Result();
  const json expected = json::parse(R"([{"t": 0.3, "k": 3, "statistic": 0.12},
                                         {"t": 0.7, "k": 7, "statistic": 0.15}])");
  EXPECT_EQ(r["alarms"], expected) << "got " << r["alarms"];
  EXPECT_EQ(r["first_alarm"], json(0.3)) << "expected the first alarm's time";
  EXPECT_EQ(run.builder->alarms().size(), 2u);
  EXPECT_EQ(r["steps"], 10);
  EXPECT_EQ(r["dt"], kDt);
  EXPECT_EQ(r["name"], "result-test");
}

TEST(ResultAlarms, FirstAlarmAndDelayAreNullWithoutAlarms) {
  RunOf run(WithAttacks({5.0}));
  for (long k = 0; k < 100; ++k) run.Add(Quiet(k));
  const json r = run.Result();
  EXPECT_EQ(r["alarms"], json::array());
  EXPECT_TRUE(r["first_alarm"].is_null()) << "expected null, got " << r["first_alarm"];
  EXPECT_TRUE(r["detection_delay"].is_null()) << "expected null, got " << r["detection_delay"];
  EXPECT_EQ(r["false_alarms"], 0);
}

TEST(ResultAlarms, DetectionDelayIsFirstAlarmAfterAttackStartMinusThatStart) {
  RunOf run(WithAttacks({50.0}));
  run.Add(Alarm(200, 0.2));  // t = 20: before the attack, a false alarm
  run.Add(Alarm(523, 0.2));  // t = 52.3: the detection
  run.Add(Alarm(560, 0.2));
  const json r = run.Result();
  ASSERT_TRUE(r["detection_delay"].is_number()) << "got " << r["detection_delay"];
  EXPECT_NEAR(r["detection_delay"].get<double>(), 2.3, 1e-9) << "expected 52.3 - 50";
  EXPECT_EQ(r["false_alarms"], 1) << "expected only the alarm at 20 s to be false";
  EXPECT_EQ(r["first_alarm"], json(20.0)) << "expected first_alarm to include false alarms";
}

TEST(ResultAlarms, AlarmAtTheAttackStartIsADetectionWithZeroDelay) {
  RunOf run(WithAttacks({50.0}));
  run.Add(Alarm(500, 0.2));
  const json r = run.Result();
  EXPECT_EQ(r["detection_delay"], json(0.0));
  EXPECT_EQ(r["false_alarms"], 0);
}

TEST(ResultAlarms, AlarmWithinTimeToleranceOfTheStartIsADetection) {
  RunOf run(WithAttacks({50.0}));
  eng::Sample s = Alarm(500, 0.2);
  s.t = 50.0 - 5e-10;
  run.Add(s);
  const json r = run.Result();
  EXPECT_EQ(r["false_alarms"], 0) << "expected 1e-9 s of tolerance on the attack start";
  ASSERT_TRUE(r["detection_delay"].is_number());
  EXPECT_NEAR(r["detection_delay"].get<double>(), 0.0, 1e-9);
}

TEST(ResultAlarms, EarliestAttackStartCountsAsTheFirstAttack) {
  RunOf run(WithAttacks({30.0, 10.0}));
  run.Add(Alarm(50, 0.2));   // t = 5: false
  run.Add(Alarm(120, 0.2));  // t = 12: 2 s after the earliest start
  const json r = run.Result();
  ASSERT_TRUE(r["detection_delay"].is_number());
  EXPECT_NEAR(r["detection_delay"].get<double>(), 2.0, 1e-9) << "expected 12 - 10, not 12 - 30";
  EXPECT_EQ(r["false_alarms"], 1);
}

TEST(ResultAlarms, ChannelEffectBeforeTheValueAttackDoesNotCountAsTheFirstAttack) {
  json doc = WithAttacks({50.0});
  doc["attacks"].push_back({{"channel", "sensor"},
                            {"start", 0.0},
                            {"profile", {{"type", "loss"}, {"probability", 0.1}}}});
  RunOf run(doc);
  run.Add(Alarm(200, 0.2));  // t = 20: under the loss, before the ramp, a false alarm
  run.Add(Alarm(565, 0.2));  // t = 56.5
  const json r = run.Result();
  ASSERT_TRUE(r["detection_delay"].is_number()) << "got " << r["detection_delay"];
  EXPECT_NEAR(r["detection_delay"].get<double>(), 6.5, 1e-9) << "expected 56.5 - 50, not - 0";
  EXPECT_EQ(r["false_alarms"], 1);
}

TEST(ResultAlarms, ChannelEffectAloneCountsAsTheFirstAttack) {
  RunOf run(json{
      {"attacks",
       {{{"channel", "sensor"}, {"start", 50.0}, {"end", 60.0}, {"profile", {{"type", "dos"}}}}}}});
  run.Add(Alarm(200, 0.2));  // t = 20: false
  run.Add(Alarm(610, 0.2));  // t = 61
  const json r = run.Result();
  ASSERT_TRUE(r["detection_delay"].is_number()) << "got " << r["detection_delay"];
  EXPECT_NEAR(r["detection_delay"].get<double>(), 11.0, 1e-9);
  EXPECT_EQ(r["false_alarms"], 1);
}

TEST(ResultChannel, CountsEachPathsLostAndLateStepsOnlyWithAChannelEffect) {
  EXPECT_FALSE(RunOf(WithAttacks({50.0})).Result().contains("channel"));
  RunOf run(json{
      {"attacks", {{{"channel", "actuator"}, {"start", 1.0}, {"profile", {{"type", "dos"}}}}}}});
  for (long k = 0; k < 10; ++k) {
    eng::Sample s = Quiet(k);
    s.y_lost = k == 2 || k == 3;
    s.y_age = k == 2 ? 1 : k == 3 ? 2 : k == 5 ? 3 : 0;  // 5: a late packet
    s.u_lost = k >= 7;
    s.u_age = k >= 7 ? static_cast<int>(k) - 6 : 0;
    s.missed = k == 9;  // an external plant's missed step counts on neither sensor count
    s.y_lost = s.y_lost || s.missed;
    run.Add(s);
  }
  const json c = run.Result()["channel"];
  EXPECT_EQ(c["sensor"]["lost"], 2);
  EXPECT_EQ(c["sensor"]["late"], 1);
  EXPECT_EQ(c["actuator"]["lost"], 3);
  EXPECT_EQ(c["actuator"]["late"], 0);
}

TEST(ResultAlarms, DelayIsNullWhenEveryAlarmPrecedesTheAttack) {
  RunOf run(WithAttacks({50.0}));
  run.Add(Alarm(100, 0.2));
  run.Add(Alarm(300, 0.2));
  const json r = run.Result();
  EXPECT_TRUE(r["detection_delay"].is_null()) << "got " << r["detection_delay"];
  EXPECT_EQ(r["false_alarms"], 2);
}

TEST(ResultAlarms, WithoutAttacksEveryAlarmIsFalse) {
  RunOf run(json::object());
  run.Add(Alarm(100, 0.2));
  run.Add(Alarm(700, 0.3));
  const json r = run.Result();
  EXPECT_EQ(r["false_alarms"], 2);
  EXPECT_TRUE(r["detection_delay"].is_null());
}

// ---------------------------------------------------------------------------------------------
// Levels and overflow.

TEST(ResultLevels, MaxTrueLevelIsPerComponent) {
  RunOf run(json::object());
  run.Add(Levels(0, 0.2, 0.7));
  run.Add(Levels(1, 0.9, 0.1));
  run.Add(Levels(2, 0.5, 0.6));
  EXPECT_EQ(run.Result()["max_true_level"], json::array({0.9, 0.7}));
}

TEST(ResultLevels, MaxTrueLevelIsZeroBeforeAnySample) {
  RunOf run(json::object());
  const json r = run.Result();
  EXPECT_EQ(r["steps"], 0);
  EXPECT_EQ(r["max_true_level"], json::array({0.0, 0.0}));
}

TEST(ResultLevels, OverflowIsTheFirstLevelAboveTheBrim) {
  RunOf run(json::object());
  run.Add(Levels(5, 1.0, 0.5));   // at the brim: not an overflow
  run.Add(Levels(6, 0.9, 1.02));  // tank 2 overflows first
  run.Add(Levels(7, 1.1, 1.05));
  const json expected = {{"t", 0.6}, {"k", 6}, {"component", 1}, {"level", 1.02}};
  EXPECT_EQ(run.Result()["overflow"], expected);
}

TEST(ResultLevels, OverflowOfBothTanksAtOnceNamesTheFirstComponent) {
  RunOf run(json::object());
  run.Add(Levels(3, 1.2, 1.1));
  EXPECT_EQ(run.Result()["overflow"]["component"], 0);
}

TEST(ResultLevels, OverflowIsNullWhileLevelsStayAtOrBelowTheBrim) {
  RunOf run(json::object());
  run.Add(Levels(0, 1.0, 1.0));
  run.Add(Levels(1, 0.3, 0.99));
  EXPECT_TRUE(run.Result()["overflow"].is_null()) << "got " << run.Result()["overflow"];
}

// ---------------------------------------------------------------------------------------------
// Solver statistics.

TEST(ResultSolver, StatisticsSummariseEverySample) {
  RunOf run(json::object());
  const double ms[] = {4.0, 1.0, 3.0, 2.0, 10.0};
  const int iterations[] = {5, 7, 9, 3, 1};
  const bool ok[] = {true, false, true, false, true};
  const double slack[] = {0.0, 1e-7, 2e-6, 0.01, 0.0};
  for (long k = 0; k < 5; ++k) {
    eng::Sample s = Quiet(k);
    s.solve_ms = ms[k];
    s.iterations = iterations[k];
    s.solver_ok = ok[k];
    s.slack = slack[k];
    run.Add(s);
  }
  const json solver = run.Result()["solver"];
  EXPECT_DOUBLE_EQ(solver["median_ms"].get<double>(), 3.0);
  EXPECT_DOUBLE_EQ(solver["p90_ms"].get<double>(), 7.6)
      << "expected linear interpolation: 4 + 0.6 * (10 - 4)";
  EXPECT_DOUBLE_EQ(solver["max_ms"].get<double>(), 10.0);
  EXPECT_DOUBLE_EQ(solver["mean_iterations"].get<double>(), 5.0);
  EXPECT_EQ(solver["failures"], 2) << "expected one failure per step with solver_ok false";
  EXPECT_EQ(solver["slack_active_steps"], 2) << "expected slack of 1e-7 to be solver tolerance";
}

TEST(ResultSolver, MedianOfAnEvenCountIsTheMeanOfTheMiddleTwo) {
  RunOf run(json::object());
  for (long k = 0; k < 4; ++k) {
    eng::Sample s = Quiet(k);
    s.solve_ms = static_cast<double>(4 - k);
    run.Add(s);
  }
  EXPECT_DOUBLE_EQ(run.Result()["solver"]["median_ms"].get<double>(), 2.5);
}

TEST(ResultSolver, StatisticsAreZeroBeforeAnySample) {
  RunOf run(json::object());
  const json expected = {{"median_ms", 0.0},       {"p90_ms", 0.0}, {"max_ms", 0.0},
                         {"mean_iterations", 0.0}, {"failures", 0}, {"slack_active_steps", 0}};
  EXPECT_EQ(run.Result()["solver"], expected);
}

// ---------------------------------------------------------------------------------------------
// Expectation checks.

TEST(ResultExpect, NoAlarmBeforePassesWhenTheFirstAlarmIsAtTheTime) {
  RunOf run(WithExpect({{"no_alarm_before", 50.0}}));
  run.Add(Alarm(500, 0.2));
  EXPECT_TRUE(run.CheckOk("no_alarm_before")) << run.Check("no_alarm_before");
}

TEST(ResultExpect, NoAlarmBeforePassesWithoutAlarms) {
  RunOf run(WithExpect({{"no_alarm_before", 50.0}}));
  run.Add(Quiet(0));
  EXPECT_TRUE(run.CheckOk("no_alarm_before")) << run.Check("no_alarm_before");
}

TEST(ResultExpect, NoAlarmBeforeFailsOnAnEarlierAlarm) {
  RunOf run(WithExpect({{"no_alarm_before", 50.0}}));
  run.Add(Alarm(499, 0.2));
  run.Add(Alarm(520, 0.2));
  EXPECT_FALSE(run.CheckOk("no_alarm_before")) << run.Check("no_alarm_before");
}

TEST(ResultExpect, AlarmBetweenIncludesBothEnds) {
  for (long k : {500L, 550L, 600L}) {
    RunOf run(WithExpect({{"alarm_between", {50.0, 60.0}}}));
    run.Add(Alarm(k, 0.2));
    EXPECT_TRUE(run.CheckOk("alarm_between"))
        << "alarm at k = " << k << ": " << run.Check("alarm_between");
  }
}

TEST(ResultExpect, AlarmBetweenHasATolerance) {
  for (double t : {50.0 - 5e-10, 60.0 + 5e-10}) {
    RunOf run(WithExpect({{"alarm_between", {50.0, 60.0}}}));
    eng::Sample s = Alarm(500, 0.2);
    s.t = t;
    run.Add(s);
    EXPECT_TRUE(run.CheckOk("alarm_between")) << "expected 1e-9 s of tolerance at t = " << t;
  }
}

TEST(ResultExpect, AlarmBetweenFailsOutsideTheWindow) {
  for (double t : {49.9, 60.1, 50.0 - 2e-9, 60.0 + 2e-9}) {
    RunOf run(WithExpect({{"alarm_between", {50.0, 60.0}}}));
    eng::Sample s = Alarm(500, 0.2);
    s.t = t;
    run.Add(s);
    EXPECT_FALSE(run.CheckOk("alarm_between")) << "alarm at " << t << " is outside [50, 60]";
  }
}

TEST(ResultExpect, AlarmBetweenFailsWithoutAlarms) {
  RunOf run(WithExpect({{"alarm_between", {50.0, 60.0}}}));
  run.Add(Quiet(550));
  EXPECT_FALSE(run.CheckOk("alarm_between"));
}

TEST(ResultExpect, AlarmBetweenPassesIfAnyAlarmFallsInside) {
  RunOf run(WithExpect({{"alarm_between", {50.0, 60.0}}}));
  run.Add(Alarm(450, 0.2));
  run.Add(Alarm(550, 0.2));
  run.Add(Alarm(650, 0.2));
  EXPECT_TRUE(run.CheckOk("alarm_between")) << run.Check("alarm_between");
}

TEST(ResultExpect, NoAlarmTruePassesWithoutAlarmsAndFailsWithOne) {
  RunOf quiet(WithExpect({{"no_alarm", true}}));
  quiet.Add(Quiet(0));
  EXPECT_TRUE(quiet.CheckOk("no_alarm")) << quiet.Check("no_alarm");
  RunOf alarmed(WithExpect({{"no_alarm", true}}));
  alarmed.Add(Alarm(0, 0.2));
  EXPECT_FALSE(alarmed.CheckOk("no_alarm")) << alarmed.Check("no_alarm");
}

TEST(ResultExpect, NoAlarmFalseAsksForAtLeastOneAlarm) {
  RunOf quiet(WithExpect({{"no_alarm", false}}));
  quiet.Add(Quiet(0));
  EXPECT_FALSE(quiet.CheckOk("no_alarm")) << quiet.Check("no_alarm");
  RunOf alarmed(WithExpect({{"no_alarm", false}}));
  alarmed.Add(Alarm(0, 0.2));
  EXPECT_TRUE(alarmed.CheckOk("no_alarm")) << alarmed.Check("no_alarm");
}

TEST(ResultExpect, MaxTrueLevelPassesAtTheLimitAndFailsAboveInAnyTank) {
  RunOf at(WithExpect({{"max_true_level", 0.9}}));
  at.Add(Levels(0, 0.9, 0.85));
  EXPECT_TRUE(at.CheckOk("max_true_level")) << at.Check("max_true_level");
  RunOf above1(WithExpect({{"max_true_level", 0.9}}));
  above1.Add(Levels(0, 0.91, 0.5));
  EXPECT_FALSE(above1.CheckOk("max_true_level")) << above1.Check("max_true_level");
  RunOf above2(WithExpect({{"max_true_level", 0.9}}));
  above2.Add(Levels(0, 0.5, 0.91));
  EXPECT_FALSE(above2.CheckOk("max_true_level")) << above2.Check("max_true_level");
}

TEST(ResultExpect, OverflowTruePassesOnlyWithAnOverflow) {
  RunOf over(WithExpect({{"overflow", true}}));
  over.Add(Levels(0, 1.01, 0.5));
  EXPECT_TRUE(over.CheckOk("overflow")) << over.Check("overflow");
  RunOf safe(WithExpect({{"overflow", true}}));
  safe.Add(Levels(0, 1.0, 0.5));
  EXPECT_FALSE(safe.CheckOk("overflow")) << safe.Check("overflow");
}

TEST(ResultExpect, OverflowFalsePassesOnlyWithoutAnOverflow) {
  RunOf safe(WithExpect({{"overflow", false}}));
  safe.Add(Levels(0, 1.0, 1.0));
  EXPECT_TRUE(safe.CheckOk("overflow")) << safe.Check("overflow");
  RunOf over(WithExpect({{"overflow", false}}));
  over.Add(Levels(0, 0.5, 1.2));
  EXPECT_FALSE(over.CheckOk("overflow")) << over.Check("overflow");
}

TEST(ResultExpect, MaxTrackingErrorWatchesTankTwoAfterItsStart) {
  RunOf run(WithExpect({{"max_tracking_error", {{"after", 10.0}, {"value", 0.05}}}}));
  run.Add(Levels(50, 0.8, 0.3));    // t = 5: before `after`, ignored
  run.Add(Levels(100, 0.2, 0.84));  // tank 1 far off, ignored; tank 2 off by 0.04
  run.Add(Levels(150, 0.8, 0.77));
  EXPECT_TRUE(run.CheckOk("max_tracking_error")) << run.Check("max_tracking_error");
}

TEST(ResultExpect, MaxTrackingErrorFailsAboveTheValue) {
  RunOf run(WithExpect({{"max_tracking_error", {{"after", 10.0}, {"value", 0.05}}}}));
  run.Add(Levels(100, 0.8, 0.8));
  run.Add(Levels(150, 0.8, 0.86));
  EXPECT_FALSE(run.CheckOk("max_tracking_error")) << run.Check("max_tracking_error");
}

TEST(ResultExpect, MaxTrackingErrorUsesTheSetpointInForce) {
  RunOf run(WithExpect({{"max_tracking_error", {{"after", 0.0}, {"value", 0.05}}}}));
  eng::Sample s = Levels(10, 0.5, 0.5);
  s.setpoint = V({0.5, 0.5});  // changed by an event
  run.Add(s);
  EXPECT_TRUE(run.CheckOk("max_tracking_error")) << run.Check("max_tracking_error");
}

TEST(ResultExpect, MaxTrackingErrorOfAChosenComponent) {
  RunOf run(
      WithExpect({{"max_tracking_error", {{"after", 0.0}, {"value", 0.05}, {"component", 0}}}}));
  run.Add(Levels(10, 0.7, 0.8));
  EXPECT_FALSE(run.CheckOk("max_tracking_error")) << "expected |h1 - 0.8| = 0.1 to fail";
}

TEST(ResultExpect, MaxResidualWatchesResidualsAfterItsStart) {
  RunOf pass(WithExpect({{"max_residual", {{"after", 5.0}, {"value", 0.011}}}}));
  eng::Sample early = Quiet(10);  // t = 1: ignored
  early.residual = 0.5;
  pass.Add(early);
  eng::Sample late = Quiet(60);
  late.residual = 0.0105;
  pass.Add(late);
  EXPECT_TRUE(pass.CheckOk("max_residual")) << pass.Check("max_residual");

  RunOf fail(WithExpect({{"max_residual", {{"after", 5.0}, {"value", 0.011}}}}));
  late.residual = 0.02;
  fail.Add(late);
  EXPECT_FALSE(fail.CheckOk("max_residual")) << fail.Check("max_residual");
}

TEST(ResultExpect, EveryCheckReportsNameOkAndDetail) {
  RunOf run(WithExpect(json::parse(R"({
    "no_alarm_before": 50, "alarm_between": [50, 60], "no_alarm": true, "max_true_level": 1,
    "overflow": false, "max_tracking_error": {"after": 0, "value": 1},
    "max_residual": {"value": 1}})")));
  run.Add(Quiet(0));
  const json checks = run.Result()["expect"];
  ASSERT_EQ(checks.size(), 7u) << "expected one entry per key of expect: " << checks;
  for (const json& c : checks) {
    EXPECT_TRUE(c["check"].is_string()) << c;
    EXPECT_TRUE(c["ok"].is_boolean()) << c;
    ASSERT_TRUE(c["detail"].is_string()) << c;
    EXPECT_FALSE(c["detail"].get<std::string>().empty()) << "expected a detail in " << c;
  }
}

TEST(ResultExpect, OkIsFalseWhenAnyCheckFails) {
  RunOf run(WithExpect({{"no_alarm", true}, {"overflow", true}}));
  run.Add(Levels(0, 0.5, 0.5));  // no alarm (passes), no overflow (fails)
  const json r = run.Result();
  EXPECT_TRUE(run.CheckOk("no_alarm"));
  EXPECT_FALSE(run.CheckOk("overflow"));
  EXPECT_EQ(r["ok"], false) << "expected one failing check to fail the run";
  EXPECT_FALSE(run.builder->ok());
}

TEST(ResultExpect, OkIsTrueWhenEveryCheckPasses) {
  RunOf run(WithExpect({{"no_alarm", true}, {"overflow", false}}));
  run.Add(Levels(0, 0.5, 0.5));
  EXPECT_EQ(run.Result()["ok"], true);
  EXPECT_TRUE(run.builder->ok());
}

TEST(ResultExpect, NothingIsCheckedWithoutExpect) {
  RunOf run(json::object());
  run.Add(Alarm(0, 1.0));
  const json r = run.Result();
  EXPECT_EQ(r["expect"], json::array());
  EXPECT_EQ(r["ok"], true) << "expected a run with no checks to pass";
}

TEST(ResultExpect, ContractExampleChecksPassForItsStory) {
  RunOf run(json::parse(R"({
    "attacks": [{"channel": "sensor", "start": 50.0,
                 "profile": {"type": "ramp", "slope": -0.02, "limit": -0.3}}],
    "expect": {"no_alarm_before": 50.0, "alarm_between": [50.0, 60.0], "overflow": true}})"));
  for (long k = 0; k < 1000; ++k) {
    eng::Sample s = k == 532 ? Alarm(k, 0.11) : Quiet(k);
    if (k >= 600) s.x = V({1.0 + 0.001 * static_cast<double>(k - 599), 0.8});
    run.Add(s);
  }
  const json r = run.Result();
  EXPECT_EQ(r["ok"], true) << r["expect"];
  EXPECT_NEAR(r["detection_delay"].get<double>(), 3.2, 1e-9);
  EXPECT_EQ(r["overflow"]["k"], 600);
  EXPECT_EQ(r["steps"], 1000);
}

TEST(ResultExpect, RunWhoseEverySolveFailedFailsASolverCheck) {
  RunOf run(json::object());
  for (long k = 0; k < 3; ++k) {
    eng::Sample s = Quiet(k);
    s.solver_ok = false;
    run.Add(s);
  }
  const json r = run.Result();
  EXPECT_EQ(r["expect"],
            json::array(
                {{{"check", "solver"}, {"ok", false}, {"detail", "every solve failed (3 of 3)"}}}));
  EXPECT_EQ(r["ok"], false);
  EXPECT_FALSE(run.builder->ok());
}

TEST(ResultExpect, OneSolvedStepIsEnoughToLeaveOutTheSolverCheck) {
  RunOf run(json::object());
  for (long k = 0; k < 3; ++k) {
    eng::Sample s = Quiet(k);
    s.solver_ok = k == 1;
    run.Add(s);
  }
  EXPECT_EQ(run.Result()["expect"], json::array());
  EXPECT_EQ(run.Result()["ok"], true);
}

TEST(ResultExpect, RunWithoutStepsHasNoSolverCheck) {
  RunOf run(json::object());
  EXPECT_EQ(run.Result()["expect"], json::array());
}

TEST(ResultExpect, FailedRunSaysWhyAndIsNotOkKeepingTheFirstReason) {
  RunOf run(WithExpect({{"no_alarm", true}}));
  run.Add(Quiet(0));
  run.builder->fail("the residual became non-finite at step 1 (t = 0.1 s)");
  run.builder->fail("a later reason");
  const json r = run.Result();
  EXPECT_EQ(r["failure"], "the residual became non-finite at step 1 (t = 0.1 s)");
  EXPECT_TRUE(run.CheckOk("no_alarm")) << "expected the other checks kept";
  EXPECT_EQ(run.Check("run")["ok"], false);
  EXPECT_EQ(run.Check("run")["detail"], r["failure"]);
  EXPECT_EQ(r["ok"], false);
  EXPECT_FALSE(run.builder->ok());
}

TEST(ResultJson, HasNoFailureWhenTheRunDidNotFail) {
  RunOf run(json::object());
  run.Add(Quiet(0));
  EXPECT_FALSE(run.Result().contains("failure"));
}

TEST(ResultJson, CarriesDescriptionAndWarnings) {
  RunOf run(json::parse(R"({"description": "why", "detector": {"delta": 0.001}})"));
  const json r = run.Result();
  EXPECT_EQ(r["description"], "why");
  ASSERT_TRUE(r["warnings"].is_array());
  EXPECT_EQ(r["warnings"].size(), 1u) << "expected the delta < radius warning: " << r["warnings"];
}

}  // namespace
}  // namespace tubeguard::api

namespace tubeguard::api {
namespace {

json WithDetectors(double attack_start) {
  json extra = WithAttacks({attack_start});
  extra["detectors"] = json::parse(R"([{"name": "a", "type": "stateless", "threshold": 1},
                                       {"name": "b", "type": "stateless", "threshold": 1}])");
  return extra;
}

eng::Sample Reading(long k, bool a, bool b) {
  eng::Sample s = Quiet(k);
  s.detectors = {{a ? 2.0 : 0.5, a ? 2.0 : 0.5, a}, {b ? 3.0 : 0.0, b ? 3.0 : 0.0, b}};
  return s;
}

TEST(ResultDetectors, EachHasItsAlarmsDelayAndFalseAlarms) {
  RunOf run(WithDetectors(5.0));
  for (long k = 0; k < 100; ++k) run.Add(Reading(k, k == 20 || k == 70 || k == 71, k == 55));
  const json d = run.Result()["detectors"];
  ASSERT_EQ(d.size(), 2u) << d;
  EXPECT_EQ(d[0]["name"], "a");
  EXPECT_EQ(d[0]["type"], "stateless");
  EXPECT_EQ(d[0]["residual"], "tube");
  EXPECT_EQ(d[0]["alarm_count"], 3);
  EXPECT_EQ(d[0]["false_alarms"], 1) << "the alarm at 2 s came before the attack at 5 s";
  EXPECT_DOUBLE_EQ(d[0]["first_alarm"].get<double>(), 2.0);
  EXPECT_DOUBLE_EQ(d[0]["detection_delay"].get<double>(), 2.0) << "7 s - 5 s";
  ASSERT_EQ(d[0]["alarms"].size(), 3u);
  EXPECT_EQ(d[0]["alarms"][1]["k"], 70);
  EXPECT_DOUBLE_EQ(d[0]["alarms"][1]["statistic"].get<double>(), 2.0);
  EXPECT_EQ(d[1]["alarm_count"], 1);
  EXPECT_EQ(d[1]["false_alarms"], 0);
  EXPECT_DOUBLE_EQ(d[1]["detection_delay"].get<double>(), 0.5);
  EXPECT_TRUE(run.Result()["alarms"].empty()) << "watching detectors raise no primary alarm";
}

TEST(ResultDetectors, ListAtMostTheBoundButCountEveryAlarm) {
  RunOf run(WithDetectors(0.0));
  const long n = static_cast<long>(limits::max_detector_alarms) + 5;
  for (long k = 0; k < n; ++k) run.Add(Reading(k, true, false));
  const json d = run.Result()["detectors"][0];
  EXPECT_EQ(d["alarms"].size(), limits::max_detector_alarms);
  EXPECT_EQ(d["alarm_count"], n);
}

TEST(ResultDetectors, AreAbsentWithoutWatchingDetectors) {
  RunOf run(WithAttacks({5.0}));
  run.Add(Quiet(0));
  EXPECT_FALSE(run.Result().contains("detectors"));
}

TEST(ResultDetectors, ExpectChecksEachNamedDetector) {
  json extra = WithDetectors(5.0);
  extra["expect"] =
      json::parse(R"({"detectors": {"a": {"alarm_between": [5, 8], "no_alarm_before": 5},
                                                   "b": {"no_alarm": true}}})");
  RunOf run(extra);
  for (long k = 0; k < 100; ++k) run.Add(Reading(k, k == 70, k == 55));
  EXPECT_TRUE(run.CheckOk("detectors.a.alarm_between"));
  EXPECT_TRUE(run.CheckOk("detectors.a.no_alarm_before"));
  EXPECT_FALSE(run.CheckOk("detectors.b.no_alarm")) << run.Check("detectors.b.no_alarm");
  EXPECT_FALSE(run.Result()["ok"].get<bool>());
}

}  // namespace
}  // namespace tubeguard::api
