// Tests of plants outside the process in the api layer: plant.external and plant.recorded as
// parsed (each error names its path), LiveSession's exchanges (measure, miss, the record and its
// rows), a replay on recorded exchanges and commands, and run_scenario on a recorded plant.
// Sessions run the real engine (Ipopt) on the coupled tanks, the plant simulated by the test.
#include <gtest/gtest.h>

#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "api/external.hpp"
#include "api/live.hpp"
#include "api/replay.hpp"
#include "api/run.hpp"
#include "api/scenario.hpp"
#include "engine/session.hpp"

namespace tubeguard::api {
namespace {

using nlohmann::json;

// The paper's coupled tanks with an external plant, no noise, no attack, open-ended.
json Doc(const json& external = json::object()) {
  return {{"name", "external-test"},
          {"plant",
           {{"model", "coupled_tanks"},
            {"params", {{"alpha1", 1.75}, {"alpha2", 0.1544}}},
            {"dt", 0.1},
            {"x0", {0.0, 0.0}},
            {"external", external}}},
          {"controller",
           {{"horizon", 20},
            {"setpoint", {0.8, 0.8}},
            {"R", {0.1}},
            {"u_bounds", {{0.0, 1.0}}},
            {"tube", {{"enabled", true}, {"radius", 0.01}}}}},
          {"detector", {{"delta", 0.01}, {"threshold", 0.1}}}};
}

ParseOptions LiveParse() {
  ParseOptions po;
  po.require_duration = false;
  po.allow_pace = true;
  po.allow_external = true;
  return po;
}

std::unique_ptr<LiveSession> Live(const json& doc, const LiveOptions& options = {}) {
  return std::make_unique<LiveSession>("s", parse_scenario(doc, LiveParse()),
                                       engine::Session::Clock{}, options);
}

// The path a document's ScenarioError names ("<none>" when it parses).
std::string ErrorPath(const json& doc, const ParseOptions& po = LiveParse()) {
  try {
    parse_scenario(doc, po);
  } catch (const ScenarioError& e) {
    return e.path();
  }
  return "<none>";
}

json Modbus(const json& change = json::object()) {
  json m = {{"host", "127.0.0.1"},
            {"port", 1502},
            {"measurements", {{{"register", 0}, {"scale", 1e-4}}, {{"register", 1}}}},
            {"inputs", {{{"register", 10}, {"type", "uint32"}}}}};
  for (const auto& [k, v] : change.items()) m[k] = v;
  return m;
}

// ---------------------------------------------------------------------------------------------
// plant.external

TEST(ExternalParse, AValidExternalPlantParsesWithItsDefaults) {
  const Scenario s = parse_scenario(Doc(), LiveParse());
  ASSERT_TRUE(s.external.has_value());
  EXPECT_DOUBLE_EQ(s.external->timeout, 0.2) << "the default timeout is 2 dt";
  EXPECT_EQ(s.external->max_rate, 1000.0);
  EXPECT_EQ(s.external->max_missed, 100);
  EXPECT_FALSE(s.external->safe_input.has_value());
  EXPECT_FALSE(s.external->modbus.has_value());
  const Scenario m = parse_scenario(Doc({{"modbus", Modbus()}}), LiveParse());
  ASSERT_TRUE(m.external->modbus.has_value());
  EXPECT_EQ(m.external->modbus->host, "127.0.0.1");
  ASSERT_EQ(m.external->modbus->measurements.size(), 2u);
  EXPECT_EQ(m.external->modbus->inputs[0].type, ModbusRegister::Type::uint32);
}

TEST(ExternalParse, BadTimingsNameTheirPath) {
  EXPECT_EQ(ErrorPath(Doc({{"timeout", 0}})), "plant.external.timeout");
  EXPECT_EQ(ErrorPath(Doc({{"timeout", -1}})), "plant.external.timeout");
  EXPECT_EQ(ErrorPath(Doc({{"timeout", 3601}})), "plant.external.timeout");
  EXPECT_EQ(ErrorPath(Doc({{"timeout", 3600}})), "<none>");
  EXPECT_EQ(ErrorPath(Doc({{"max_rate", 1001}})), "plant.external.max_rate");
  EXPECT_EQ(ErrorPath(Doc({{"max_rate", 0}})), "plant.external.max_rate");
  EXPECT_EQ(ErrorPath(Doc({{"max_missed", 0}})), "plant.external.max_missed");
  EXPECT_EQ(ErrorPath(Doc({{"safe_input", {0.1, 0.2}}})), "plant.external.safe_input");
  EXPECT_EQ(ErrorPath(Doc({{"safe_input", json::array()}})), "plant.external.safe_input");
  EXPECT_EQ(ErrorPath(Doc({{"safe_input", {0.2}}})), "<none>");
  EXPECT_EQ(ErrorPath(Doc({{"sample_time", 1}})), "plant.external.sample_time");
}

TEST(ExternalParse, AModbusHostMustBeFourDecimalOctets) {
  for (const char* host : {"localhost", "1.2.3", "256.1.1.1", "01.2.3.4", "1.2.3.4.", "1.2.3.4.5",
                           "", " 1.2.3.4", "1..3.4", "0x7f.0.0.1"})
    EXPECT_EQ(ErrorPath(Doc({{"modbus", Modbus({{"host", host}})}})), "plant.external.modbus.host")
        << "host \"" << host << "\"";
  for (const char* host : {"127.0.0.1", "0.0.0.0", "255.255.255.255", "10.0.12.7"})
    EXPECT_EQ(ErrorPath(Doc({{"modbus", Modbus({{"host", host}})}})), "<none>")
        << "host \"" << host << "\"";
}

TEST(ExternalParse, BadModbusRegistersNameTheirPath) {
  const std::string p = "plant.external.modbus.";
  EXPECT_EQ(ErrorPath(Doc({{"modbus", Modbus({{"measurements", {{{"register", 0}}}}})}})),
            p + "measurements")
      << "one register for two outputs";
  EXPECT_EQ(ErrorPath(Doc({{"modbus", Modbus({{"inputs", json::array()}})}})), p + "inputs");
  EXPECT_EQ(
      ErrorPath(
          Doc({{"modbus", Modbus({{"measurements",
                                   {{{"register", 0}, {"type", "bool"}}, {{"register", 1}}}}})}})),
      p + "measurements[0].type");
  EXPECT_EQ(
      ErrorPath(Doc(
          {{"modbus", Modbus({{"measurements",
                               {{{"register", 0}}, {{"register", 65535}, {"type", "int32"}}}}})}})),
      p + "measurements[1].register");
  EXPECT_EQ(ErrorPath(Doc(
                {{"modbus", Modbus({{"inputs", {{{"register", 65535}, {"type", "float32"}}}}})}})),
            p + "inputs[0].register");
  EXPECT_EQ(ErrorPath(Doc({{"modbus", Modbus({{"inputs", {{{"register", 65535}}}}})}})), "<none>")
      << "a 16-bit value fits in the last register";
  EXPECT_EQ(ErrorPath(Doc({{"modbus", Modbus({{"inputs", {{{"register", 65536}}}}})}})),
            p + "inputs[0].register");
  EXPECT_EQ(ErrorPath(Doc({{"modbus", Modbus({{"inputs", {{{"register", 3}, {"scale", 0}}}}})}})),
            p + "inputs[0].scale");
  EXPECT_EQ(ErrorPath(Doc({{"modbus", Modbus({{"port", 0}})}})), p + "port");
}

TEST(ExternalParse, AnExternalPlantIsALiveSessionsOnly) {
  ParseOptions po = LiveParse();
  po.allow_external = false;
  EXPECT_EQ(ErrorPath(Doc(), po), "plant.external");
}

TEST(ExternalParse, APlantIsExternalOrRecordedNotBoth) {
  json doc = Doc();
  doc["plant"]["recorded"] = {{"format", kRecordFormat},
                              {"exchanges", {{{"k", 0}, {"y", {0.0, 0.0}}, {"u", {0.1}}}}}};
  EXPECT_EQ(ErrorPath(doc), "plant.recorded");
}

// ---------------------------------------------------------------------------------------------
// plant.recorded

json RecordedDoc(const json& record) {
  json doc = Doc();
  doc["plant"].erase("external");
  doc["plant"]["recorded"] = record;
  return doc;
}

json ThreeSteps() {
  return {{"format", kRecordFormat},
          {"version", kRecordVersion},
          {"exchanges",
           {{{"k", 0}, {"y", {0.0, 0.0}}, {"u", {0.5}}},
            {{"k", 1}, {"missed", true}, {"u", {0.5}}},
            {{"k", 2}, {"y", {0.01, 0.0}}, {"x_true", {0.01, 0.0}}, {"u", {0.5}}}}}};
}

TEST(RecordedParse, AValidRecordGivesTheRunItsSteps) {
  const Scenario s = parse_scenario(RecordedDoc(ThreeSteps()));
  ASSERT_NE(s.recorded, nullptr);
  EXPECT_EQ(s.steps, 3) << "without a duration the record's steps";
  ASSERT_EQ(s.recorded->exchanges.size(), 3u);
  EXPECT_TRUE(s.recorded->exchanges[1].missed);
  EXPECT_TRUE(s.recorded->exchanges[1].y.empty());
  EXPECT_EQ(s.recorded->exchanges[2].x_true, (std::vector<double>{0.01, 0.0}));
}

TEST(RecordedParse, BadRecordsNameTheirPath) {
  EXPECT_EQ(ErrorPath(RecordedDoc("record.json"), ParseOptions{}), "plant.recorded")
      << "a file name is the command line's to read";
  json r = ThreeSteps();
  r["format"] = "csv";
  EXPECT_EQ(ErrorPath(RecordedDoc(r), ParseOptions{}), "plant.recorded.format");
  r = ThreeSteps();
  r["exchanges"][2]["k"] = 3;
  EXPECT_EQ(ErrorPath(RecordedDoc(r), ParseOptions{}), "plant.recorded.exchanges[2].k");
  r = ThreeSteps();
  r["exchanges"][0] = {{"k", 0}, {"missed", true}, {"u", {0.5}}};
  EXPECT_EQ(ErrorPath(RecordedDoc(r), ParseOptions{}), "plant.recorded.exchanges[0].missed");
  r = ThreeSteps();
  r["exchanges"][0]["y"] = {0.0};
  EXPECT_EQ(ErrorPath(RecordedDoc(r), ParseOptions{}), "plant.recorded.exchanges[0].y");
  r = ThreeSteps();
  r["exchanges"][2]["x_true"] = {0.0, 0.0, 0.0};
  EXPECT_EQ(ErrorPath(RecordedDoc(r), ParseOptions{}), "plant.recorded.exchanges[2].x_true");
  r = ThreeSteps();
  r["exchanges"][1]["u"] = {0.5, 0.5};
  EXPECT_EQ(ErrorPath(RecordedDoc(r), ParseOptions{}), "plant.recorded.exchanges[1].u");
  r = ThreeSteps();
  r["exchanges"] = json::array();
  EXPECT_EQ(ErrorPath(RecordedDoc(r), ParseOptions{}), "plant.recorded.exchanges");
  json doc = RecordedDoc(ThreeSteps());
  doc["duration"] = 0.4;
  EXPECT_EQ(ErrorPath(doc, ParseOptions{}), "duration") << "four steps of a three-step record";
  doc["duration"] = 0.2;
  EXPECT_EQ(ErrorPath(doc, ParseOptions{}), "<none>");
}

// ---------------------------------------------------------------------------------------------
// LiveSession::measure and miss

json Measurement(long k, const std::vector<double>& y) { return {{"k", k}, {"y", y}}; }

template <typename E, typename F>
std::string PathOf(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.path();
  }
  return "<no error>";
}

TEST(ExternalLive, AMeasurementIsAnsweredWithTheInputToApply) {
  auto live = Live(Doc());
  EXPECT_TRUE(live->external());
  EXPECT_FALSE(live->paced()) << "the server never steps an external session on its own";
  const json a = live->measure(Measurement(0, {0.0, 0.0}));
  std::set<std::string> keys;
  for (const auto& [k, v] : a.items()) keys.insert(k);
  EXPECT_EQ(keys, (std::set<std::string>{"k", "u", "alarm", "statistic", "response", "missed"}));
  EXPECT_EQ(a["k"], 0);
  ASSERT_TRUE(a["u"].is_array());
  ASSERT_EQ(a["u"].size(), 1u);
  EXPECT_GT(a["u"][0].get<double>(), 0.0) << "empty tanks to fill";
  EXPECT_EQ(a["alarm"], false);
  EXPECT_EQ(a["missed"], 0);
  EXPECT_EQ(live->k(), 1);
  EXPECT_EQ(live->expected_k(), 1);
  EXPECT_EQ(live->current_input(), a["u"].get<std::vector<double>>());
  ASSERT_EQ(live->exchanges().size(), 1u);
  EXPECT_EQ(live->exchanges()[0].y, (std::vector<double>{0.0, 0.0}));
}

TEST(ExternalLive, ARetryOfTheLastStepAnswersTheSameAndRunsNothing) {
  auto live = Live(Doc());
  live->measure(Measurement(0, {0.0, 0.0}));
  const json first = live->measure(Measurement(1, {0.01, 0.0}));
  const std::string samples = live->samples_csv(0, 100, 1);
  const json again = live->measure(Measurement(1, {0.01, 0.0}));
  EXPECT_EQ(again, first);
  const json other = live->measure(Measurement(1, {0.5, 0.5}));
  EXPECT_EQ(other, first) << "a retry is answered from the last answer, whatever its y";
  EXPECT_EQ(live->k(), 2);
  EXPECT_EQ(live->exchanges().size(), 2u);
  EXPECT_EQ(live->samples_csv(0, 100, 1), samples);
}

TEST(ExternalLive, AnotherStepThanTheExpectedOneSaysWhichIsExpected) {
  auto live = Live(Doc());
  for (long bad : {1L, 5L}) {
    try {
      live->measure(Measurement(bad, {0.0, 0.0}));
      ADD_FAILURE() << "expected a StepError for k = " << bad;
    } catch (const StepError& e) {
      EXPECT_EQ(e.expected_k(), 0);
    }
  }
  live->measure(Measurement(0, {0.0, 0.0}));
  live->measure(Measurement(1, {0.0, 0.0}));
  for (long bad : {0L, 3L, 100L}) {
    try {
      live->measure(Measurement(bad, {0.0, 0.0}));
      ADD_FAILURE() << "expected a StepError for k = " << bad;
    } catch (const StepError& e) {
      EXPECT_EQ(e.expected_k(), 2) << "k = " << bad;
    }
  }
  EXPECT_EQ(live->k(), 2);
}

TEST(ExternalLive, AnInvalidMeasurementNamesItsFieldAndChangesNothing) {
  auto live = Live(Doc());
  live->measure(Measurement(0, {0.0, 0.0}));
  const auto path = [&](const json& msg) {
    return PathOf<ScenarioError>([&] { live->measure(msg); });
  };
  EXPECT_EQ(path({{"k", 1}, {"y", {0.1}}}), "y");
  EXPECT_EQ(path({{"k", 1}, {"y", {0.1, 0.2, 0.3}}}), "y");
  EXPECT_EQ(path({{"k", 1}, {"y", 0.1}}), "y");
  EXPECT_EQ(path({{"k", 1}}), "y");
  EXPECT_EQ(path({{"k", 1}, {"y", {0.1, "a"}}}), "y[1]");
  EXPECT_EQ(path({{"k", 1}, {"y", {0.1, nullptr}}}), "y[1]");
  EXPECT_EQ(path({{"k", 1}, {"y", {0.1, 2e6}}}), "y[1]");
  EXPECT_EQ(path({{"k", 1}, {"y", {-1e300, 0.1}}}), "y[0]");
  EXPECT_EQ(path({{"k", 1}, {"y", {0.1, 0.1}}, {"x_true", {0.1}}}), "x_true");
  EXPECT_EQ(path({{"k", 1}, {"y", {0.1, 0.1}}, {"x_true", {0.1, 1e7}}}), "x_true[1]");
  EXPECT_EQ(path({{"k", 1}, {"y", {0.1, 0.1}}, {"u", {0.1}}}), "u");
  EXPECT_EQ(path({{"y", {0.1, 0.1}}}), "k");
  EXPECT_EQ(path({{"k", "1"}, {"y", {0.1, 0.1}}}), "k");
  EXPECT_EQ(path(json::array()), "");
  EXPECT_EQ(live->k(), 1);
  EXPECT_EQ(live->exchanges().size(), 1u);
  EXPECT_EQ(live->state(), State::running);
}

TEST(ExternalLive, SimulatedAndExternalSessionsRefuseEachOthersSteps) {
  json simulated = Doc();
  simulated["plant"].erase("external");
  simulated["pace"] = "manual";
  auto sim = Live(simulated);
  EXPECT_THROW(sim->measure(Measurement(0, {0.0, 0.0})), StateError);
  EXPECT_FALSE(sim->miss());
  auto ext = Live(Doc());
  EXPECT_THROW(ext->step(), StateError);
  EXPECT_THROW(ext->command({{"cmd", "step"}}), StateError);
  EXPECT_THROW(ext->command({{"cmd", "step"}, {"n", 3}}), StateError);
  EXPECT_THROW(ext->command({{"cmd", "pace"}, {"pace", "max"}}), StateError);
  EXPECT_EQ(ext->k(), 0);
  EXPECT_EQ(ext->commands().size(), 0u) << "a refused command is not logged";
}

TEST(ExternalLive, AMissNeedsAMeasurementBeforeIt) {
  auto live = Live(Doc());
  EXPECT_FALSE(live->miss());
  EXPECT_EQ(live->k(), 0);
  EXPECT_EQ(live->missed(), 0);
  EXPECT_TRUE(live->exchanges().empty());
}

TEST(ExternalLive, AMissHoldsTheLastInputOrTheSafeOne) {
  auto live = Live(Doc());
  const json a = live->measure(Measurement(0, {0.0, 0.0}));
  ASSERT_TRUE(live->miss());
  EXPECT_EQ(live->k(), 2);
  EXPECT_EQ(live->missed(), 1);
  EXPECT_EQ(live->current_input(), a["u"].get<std::vector<double>>());
  ASSERT_EQ(live->exchanges().size(), 2u);
  EXPECT_TRUE(live->exchanges()[1].missed);
  EXPECT_TRUE(live->exchanges()[1].y.empty());
  const json b = live->measure(Measurement(2, {0.0, 0.0}));
  EXPECT_EQ(b["missed"], 1) << "the answer counts the misses so far";
  const json r = live->result();
  ASSERT_TRUE(r.contains("external"));
  EXPECT_EQ(r["external"]["missed"], 1);
  EXPECT_EQ(r["external"]["measurements"], 2);
  EXPECT_EQ(r["external"]["first_missed"]["k"], 1);

  auto safe = Live(Doc({{"safe_input", {3.0}}}));  // beyond u's upper bound 1
  safe->measure(Measurement(0, {0.0, 0.0}));
  ASSERT_TRUE(safe->miss());
  EXPECT_EQ(safe->current_input(), (std::vector<double>{1.0})) << "the safe input, saturated";
  EXPECT_EQ(safe->exchanges()[1].u, (std::vector<double>{1.0}));
}

TEST(ExternalLive, ASessionStallsAfterMaxMissedInARowAndAMeasurementResumesIt) {
  auto live = Live(Doc({{"max_missed", 3}}));
  live->measure(Measurement(0, {0.0, 0.0}));
  for (int i = 0; i < 3; ++i) {
    EXPECT_FALSE(live->stalled()) << "after " << i << " misses";
    EXPECT_TRUE(live->miss()) << "miss " << i;
  }
  EXPECT_TRUE(live->stalled());
  EXPECT_FALSE(live->miss());
  EXPECT_EQ(live->k(), 4);
  EXPECT_EQ(live->consecutive_missed(), 3);
  EXPECT_EQ(live->external_json()["stalled"], true);
  live->measure(Measurement(4, {0.0, 0.0}));
  EXPECT_FALSE(live->stalled());
  EXPECT_EQ(live->consecutive_missed(), 0);
  EXPECT_EQ(live->missed(), 3);
  EXPECT_TRUE(live->miss());
  EXPECT_EQ(live->k(), 6);
}

TEST(ExternalLive, AFullRecordFinishesTheSession) {
  LiveOptions o;
  o.max_record_bytes = 1;
  auto live = Live(Doc(), o);
  const json a = live->measure(Measurement(0, {0.0, 0.0}));
  EXPECT_EQ(live->state(), State::finished);
  EXPECT_EQ(live->external_json()["record_full"], true);
  EXPECT_EQ(live->measure(Measurement(0, {0.0, 0.0})), a) << "its last answer is still retried";
  EXPECT_THROW(live->measure(Measurement(1, {0.0, 0.0})), StateError);
  EXPECT_FALSE(live->miss());
  EXPECT_EQ(live->k(), 1);
}

// ---------------------------------------------------------------------------------------------
// The record, the exchanges' rows, and a replay on them

// The coupled tanks the test simulates, driven by a live session's answers: measurements (with
// the true state every other step), misses at the steps given, and commands at theirs.
struct Rig {
  std::unique_ptr<LiveSession> live;
  std::unique_ptr<engine::Plant> plant;
  engine::Vec x;
  std::vector<LoggedCommand> log;

  explicit Rig(const json& doc) : live(Live(doc)) {
    plant = engine::make_plant(live->scenario().run.plant);
    x = live->scenario().run.plant.x0;
  }
  void command(const json& cmd) {
    const long k = live->k();
    const json answer = live->command(cmd);
    log.push_back({answer["seq"].get<long>(), k, cmd});
  }
  void run(long steps, const std::set<long>& misses = {}) {
    for (long i = 0; i < steps; ++i) {
      const long k = live->k();
      if (misses.count(k)) {
        ASSERT_TRUE(live->miss()) << "k = " << k;
      } else {
        double y[engine::kMaxDim];
        plant->true_output(x.data(), y);
        json msg = Measurement(k, {y[0], y[1]});
        if (k % 2 == 0) msg["x_true"] = {x[0], x[1]};
        live->measure(msg);
      }
      engine::Vec next(x.size());
      plant->true_step(x.data(), live->current_input().data(), next.data());
      x = next;
    }
  }
};

void ExpectSameExchanges(const std::vector<Exchange>& a, const std::vector<Exchange>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].k, b[i].k) << "exchange " << i;
    EXPECT_EQ(a[i].missed, b[i].missed) << "exchange " << i;
    EXPECT_EQ(a[i].y, b[i].y) << "exchange " << i;
    EXPECT_EQ(a[i].x_true, b[i].x_true) << "exchange " << i;
    EXPECT_EQ(a[i].u, b[i].u) << "exchange " << i;
  }
}

json SensorBias(double start) {
  return {{"cmd", "attack"},
          {"channel", "sensor"},
          {"index", 0},
          {"start", start},
          {"profile", {{"type", "bias"}, {"value", -0.1}}}};
}

TEST(ExternalRecord, TheRecordAndTheExchangeRowsRoundTrip) {
  Rig rig(Doc());
  rig.run(12, {3, 4, 9});
  rig.command(SensorBias(1.5));
  rig.run(8);
  const Record r = rig.live->record(Doc());
  EXPECT_EQ(r.scenario, Doc());
  EXPECT_EQ(r.commands, rig.live->commands());
  ExpectSameExchanges(r.exchanges, rig.live->exchanges());

  const json text = json::parse(record_json(r).dump());
  const Record back = parse_record(text, "record", 2, 2, 1);
  EXPECT_EQ(back.scenario, r.scenario);
  EXPECT_EQ(back.commands, r.commands);
  ExpectSameExchanges(back.exchanges, r.exchanges);

  std::vector<double> rows;
  EXPECT_EQ(rig.live->exchange_rows(0, rows), 0);
  ASSERT_EQ(rows.size(), 20u * static_cast<std::size_t>(rig.live->exchange_width()));
  ExpectSameExchanges(LiveSession::exchanges_of_rows(rows, rig.live->plant_dims()),
                      rig.live->exchanges());
  // From a step on, as a store appends them.
  std::vector<double> tail;
  EXPECT_EQ(rig.live->exchange_rows(9, tail), 9);
  const std::vector<Exchange> from9 = LiveSession::exchanges_of_rows(tail, rig.live->plant_dims());
  ExpectSameExchanges(
      from9, std::vector<Exchange>(rig.live->exchanges().begin() + 9, rig.live->exchanges().end()));
  // The run did have misses, and steps with and without the true state.
  EXPECT_TRUE(r.exchanges[9].missed);
  EXPECT_FALSE(r.exchanges[10].x_true.empty());
  EXPECT_TRUE(r.exchanges[11].x_true.empty());
}

TEST(ExternalRecord, AReplayOnTheExchangesAnswersAsTheSessionDid) {
  Rig rig(Doc());
  rig.run(40, {12, 13, 25});
  rig.command(SensorBias(6.0));  // from k = 60, given at k = 40
  rig.run(60, {70});
  rig.command({{"cmd", "set"}, {"params", {{"detector.threshold", 0.2}}}});
  rig.run(30);
  ASSERT_EQ(rig.live->k(), 130);
  const json result = rig.live->result();
  ASSERT_FALSE(result["alarms"].empty()) << "expected the bias to be detected";

  auto again = Live(Doc());
  const std::vector<Exchange> exchanges = rig.live->exchanges();
  const ReplayStats stats = replay(*again, rig.log, 1000, {}, &exchanges);
  EXPECT_EQ(again->k(), 130) << "the replay stops where the exchanges end";
  EXPECT_EQ(stats.commands, 2);
  ExpectSameExchanges(again->exchanges(), exchanges);
  EXPECT_EQ(again->result()["alarms"], result["alarms"]);
  EXPECT_EQ(again->result(), result);
  EXPECT_EQ(again->commands(), rig.live->commands());
  EXPECT_EQ(again->samples_csv(0, 1000, 1), rig.live->samples_csv(0, 1000, 1));
}

// The record's command log says at which step each command took effect, an attack's being its
// start: one given before its start, with another command after it, still replays (as
// `tubeguard replay` runs it), the other command at the step it was given.
TEST(ExternalRecord, ARecordsCommandsReplayWhereTheyTookEffect) {
  Rig rig(Doc());
  rig.run(40);
  rig.command(SensorBias(6.0));  // given at k = 40, starts at k = 60
  rig.run(5);
  rig.command({{"cmd", "set"}, {"params", {{"detector.threshold", 0.2}}}});
  rig.run(35);
  const Record r = rig.live->record(Doc());
  ASSERT_EQ(r.commands.size(), 2u);
  EXPECT_EQ(r.commands[0]["k"], 60) << "the log's k of an attack is its start";
  EXPECT_EQ(r.commands[1]["k"], 45);
  const std::vector<LoggedCommand> log = logged_commands(r.commands, "record.commands");
  ASSERT_EQ(log.size(), 2u);
  EXPECT_EQ(log[0].seq, 0);
  EXPECT_EQ(log[1].seq, 1);
  EXPECT_LE(log[0].k, 45);
  EXPECT_GE(log[0].k, 40);
  EXPECT_EQ(log[1].k, 45);
  EXPECT_EQ(log[0].command, SensorBias(6.0));

  // The entries' own steps go back (60, then 45): a replay at them is refused.
  std::vector<LoggedCommand> as_logged = log;
  as_logged[0].k = 60;
  auto refused = Live(Doc());
  EXPECT_THROW(replay(*refused, as_logged, 1000, {}, &r.exchanges), ReplayError);

  auto again = Live(Doc());
  replay(*again, log, 1000, {}, &r.exchanges);
  EXPECT_EQ(again->k(), 80);
  EXPECT_EQ(again->commands(), rig.live->commands());
  EXPECT_EQ(again->result(), rig.live->result());
  ExpectSameExchanges(again->exchanges(), r.exchanges);

  EXPECT_EQ(PathOf<ScenarioError>([] { logged_commands(json::array({{{"k", 1}}}), "c"); }), "c[0]");
  EXPECT_EQ(PathOf<ScenarioError>([] { logged_commands(json::object(), "c"); }), "c");
}

// run_scenario on a scenario whose plant is the record: the same controller gives the same
// inputs and alarms; another tube radius answers otherwise, and says where from.
TEST(ExternalRecord, ARecordedPlantReplaysTheRunAndSaysWhereItsInputsDiffer) {
  json doc = Doc();
  doc["attacks"] = {{{"channel", "sensor"},
                     {"index", 0},
                     {"start", 6.0},
                     {"profile", {{"type", "bias"}, {"value", -0.1}}}}};
  Rig rig(doc);
  rig.run(120, {30, 31, 77});
  const json live_result = rig.live->result();
  ASSERT_FALSE(live_result["alarms"].empty()) << "expected the bias to be detected";

  json recorded = doc;
  recorded["plant"].erase("external");
  recorded["plant"]["recorded"] = record_json(rig.live->record(doc));
  const RunResult same = run_scenario(parse_scenario(recorded));
  const json& replay = same.document["replay"];
  EXPECT_EQ(replay["steps"], 120);
  EXPECT_EQ(replay["missed"], 3);
  EXPECT_EQ(replay["inputs_differ"], 0);
  EXPECT_TRUE(replay["first_input_difference"].is_null());
  EXPECT_EQ(same.document["alarms"], live_result["alarms"]);

  recorded["controller"]["tube"]["radius"] = 0.05;
  const RunResult other = run_scenario(parse_scenario(recorded));
  const json& differ = other.document["replay"];
  EXPECT_GT(differ["inputs_differ"].get<long>(), 0);
  ASSERT_TRUE(differ["first_input_difference"].is_object());
  EXPECT_GT(differ["first_input_difference"]["k"].get<long>(), 0);
  EXPECT_GT(differ["max_input_difference"].get<double>(), 0.0);
}

}  // namespace
}  // namespace tubeguard::api
