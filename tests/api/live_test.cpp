// Tests of the bounds of a live session (api::LiveOptions): what commands may add, the solver's
// ceilings, the interrupt, and how a session fails when its numbers stop being finite. Sessions
// run the real engine (Ipopt) for a few steps each.
#include "api/live.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "engine/controller.hpp"

namespace tubeguard::api {
namespace {

using nlohmann::json;

json Doc(const json& extra = json::object()) {
  json doc = {{"name", "live-test"}, {"pace", "manual"}};
  for (const auto& [key, value] : extra.items()) doc[key] = value;
  return doc;
}

Scenario Parse(const json& doc) {
  ParseOptions po;
  po.require_duration = false;
  po.allow_pace = true;
  return parse_scenario(doc, po);
}

std::unique_ptr<LiveSession> Live(const json& doc, const LiveOptions& options = {}) {
  return std::make_unique<LiveSession>("s", Parse(doc), engine::Session::Clock{}, options);
}

json Bias(double value) {
  return {
      {"cmd", "attack"}, {"channel", "sensor"}, {"profile", {{"type", "bias"}, {"value", value}}}};
}

json Series(int n) {
  return {{"cmd", "attack"},
          {"channel", "sensor"},
          {"profile", {{"type", "series"}, {"values", json(std::vector<double>(n, 0.01))}}}};
}

json DocAttack(const json& profile) {
  return {{"channel", "sensor"}, {"start", 0.0}, {"profile", profile}};
}

template <typename E, typename F>
E ErrorOf(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e;
  }
  ADD_FAILURE() << "expected an exception";
  return E("", "<none>");
}

// ---------------------------------------------------------------------------------------------
// What commands may add.

TEST(LiveLimits, DefaultsAreTheDocumentedOnes) {
  const LiveOptions o;
  EXPECT_EQ(o.max_commands, 10'000u);
  EXPECT_EQ(o.max_attacks, 64u);
  EXPECT_EQ(o.max_series_values, 100'000u);
  EXPECT_EQ(o.solver_max_seconds, 1.0);
  EXPECT_EQ(o.solver_max_iter, 1000);
}

TEST(LiveLimits, CommandBeyondMaxCommandsIsRefusedWithoutEffect) {
  LiveOptions o;
  o.max_commands = 3;
  auto live = Live(Doc(), o);
  for (int i = 0; i < 3; ++i) live->command({{"cmd", "ack_alarm"}});
  const LimitError e = ErrorOf<LimitError>([&] { live->command({{"cmd", "pause"}}); });
  EXPECT_EQ(e.path(), "");
  EXPECT_EQ(std::string(e.what()), "a session takes at most 3 commands");
  EXPECT_EQ(live->commands().size(), 3u);
  EXPECT_EQ(live->state(), State::running) << "expected the refused pause not to apply";
}

TEST(LiveLimits, AttackBeyondMaxAttacksCountsTheDocumentsToo) {
  LiveOptions o;
  o.max_attacks = 2;
  auto live = Live(Doc({{"attacks", {DocAttack({{"type", "bias"}, {"value", 0.1}})}}}), o);
  EXPECT_NO_THROW(live->command(Bias(0.1)));
  const LimitError e = ErrorOf<LimitError>([&] { live->command(Bias(0.1)); });
  EXPECT_EQ(e.path(), "");
  EXPECT_EQ(std::string(e.what()), "a session holds at most 2 attacks");
  EXPECT_EQ(live->describe()["attacks"], 2);
  EXPECT_EQ(live->commands().size(), 1u) << "expected the refused attack not to be logged";
}

TEST(LiveLimits, InvalidAttackIsAFieldErrorEvenWhenTheSessionIsFull) {
  LiveOptions o;
  o.max_attacks = 0;
  auto live = Live(Doc(), o);
  EXPECT_THROW(live->command(Bias(2e6)), ScenarioError) << "expected 422 before 409";
  EXPECT_THROW(live->command(Bias(0.1)), LimitError);
}

TEST(LiveLimits, DocumentWithMoreAttacksThanAllowedIsRefused) {
  LiveOptions o;
  o.max_attacks = 1;
  const json a = DocAttack({{"type", "bias"}, {"value", 0.1}});
  const LimitError e = ErrorOf<LimitError>([&] { Live(Doc({{"attacks", {a, a}}}), o); });
  EXPECT_EQ(e.path(), "attacks");
  EXPECT_NE(std::string(e.what()).find("at most 1 attacks; the document has 2"), std::string::npos)
      << e.what();
}

TEST(LiveLimits, SeriesValuesAreBoundedInTotalOverTheSession) {
  LiveOptions o;
  o.max_series_values = 5;
  auto live =
      Live(Doc({{"attacks", {DocAttack({{"type", "series"}, {"values", {0.1, 0.2, 0.3}}})}}}), o);
  EXPECT_NO_THROW(live->command(Series(2))) << "3 + 2 values fit in 5";
  const LimitError e = ErrorOf<LimitError>([&] { live->command(Series(1)); });
  EXPECT_EQ(e.path(), "profile.values");
  EXPECT_NE(std::string(e.what()).find("at most 5 values together; this one would make 6"),
            std::string::npos)
      << e.what();
  EXPECT_NO_THROW(live->command(Bias(0.1))) << "other profiles hold no values";
}

TEST(LiveLimits, DocumentWithMoreSeriesValuesThanAllowedIsRefused) {
  LiveOptions o;
  o.max_series_values = 2;
  const json a = DocAttack({{"type", "series"}, {"values", {0.1, 0.2, 0.3}}});
  const LimitError e = ErrorOf<LimitError>([&] { Live(Doc({{"attacks", {a}}}), o); });
  EXPECT_EQ(e.path(), "attacks");
}

TEST(LiveCommands, ChannelEffectIsAddedByAnAttackCommand) {
  auto live = Live(Doc());
  live->step();
  const json answer = live->command({{"cmd", "attack"},
                                     {"channel", "sensor"},
                                     {"profile", {{"type", "dos"}}},
                                     {"duration", 0.15}});
  EXPECT_EQ(answer["id"], 0);
  EXPECT_EQ(answer["k"], 1) << "expected the attack to take effect from the next step";
  EXPECT_EQ(answer["start"], 0.1);
  EXPECT_NEAR(answer["end"].get<double>(), 0.25, 1e-12);
  const json loss = live->command({{"cmd", "attack"},
                                   {"channel", "actuator"},
                                   {"profile", {{"type", "loss"}, {"probability", 0.5}}}});
  EXPECT_EQ(loss["id"], 1);
  EXPECT_TRUE(loss["end"].is_null()) << "expected no duration to mean to the end";
  const json ge = live->command(
      {{"cmd", "attack"},
       {"channel", "sensor"},
       {"profile", {{"type", "gilbert_elliott"}, {"p_good_bad", 0.1}, {"p_bad_good", 0.5}}}});
  EXPECT_EQ(ge["id"], 2);
  const json delay =
      live->command({{"cmd", "attack"},
                     {"channel", "sensor"},
                     {"profile", {{"type", "delay"}, {"steps", 2}, {"max_steps", 4}}}});
  EXPECT_EQ(delay["id"], 3);
  EXPECT_EQ(live->describe()["attacks"], 4);
  ASSERT_EQ(live->commands().size(), 4u);
  EXPECT_EQ(live->commands()[0]["command"]["profile"], json({{"type", "dos"}}))
      << "expected the command to be logged as sent";
  for (int i = 0; i < 3; ++i) live->step();
  const json samples = live->samples_json(1, 4, 1)["samples"];
  ASSERT_EQ(samples.size(), 3u);
  EXPECT_EQ(samples[0]["attacks"], 4) << "expected every channel effect to count as an attack";
  EXPECT_EQ(samples[2]["attacks"], 3) << "expected the denial of service to end after 0.15 s";
}

TEST(LiveCommands, InvalidChannelEffectIsAFieldErrorAndIsNotLogged) {
  auto live = Live(Doc());
  const auto path_of = [&](const json& profile) {
    return ErrorOf<ScenarioError>([&] {
             live->command({{"cmd", "attack"}, {"channel", "sensor"}, {"profile", profile}});
           })
        .path();
  };
  EXPECT_EQ(path_of({{"type", "loss"}, {"probability", 1.5}}), "profile.probability");
  EXPECT_EQ(path_of({{"type", "gilbert_elliott"}, {"p_good_bad", 0.1}}), "profile.p_bad_good");
  EXPECT_EQ(path_of({{"type", "delay"}, {"steps", 101}}), "profile.steps");
  EXPECT_EQ(path_of({{"type", "delay"}, {"steps", 3}, {"max_steps", 2}}), "profile.max_steps");
  EXPECT_EQ(path_of({{"type", "dos"}, {"steps", 1}}), "profile.steps");
  EXPECT_TRUE(live->commands().empty());
  EXPECT_EQ(live->describe()["attacks"], 0);
}

TEST(LiveCommands, NumbersOutsideTheirRangeAreFieldErrors) {
  auto live = Live(Doc());
  EXPECT_EQ(ErrorOf<ScenarioError>([&] {
              live->command({{"cmd", "set"}, {"params", {{"noise.sensor_std", 1e308}}}});
            }).path(),
            "params.noise.sensor_std");
  json scale = Bias(0);
  scale["profile"] = {{"type", "scale"}, {"factor", 1e308}};
  EXPECT_EQ(ErrorOf<ScenarioError>([&] { live->command(scale); }).path(), "profile.factor");
  json late = Bias(0.1);
  late["start"] = 1e300;
  EXPECT_EQ(ErrorOf<ScenarioError>([&] { live->command(late); }).path(), "start");
  json longer = Bias(0.1);
  longer["duration"] = 1e300;
  EXPECT_EQ(ErrorOf<ScenarioError>([&] { live->command(longer); }).path(), "duration");
  EXPECT_TRUE(live->commands().empty());
}

TEST(LiveCommands, LongUnknownKeysAndNamesAreEchoedCutShort) {
  auto live = Live(Doc());
  const std::string key(300, 'k');
  EXPECT_EQ(ErrorOf<ScenarioError>([&] {
              live->command({{"cmd", "pause"}, {key, 1}});
            }).path(),
            std::string(64, 'k') + "\u2026");
  const ScenarioError e = ErrorOf<ScenarioError>([&] { live->command({{"cmd", key}}); });
  EXPECT_LT(e.message().size(), 200u) << e.message();
  const ScenarioError p = ErrorOf<ScenarioError>([&] {
    live->command({{"cmd", "set"}, {"params", {{key, 1}}}});
  });
  EXPECT_EQ(p.path(), "params." + std::string(64, 'k') + "\u2026");
}

// ---------------------------------------------------------------------------------------------
// Solver ceilings.

TEST(LiveSolverLimits, EffectiveLimitsAreTheSmallerOfDocumentAndServer) {
  LiveOptions o;
  o.solver_max_seconds = 0.5;
  o.solver_max_iter = 200;
  auto greedy =
      Live(Doc({{"controller", {{"solver", {{"max_iter", 5000}, {"max_cpu_time", 100.0}}}}}}), o);
  EXPECT_EQ(greedy->scenario().run.controller.solver.max_iter, 200);
  EXPECT_EQ(greedy->scenario().run.controller.solver.max_cpu_time, 0.5);
  auto modest =
      Live(Doc({{"controller", {{"solver", {{"max_iter", 50}, {"max_cpu_time", 0.25}}}}}}), o);
  EXPECT_EQ(modest->scenario().run.controller.solver.max_iter, 50);
  EXPECT_EQ(modest->scenario().run.controller.solver.max_cpu_time, 0.25);
}

TEST(LiveSolverLimits, ServerMaxIterCapsEverySolve) {
  LiveOptions o;
  o.solver_max_iter = 2;
  auto live = Live(Doc(), o);  // from empty tanks: a cold solve needs more than 2 iterations
  const engine::Sample s = live->step();
  EXPECT_LE(s.iterations, 2);
  EXPECT_STREQ(engine::Nmpc::status_name(s.solver_status), "max_iter");
  EXPECT_EQ(live->state(), State::running) << "running out of iterations is a solver failure only";
}

TEST(LiveSolverLimits, SolveStoppedByTheServersTimeLimitFailsTheSession) {
  LiveOptions o;
  o.solver_max_seconds = 1e-9;  // every solve takes longer; the document asks for 10 s
  auto live = Live(Doc(), o);
  const engine::Sample s = live->step();
  ASSERT_STREQ(engine::Nmpc::status_name(s.solver_status), "max_cpu_time");
  EXPECT_EQ(live->state(), State::failed);
  const json d = live->describe();
  EXPECT_EQ(d["failure"], "a solve took longer than the server's limit of 1e-09 s");
  EXPECT_EQ(live->result()["ok"], false);
  EXPECT_EQ(live->result()["failure"], d["failure"]);
  EXPECT_THROW(live->step(), StateError);
}

TEST(LiveSolverLimits, SolveStoppedByTheDocumentsOwnTimeLimitIsASolverFailureOnly) {
  auto live = Live(Doc({{"controller", {{"solver", {{"max_cpu_time", 1e-9}}}}}}));
  const engine::Sample s = live->step();
  ASSERT_STREQ(engine::Nmpc::status_name(s.solver_status), "max_cpu_time");
  EXPECT_EQ(live->state(), State::running);
  EXPECT_FALSE(live->describe().contains("failure"));
}

TEST(LiveSolverLimits, StepCommandEndsWhereTheSessionFailed) {
  LiveOptions o;
  o.solver_max_seconds = 1e-9;
  auto live = Live(Doc(), o);
  live->command({{"cmd", "step"}, {"n", 5}});
  EXPECT_TRUE(live->run_pending_step());
  EXPECT_EQ(live->state(), State::failed);
  EXPECT_EQ(live->pending_steps(), 0) << "expected the rest of the step command dropped";
  const json answer = live->step_answer();
  EXPECT_EQ(answer["steps"], 1);
  EXPECT_EQ(answer["k_end"], 1);
  EXPECT_FALSE(live->run_pending_step());
}

// ---------------------------------------------------------------------------------------------
// Interrupt and non-finite steps.

TEST(LiveInterrupt, RaisedFlagStopsTheStepWithoutASample) {
  std::atomic<bool> stop{true};
  auto live = Live(Doc());
  live->set_interrupt(&stop);
  EXPECT_THROW(live->step(), engine::Interrupted);
  EXPECT_EQ(live->k(), 0);
  EXPECT_TRUE(live->samples_json(0, 10, 1)["samples"].empty());
  EXPECT_EQ(live->result()["steps"], 0);

  stop = false;
  auto fresh = Live(Doc());
  fresh->set_interrupt(&stop);
  EXPECT_NO_THROW(fresh->step());
  EXPECT_EQ(fresh->k(), 1);
}

TEST(LiveNonFinite, SessionWhoseMeasurementOverflowsFailsSayingWhy) {
  // Beyond what a document may ask: built past the parser, as a hostile engine input.
  Scenario sc = Parse(Doc());
  engine::AttackConfig a;
  a.profile = engine::Bias{1e308};
  sc.run.attacks = {a, a};  // 2e308: inf
  LiveSession live("s", sc, engine::Session::Clock{});
  std::vector<std::string> states;
  live.on_event = [&](const LiveEvent& event) {
    if (const auto* s = std::get_if<StateEvent>(&event)) states.push_back(state_name(s->state));
    EXPECT_FALSE(std::holds_alternative<SampleEvent>(event))
        << "expected no sample to be published";
  };
  EXPECT_THROW(live.step(), engine::NonFinite);
  EXPECT_EQ(live.state(), State::failed);
  EXPECT_EQ(states, std::vector<std::string>{"failed"});
  const std::string failure = live.describe()["failure"];
  EXPECT_NE(failure.find("measurement"), std::string::npos) << failure;
  const json r = live.result();
  EXPECT_EQ(r["ok"], false);
  EXPECT_EQ(r["steps"], 0);
  EXPECT_TRUE(live.samples_json(0, 10, 1)["samples"].empty());
  live.fail("a later reason");
  EXPECT_EQ(live.describe()["failure"], failure) << "expected the first reason to stay";
}

}  // namespace
}  // namespace tubeguard::api

namespace tubeguard::api {
namespace {

TEST(LiveSamples, JsonTextIsTheSameBytesAsTheJsonDocument) {
  auto live = Live(Doc({{"noise", {{"sensor_std", 0.002}, {"seed", 4}}}}), LiveOptions{});
  for (int i = 0; i < 12; ++i) live->step();
  for (const auto& [from, to, every] : {std::tuple{0L, 100L, 1L}, {3L, 9L, 2L}, {20L, 30L, 1L}})
    EXPECT_EQ(live->samples_json_text(from, to, every), live->samples_json(from, to, every).dump())
        << "from " << from << " to " << to << " every " << every;
}

TEST(LiveQuadrupleTank, CommandsAreSizedByOutputsAndInputs) {
  auto live = Live(Doc({{"plant", {{"model", "quadruple_tank"}}}}));
  json unmeasured = Bias(0.1);
  unmeasured["index"] = 2;
  EXPECT_EQ(ErrorOf<ScenarioError>([&] { live->command(unmeasured); }).path(), "index");
  EXPECT_EQ(ErrorOf<ScenarioError>([&] {
              live->command(
                  {{"cmd", "set"}, {"params", {{"controller.setpoint", {0.5, 0.5, 0.5, 0.5}}}}});
            }).path(),
            "params.controller.setpoint");
  EXPECT_TRUE(live->commands().empty());
  json tank2 = Bias(-0.05);
  tank2["index"] = 1;
  live->command(tank2);
  json pump2 = Bias(0.05);
  pump2["channel"] = "actuator";
  pump2["index"] = 1;
  live->command(pump2);
  live->command({{"cmd", "set"}, {"params", {{"controller.setpoint", 0.5}}}});
  for (int i = 0; i < 3; ++i) live->step();
  const std::string csv = live->samples_csv(0, 100, 1);
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "t,x1,x2,x3,x4,y1,y2,u1,u2,u_applied1,u_applied2,ref1,ref2,residual,cusum,alarm,slack,"
            "ya1,ya2,ua1,ua2,solver_status,iterations,attacks,tube,radius,delta,threshold,"
            "setpoint1,setpoint2,response,missed,y_age,y_lost,u_age,u_lost");
  const Trace tr = live->trace(0, 100);
  EXPECT_EQ(tr.dims(), (engine::Dims{4, 2, 2}));
  ASSERT_EQ(tr.ya.size(), 2u);
  EXPECT_EQ(tr.ya[1].back(), -0.05);
  ASSERT_EQ(tr.ua.size(), 2u);
  EXPECT_EQ(tr.ua[1].back(), 0.05);
  EXPECT_EQ(tr.setpoint[1].back(), 0.5);
  const json samples = live->samples_json(2, 3, 1)["samples"];
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_EQ(samples[0]["x"].size(), 4u);
  EXPECT_EQ(samples[0]["y"].size(), 2u);
  EXPECT_EQ(samples[0]["ref"].size(), 2u);
  EXPECT_EQ(samples[0]["u"].size(), 2u);
  EXPECT_EQ(live->result()["max_true_level"].size(), 4u) << "expected every tank's highest level";
}

}  // namespace
}  // namespace tubeguard::api

namespace tubeguard::api {
namespace {

// A live session keeps the watching detectors' readings in its packed store and shows them
// by name, as the CSV of a run to completion does.
TEST(LiveDetectors, SamplesShowEachReadingByNameInJsonAndCsv) {
  json extra = {{"noise", {{"sensor_std", 0.002}, {"seed", 5}}},
                {"detectors", json::parse(R"([{"name": "obs", "type": "chi2",
                                                "residual": "observer", "threshold": 1e9},
                                               {"name": "jump", "type": "stateless",
                                                "residual": "one_step", "threshold": 1e-9}])")}};
  auto live = Live(Doc(extra));
  std::vector<engine::Sample> stepped;
  for (int k = 0; k < 4; ++k) stepped.push_back(live->step());
  const json samples = live->samples_json(0, 4, 1)["samples"];
  ASSERT_EQ(samples.size(), 4u);
  for (int k = 0; k < 4; ++k) {
    const json& d = samples[k]["detectors"];
    ASSERT_TRUE(d.contains("obs") && d.contains("jump")) << d;
    EXPECT_EQ(d["obs"]["statistic"].get<double>(), stepped[k].detectors[0].statistic);
    EXPECT_EQ(d["jump"]["level"].get<double>(), stepped[k].detectors[1].level);
    EXPECT_EQ(d["jump"]["alarm"].get<bool>(), k > 0) << "a one-step residual above 1e-9, k " << k;
  }
  EXPECT_EQ(live->samples_json_text(0, 4, 1), live->samples_json(0, 4, 1).dump());
  const std::string csv = live->samples_csv(0, 4, 1);
  EXPECT_NE(csv.substr(0, csv.find('\n')).find(",obs_stat,obs_level,obs_alarm,jump_stat"),
            std::string::npos)
      << csv.substr(0, csv.find('\n'));
}

}  // namespace
}  // namespace tubeguard::api

namespace tubeguard::api {
namespace {

TEST(LiveResponse, TheCommandEngagesAndReleasesFromTheNextStep) {
  auto live = Live(Doc());
  live->step();
  const json answer = live->command({{"cmd", "response"}, {"action", "engage"}});
  EXPECT_EQ(answer["action"], "engage");
  EXPECT_EQ(live->step().response, 1);
  live->command({{"cmd", "response"}, {"action", "release"}});
  EXPECT_EQ(live->step().response, 0);
  const auto e = ErrorOf<ScenarioError>([&] {
    live->command({{"cmd", "response"}, {"action", "on"}});
  });
  EXPECT_EQ(e.path(), "action");
  const auto f = ErrorOf<ScenarioError>([&] { live->command({{"cmd", "response"}}); });
  EXPECT_EQ(f.path(), "action");
}

// ---------------------------------------------------------------------------------------------
// The events a live dashboard is told.

TEST(LiveEvents, EachIsNamedAndCarriesWhatTheStreamShows) {
  auto live = Live(Doc());
  std::vector<std::pair<std::string, json>> seen;
  live->on_event = [&](const LiveEvent& e) { seen.emplace_back(event_name(e), event_data(e)); };
  live->command({{"cmd", "pause"}});
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[0].first, "state");
  EXPECT_EQ(seen[0].second, json({{"state", "paused"}, {"k", 0}, {"t", 0.0}}));
  EXPECT_EQ(seen[1].first, "command") << "expected the command after the state it made";
  EXPECT_EQ(seen[1].second, live->commands().back());
  live->command({{"cmd", "resume"}});
  live->command(Bias(-0.3));
  seen.clear();
  for (int i = 0; i < 100 && (seen.empty() || seen.back().first != "alarm"); ++i) {
    const std::size_t before = seen.size();
    const engine::Sample& s = live->step();
    ASSERT_GT(seen.size(), before) << "expected each step to tell its sample";
    EXPECT_EQ(seen[before].first, "sample");
    EXPECT_EQ(seen[before].second, sample_json(s)) << "at k " << s.k;
    if (s.alarm) {
      ASSERT_EQ(seen.size(), before + 2) << "expected the alarm right after its sample";
      EXPECT_EQ(seen.back().first, "alarm");
      EXPECT_EQ(seen.back().second, json({{"t", s.t}, {"k", s.k}, {"statistic", s.cusum}}));
    }
  }
  ASSERT_FALSE(seen.empty());
  EXPECT_EQ(seen.back().first, "alarm") << "expected the bias to raise an alarm within 100 steps";
}

}  // namespace
}  // namespace tubeguard::api
