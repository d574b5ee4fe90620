// Integration tests of `tubeguard serve` over real HTTP on loopback. Every test starts its own
// server process on an ephemeral port (see harness.hpp), so the tests are independent.
//
// Engine steps cost a few milliseconds each, so the scenarios are short (10 s of plant time at
// dt = 0.1 is 100 steps) and run at pace "max" or "manual" unless a test is about real time.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cmath>
#include <filesystem>

#include "harness.hpp"
#include "render/render.hpp"

namespace tubeguard::test {
namespace {

using namespace std::chrono_literals;

// ---- Documents --------------------------------------------------------------------------------

// Starts at the setpoint (no filling transient), a sensor bias on tank 1 from t = 3 s.
json short_sensor_attack() {
  return json::parse(R"({
    "name": "short-sensor-bias",
    "description": "Starts at the setpoint; a -0.1 bias on sensor 1 from t = 3 s.",
    "plant": {"x0": [0.8, 0.8]},
    "attacks": [{"channel": "sensor", "index": 0, "start": 3.0,
                 "profile": {"type": "bias", "value": -0.1}}],
    "duration": 10.0,
    "expect": {"no_alarm_before": 3.0, "alarm_between": [3.0, 9.0]}
  })");
}

// Noise and an actuator sine attack.
json short_actuator_attack() {
  return json::parse(R"({
    "name": "short-actuator-sine",
    "plant": {"x0": [0.7, 0.75]},
    "noise": {"sensor_std": [0.002, 0.002], "seed": 11},
    "attacks": [{"channel": "actuator", "index": 0, "start": 2.0,
                 "profile": {"type": "sine", "amplitude": 0.3, "period": 2.0}}],
    "duration": 8.0
  })");
}

// Nominal with noise, a wider tube and a live event.
json short_nominal_noise() {
  return json::parse(R"({
    "name": "short-nominal-noise",
    "plant": {"x0": [0.8, 0.8]},
    "controller": {"tube": {"radius": 0.02}},
    "noise": {"sensor_std": [0.001, 0.001], "seed": 3},
    "events": [{"at": 3.0, "set": {"detector.threshold": 0.2}}],
    "duration": 6.0
  })");
}

// An open-ended live document at the given pace.
json live_doc(const json& pace, const std::string& name = "live") {
  return {{"name", name}, {"plant", {{"x0", {0.8, 0.8}}}}, {"pace", pace}};
}

json with_pace(json doc, const json& pace) {
  doc["pace"] = pace;
  return doc;
}

// The result without what depends on wall-clock time.
json comparable(json result) {
  if (result.contains("solver") && result["solver"].is_object())
    for (const char* k : {"median_ms", "p90_ms", "max_ms"}) result["solver"].erase(k);
  result.erase("session");
  result.erase("links");
  return result;
}

std::string first_difference(const std::string& a, const std::string& b) {
  std::size_t i = 0;
  while (i < a.size() && i < b.size() && a[i] == b[i]) ++i;
  if (i == a.size() && i == b.size()) return "identical";
  const std::size_t line = static_cast<std::size_t>(std::count(a.begin(), a.begin() + i, '\n')) + 1;
  auto around = [&](const std::string& s) {
    const std::size_t from = s.rfind('\n', i == 0 ? 0 : i - 1);
    const std::size_t start = from == std::string::npos ? 0 : from + 1;
    return s.substr(start, std::min<std::size_t>(160, s.size() - start));
  };
  return "first difference at byte " + std::to_string(i) + " (line " + std::to_string(line) +
         "): expected line '" + around(a) + "', got '" + around(b) + "' (sizes " +
         std::to_string(a.size()) + " vs " + std::to_string(b.size()) + ")";
}

// ---- Fixtures ---------------------------------------------------------------------------------

class ServerTest : public ::testing::Test {
 protected:
  // Two steppers whatever the machine, so that sessions share a stepper or do not as a test
  // arranges: a new session goes to the stepper with the fewest unfinished sessions, ties to
  // the first.
  static constexpr int kSteppers = 2;
  virtual std::vector<std::string> server_args() {
    return {"--listen", "127.0.0.1:0", "--steppers", std::to_string(kSteppers)};
  }
  virtual std::string token() { return ""; }

  void SetUp() override {
    ::signal(SIGPIPE, SIG_IGN);
    ASSERT_TRUE(server_.start(server_args()))
        << "expected the server to log 'listening on http://127.0.0.1:PORT'; "
           "got stderr:\n"
        << server_.stderr_text();
    client_ = std::make_unique<HttpClient>(server_.port(), token());
  }

  void TearDown() override {
    client_.reset();
    server_.stop();
  }

  HttpClient& client() { return *client_; }
  unsigned short port() const { return server_.port(); }

  // POST /v1/sessions; fails the test unless 201. Returns the session id.
  std::string create(const json& doc) {
    const HttpResponse r = client().post("/v1/sessions", doc);
    EXPECT_EQ(r.status, 201) << "creating " << doc.dump() << ": " << r.describe();
    const json b = r.json_body();
    if (r.status != 201 || !b.is_object() || !b.contains("id")) return "";
    return b["id"].get<std::string>();
  }

  json describe(const std::string& id) {
    const HttpResponse r = client().get("/v1/sessions/" + id);
    EXPECT_EQ(r.status, 200) << r.describe();
    return r.json_body();
  }

  HttpResponse command(const std::string& id, const json& cmd) {
    return client().post("/v1/sessions/" + id + "/commands", cmd, 60s);
  }

  // A command that must succeed; returns its answer.
  json command_ok(const std::string& id, const json& cmd) {
    const HttpResponse r = command(id, cmd);
    EXPECT_EQ(r.status, 200) << "command " << cmd.dump() << ": " << r.describe();
    return r.json_body();
  }

  // Polls the session until `pred(description)` holds; returns the last description.
  template <typename Pred>
  json wait_for(const std::string& id, Pred pred, std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    json d;
    do {
      d = describe(id);
      if (d.is_object() && pred(d)) return d;
      std::this_thread::sleep_for(20ms);
    } while (Clock::now() < deadline);
    return d;
  }

  json wait_finished(const std::string& id, std::chrono::milliseconds timeout = 60s) {
    return wait_for(
        id, [](const json& d) { return d["state"] == "finished" || d["state"] == "failed"; },
        timeout);
  }

  // Makes 30 explicit steps in a witness session on every stepper, then deletes them. A
  // stepper gives each of its sessions a turn per round and runs one explicit step per round,
  // so every other session had 30 chances to step meanwhile, however fast or slow this machine
  // is: a count to wait for instead of a sleep. With at most one other unfinished session, the
  // witnesses land one on each stepper (fewest sessions first), as /metrics shows.
  void let_the_steppers_go_round() {
    std::vector<std::string> ids;
    for (int i = 0; i < kSteppers; ++i)
      ids.push_back(create({{"name", "witness"},
                            {"plant", {{"x0", {0.8, 0.8}}}},
                            {"pace", "manual"},
                            {"duration", 3.0}}));
    const std::string metrics = client().get("/metrics").body;
    for (int i = 0; i < kSteppers; ++i)
      EXPECT_EQ(metrics.find("tubeguard_stepper_sessions{stepper=\"" + std::to_string(i) + "\"} 0"),
                std::string::npos)
          << "expected a witness on every stepper:\n"
          << metrics;
    for (const auto& id : ids) {
      EXPECT_EQ(command_ok(id, {{"cmd", "step"}, {"n", 30}}).value("k_end", -1L), 30);
      EXPECT_EQ(client().del("/v1/sessions/" + id).status, 200);
    }
  }

  // Expects an error response of the contract's shape, with `status` and (if given) `path`.
  void expect_error(const HttpResponse& r, int status, const std::optional<std::string>& path,
                    const std::string& what) {
    EXPECT_EQ(r.status, status) << what << ": expected status " << status << ", got "
                                << r.describe();
    const json b = r.json_body();
    ASSERT_TRUE(b.is_object() && b.contains("error") && b["error"].is_object())
        << what << ": expected {\"error\":{code,message,path}}, got " << r.body;
    const json& e = b["error"];
    EXPECT_TRUE(e.contains("code") && e["code"].is_string()) << what << ": " << r.body;
    EXPECT_TRUE(e.contains("message") && e["message"].is_string()) << what << ": " << r.body;
    EXPECT_TRUE(e.contains("path")) << what << ": " << r.body;
    if (path) {
      EXPECT_EQ(e.value("path", json()), json(*path))
          << what << ": expected error path '" << *path << "', got " << r.body;
    }
    EXPECT_EQ(r.header("content-type").rfind("application/json", 0), 0u)
        << what << ": expected a JSON error, got content type '" << r.header("content-type") << "'";
  }

  ServerProcess server_;
  std::unique_ptr<HttpClient> client_;
};

// ---- Health, sessions -------------------------------------------------------------------------

TEST_F(ServerTest, HealthAnswersOkWithVersionAndSessionCount) {
  const HttpResponse r = client().get("/v1/health");
  ASSERT_EQ(r.status, 200) << r.describe();
  const json b = r.json_body();
  EXPECT_EQ(b.value("status", ""), "ok") << r.body;
  EXPECT_TRUE(b.contains("version") && b["version"].is_string()) << r.body;
  EXPECT_EQ(b.value("sessions", -1), 0) << r.body;
}

TEST_F(ServerTest, CreatingASessionAnswers201WithIdStateLinksAndLocation) {
  const HttpResponse r = client().post("/v1/sessions", live_doc("manual", "created"));
  ASSERT_EQ(r.status, 201) << r.describe();
  const json b = r.json_body();
  ASSERT_TRUE(b.is_object()) << r.body;
  ASSERT_TRUE(b.contains("id") && b["id"].is_string() && !b["id"].get<std::string>().empty())
      << r.body;
  const std::string id = b["id"];
  EXPECT_EQ(b.value("state", ""), "running") << r.body;
  EXPECT_EQ(b.value("name", ""), "created") << r.body;
  EXPECT_EQ(b.value("pace", json()), "manual") << r.body;
  EXPECT_EQ(b.value("k", -1), 0) << r.body;
  EXPECT_EQ(b.value("steps", json(0)), json(nullptr)) << "no duration: open-ended; " << r.body;
  EXPECT_EQ(r.header("location"), "/v1/sessions/" + id);
  ASSERT_TRUE(b.contains("links")) << r.body;
  for (const char* link : {"self", "commands", "samples", "result", "alarms", "stream"})
    EXPECT_TRUE(b["links"].contains(link)) << "expected links." << link << " in " << r.body;
  EXPECT_EQ(b["links"].value("self", ""), "/v1/sessions/" + id);
  // The links lead somewhere.
  for (const char* link : {"self", "commands", "samples", "result", "alarms"}) {
    const HttpResponse l = client().get(b["links"][link].get<std::string>());
    EXPECT_EQ(l.status, 200) << "GET links." << link << ": " << l.describe();
  }
  EXPECT_EQ(client().get("/v1/health").json_body().value("sessions", -1), 1);
}

TEST_F(ServerTest, ListingSessionsShowsEveryCreatedSession) {
  EXPECT_EQ(client().get("/v1/sessions").json_body(), json({{"sessions", json::array()}}));
  const std::string a = create(live_doc("manual", "a"));
  const std::string b = create(live_doc("manual", "b"));
  const HttpResponse r = client().get("/v1/sessions");
  ASSERT_EQ(r.status, 200) << r.describe();
  const json list = r.json_body().value("sessions", json::array());
  ASSERT_EQ(list.size(), 2u) << r.body;
  std::vector<std::string> ids;
  for (const auto& s : list) ids.push_back(s.value("id", ""));
  EXPECT_NE(std::find(ids.begin(), ids.end(), a), ids.end())
      << "expected " << a << " in " << r.body;
  EXPECT_NE(std::find(ids.begin(), ids.end(), b), ids.end())
      << "expected " << b << " in " << r.body;
}

TEST_F(ServerTest, GettingASessionShowsItsStateAndParameters) {
  const std::string id = create(with_pace(short_sensor_attack(), "manual"));
  const json d = describe(id);
  EXPECT_EQ(d.value("id", ""), id);
  EXPECT_EQ(d.value("name", ""), "short-sensor-bias");
  EXPECT_EQ(d.value("state", ""), "running");
  EXPECT_EQ(d.value("steps", json()), 100) << d.dump();
  EXPECT_DOUBLE_EQ(d.value("dt", 0.0), 0.1);
  EXPECT_EQ(d.value("attacks", -1), 1) << d.dump();
  ASSERT_TRUE(d.contains("parameters")) << d.dump();
  EXPECT_DOUBLE_EQ(d["parameters"].value("controller.tube.radius", 0.0), 0.01) << d.dump();
}

TEST_F(ServerTest, EveryRepositoryScenarioIsAcceptedAsASession) {
  std::size_t n = 0;
  for (const auto& f : std::filesystem::directory_iterator(TUBEGUARD_SCENARIO_DIR)) {
    if (f.path().extension() != ".json") continue;
    json doc = json::parse(read_file(f.path().string()), nullptr, false);
    ASSERT_TRUE(doc.is_object()) << f.path();
    const HttpResponse r = client().post("/v1/sessions", with_pace(doc, "manual"));
    EXPECT_EQ(r.status, 201) << f.path().filename() << ": " << r.describe();
    EXPECT_EQ(r.json_body().value("name", ""), doc.value("name", "")) << f.path().filename();
    ++n;
  }
  EXPECT_GE(n, 1u) << "expected scenarios in " << TUBEGUARD_SCENARIO_DIR;
}

TEST_F(ServerTest, DeletingASessionMakesItUnknown) {
  const std::string id = create(live_doc("manual"));
  const HttpResponse del = client().del("/v1/sessions/" + id);
  EXPECT_EQ(del.status, 200) << del.describe();
  for (const std::string suffix : {"", "/samples", "/commands", "/result", "/alarms"}) {
    const HttpResponse r = client().get("/v1/sessions/" + id + suffix);
    expect_error(r, 404, std::nullopt, "GET a deleted session" + suffix);
  }
  expect_error(client().del("/v1/sessions/" + id), 404, std::nullopt, "DELETE twice");
  EXPECT_EQ(client().get("/v1/sessions").json_body()["sessions"].size(), 0u);
}

// ---- Commands ---------------------------------------------------------------------------------

TEST_F(ServerTest, AnAttackCommandLeadsToAnAlarmInTheSamplesAndInTheStream) {
  const std::string id = create(live_doc("manual", "live-attack"));
  SseReader sse;
  ASSERT_EQ(sse.open(port(), "/v1/sessions/" + id + "/stream?every=1"), 200) << sse.head();
  EXPECT_NE(sse.head().find("text/event-stream"), std::string::npos) << sse.head();
  const auto first = sse.next(20s);
  ASSERT_TRUE(first) << "expected a first 'state' event";
  EXPECT_EQ(first->event, "state");
  EXPECT_EQ(first->json_data().value("id", ""), id) << first->data;

  command_ok(id, {{"cmd", "step"}, {"n", 5}});
  const json attack = command_ok(id, {{"cmd", "attack"},
                                      {"channel", "sensor"},
                                      {"index", 0},
                                      {"profile", {{"type", "bias"}, {"value", -0.2}}}});
  EXPECT_EQ(attack.value("k", -1), 5)
      << "an attack starting now takes effect at the current k; " << attack.dump();
  EXPECT_EQ(attack.value("id", -1), 0) << attack.dump();
  const json set = command_ok(id, {{"cmd", "set"}, {"params", {{"controller.tube.radius", 0.02}}}});
  EXPECT_EQ(set.value("k", -1), 5) << set.dump();
  EXPECT_DOUBLE_EQ(describe(id)["parameters"].value("controller.tube.radius", 0.0), 0.02);

  const json steps = command_ok(id, {{"cmd", "step"}, {"n", 60}});
  EXPECT_EQ(steps.value("k_end", -1), 65) << steps.dump();

  const auto alarm = sse.until("alarm", 30s);
  ASSERT_TRUE(alarm) << "expected an 'event: alarm' in the stream; saw " << sse.seen().size()
                     << " events";
  const json a = alarm->json_data();
  EXPECT_TRUE(a.contains("k") && a.contains("t") && a.contains("statistic")) << alarm->data;
  const long alarm_k = a.value("k", -1L);
  EXPECT_GE(alarm_k, 5) << "no alarm before the attack; " << alarm->data;
  // Samples and command events came through the stream too.
  bool saw_sample = false, saw_command = false;
  for (const auto& ev : sse.seen()) {
    saw_sample = saw_sample || ev.event == "sample";
    saw_command = saw_command || ev.event == "command";
  }
  EXPECT_TRUE(saw_sample) << "expected 'sample' events in the stream";
  EXPECT_TRUE(saw_command) << "expected 'command' events in the stream";

  const HttpResponse s = client().get("/v1/sessions/" + id + "/samples?format=json");
  ASSERT_EQ(s.status, 200) << s.describe();
  const json rows = s.json_body().value("samples", json::array());
  ASSERT_EQ(rows.size(), 65u) << "expected 65 samples";
  std::vector<long> alarm_ks;
  for (const auto& row : rows) {
    if (row.value("alarm", false)) alarm_ks.push_back(row.value("k", -1L));
    if (row.value("k", -1L) >= 5) {
      EXPECT_DOUBLE_EQ(row["ya"][0].get<double>(), -0.2) << "sensor attack in ya1: " << row.dump();
    }
  }
  ASSERT_FALSE(alarm_ks.empty()) << "expected an alarm row in the samples";
  EXPECT_EQ(alarm_ks.front(), alarm_k) << "the stream's first alarm is the samples' first";

  const json alarms = client().get("/v1/sessions/" + id + "/alarms").json_body();
  ASSERT_FALSE(alarms.value("alarms", json::array()).empty()) << alarms.dump();
  EXPECT_EQ(alarms["alarms"][0].value("k", -1L), alarm_k) << alarms.dump();
  EXPECT_GE(describe(id).value("alarms", 0), 1);
}

TEST_F(ServerTest, TheStreamSendsEveryNthSample) {
  const std::string id = create(live_doc("manual"));
  SseReader sse;
  ASSERT_EQ(sse.open(port(), "/v1/sessions/" + id + "/stream?every=5"), 200) << sse.head();
  command_ok(id, {{"cmd", "step"}, {"n", 12}});
  std::vector<long> ks;
  while (auto ev = sse.next(20s)) {
    if (ev->event == "sample") ks.push_back(ev->json_data().value("k", -1L));
    if (ks.size() == 3) break;
  }
  EXPECT_EQ(ks, (std::vector<long>{0, 5, 10}));
}

TEST_F(ServerTest, CommandAnswersReportTheirStepAndAreListedInOrder) {
  const std::string id = create(live_doc("manual"));
  std::vector<json> sent = {
      {{"cmd", "step"}, {"n", 3}},
      {{"cmd", "set"}, {"params", {{"detector.threshold", 0.3}}}},
      {{"cmd", "attack"},
       {"channel", "actuator"},
       {"profile", {{"type", "bias"}, {"value", 0.1}}},
       {"start", 0.6},
       {"duration", 0.5}},
      {{"cmd", "step"}, {"n", 4}},
      {{"cmd", "stop_attack"}, {"id", 0}},
      {{"cmd", "ack_alarm"}},
  };
  const std::vector<long> expected_k = {0, 3, 6, 3, 7, 7};
  std::vector<json> answers;
  for (std::size_t i = 0; i < sent.size(); ++i) {
    answers.push_back(command_ok(id, sent[i]));
    EXPECT_EQ(answers.back().value("k", -1L), expected_k[i])
        << "command " << sent[i].dump() << " answered " << answers.back().dump();
    EXPECT_EQ(answers.back().value("cmd", ""), sent[i]["cmd"]) << answers.back().dump();
    EXPECT_EQ(answers.back().value("seq", -1L), static_cast<long>(i)) << answers.back().dump();
  }
  EXPECT_EQ(answers[2].value("end", json()), json(1.1)) << answers[2].dump();
  const HttpResponse r = client().get("/v1/sessions/" + id + "/commands");
  ASSERT_EQ(r.status, 200) << r.describe();
  const json log = r.json_body().value("commands", json::array());
  ASSERT_EQ(log.size(), sent.size()) << r.body;
  for (std::size_t i = 0; i < sent.size(); ++i) {
    EXPECT_EQ(log[i].value("seq", -1L), static_cast<long>(i)) << log[i].dump();
    EXPECT_EQ(log[i].value("command", json()), sent[i]) << log[i].dump();
    EXPECT_EQ(log[i].value("k", -1L), expected_k[i]) << log[i].dump();
    EXPECT_EQ(log[i].value("answer", json()), answers[i]) << log[i].dump();
  }
}

TEST_F(ServerTest, PauseStepResumeAndPaceControlTheClock) {
  const std::string id = create(live_doc(10.0, "real-time"));  // 100 steps a second at most
  wait_for(
      id, [](const json& d) { return d.value("k", 0) >= 3; }, 30s);

  const json pause = command_ok(id, {{"cmd", "pause"}});
  EXPECT_EQ(pause.value("cmd", ""), "pause");
  const json paused = describe(id);
  EXPECT_EQ(paused.value("state", ""), "paused") << paused.dump();
  const long k0 = paused.value("k", -1L);
  EXPECT_EQ(pause.value("k", -2L), k0) << "pause takes effect at the k it reports";
  let_the_steppers_go_round();
  EXPECT_EQ(describe(id).value("k", -1L), k0)
      << "a paused session does not step while another one makes 30 steps";

  const json step = command_ok(id, {{"cmd", "step"}, {"n", 7}});
  EXPECT_EQ(step.value("k", -1L), k0) << step.dump();
  EXPECT_EQ(step.value("steps", -1L), 7) << step.dump();
  EXPECT_EQ(step.value("k_end", -1L), k0 + 7) << step.dump();
  const json after = describe(id);
  EXPECT_EQ(after.value("k", -1L), k0 + 7) << "step n advances k by exactly n";
  EXPECT_EQ(after.value("state", ""), "paused") << after.dump();
  const json one = command_ok(id, {{"cmd", "step"}});
  EXPECT_EQ(one.value("k_end", -1L), k0 + 8) << "step without n is one step; " << one.dump();

  const json resume = command_ok(id, {{"cmd", "resume"}});
  EXPECT_EQ(resume.value("k", -1L), k0 + 8) << resume.dump();
  const json running = wait_for(
      id, [&](const json& d) { return d.value("k", 0L) > k0 + 10; }, 30s);
  EXPECT_EQ(running.value("state", ""), "running") << running.dump();
  EXPECT_GT(running.value("k", 0L), k0 + 10) << "a resumed session steps again";

  // Pace "manual": it stays running but steps only on request.
  const json manual = command_ok(id, {{"cmd", "pace"}, {"pace", "manual"}});
  EXPECT_EQ(manual.value("pace", json()), "manual") << manual.dump();
  const long km = describe(id).value("k", -1L);
  EXPECT_EQ(km, manual.value("k", -2L)) << "no step after the pace change took effect";
  let_the_steppers_go_round();
  const json still = describe(id);
  EXPECT_EQ(still.value("k", -1L), km)
      << "at pace manual, no step while another session makes 30; " << still.dump();
  EXPECT_EQ(still.value("state", ""), "running") << still.dump();
  EXPECT_EQ(still.value("pace", json()), "manual") << still.dump();
  EXPECT_EQ(command_ok(id, {{"cmd", "step"}, {"n", 2}}).value("k_end", -1L), km + 2)
      << "at pace manual, step works while running";

  // Back to real time, twice as fast.
  const json fast = command_ok(id, {{"cmd", "pace"}, {"pace", 20}});
  EXPECT_EQ(fast.value("pace", json()), json(20.0)) << fast.dump();
  const json moving = wait_for(
      id, [&](const json& d) { return d.value("k", 0L) > km + 5; }, 30s);
  EXPECT_GT(moving.value("k", 0L), km + 5) << moving.dump();
  EXPECT_EQ(moving.value("pace", json()), json(20.0)) << moving.dump();
}

TEST_F(ServerTest, StepWhileRunningInRealTimeIsAConflict) {
  const std::string id = create(live_doc(1.0));
  expect_error(command(id, {{"cmd", "step"}, {"n", 1}}), 409, std::nullopt,
               "step while running at real-time pace");
  expect_error(command(id, {{"cmd", "resume"}}), 409, std::nullopt, "resume while running");
  command_ok(id, {{"cmd", "pause"}});
  expect_error(command(id, {{"cmd", "pause"}}), 409, std::nullopt, "pause while paused");
}

TEST_F(ServerTest, AckAlarmAcknowledgesTheUnacknowledgedAlarms) {
  const std::string id = create(with_pace(short_sensor_attack(), "manual"));
  command_ok(id, {{"cmd", "step"}, {"n", 90}});
  const json d = describe(id);
  const long alarms = d.value("alarms", 0L);
  ASSERT_GE(alarms, 1) << "expected the sensor bias to raise an alarm by k = 90; " << d.dump();
  EXPECT_EQ(d.value("unacknowledged_alarms", -1L), alarms) << d.dump();
  const json ack = command_ok(id, {{"cmd", "ack_alarm"}});
  EXPECT_EQ(ack.value("acknowledged", -1L), alarms) << ack.dump();
  EXPECT_EQ(ack.value("k", -1L), 90) << ack.dump();
  const json after = describe(id);
  EXPECT_EQ(after.value("unacknowledged_alarms", -1L), 0) << after.dump();
  EXPECT_EQ(after.value("alarms", -1L), alarms) << "acknowledging keeps the alarm history";
  EXPECT_EQ(command_ok(id, {{"cmd", "ack_alarm"}}).value("acknowledged", -1L), 0);
}

// ---- Runs and determinism ---------------------------------------------------------------------

TEST_F(ServerTest, ARunToCompletionMatchesTheCommandLine) {
  const json doc = short_sensor_attack();
  const HttpResponse r = client().post("/v1/runs", doc, 90s);
  ASSERT_EQ(r.status, 200) << r.describe();
  const json body = r.json_body();
  ASSERT_TRUE(body.is_object()) << r.body;
  ASSERT_TRUE(body.contains("session") && body["session"].is_string()) << r.body;
  ASSERT_TRUE(body.contains("links") && body["links"].contains("samples")) << r.body;
  EXPECT_EQ(body.value("ok", false), true) << "the document's expectations hold; " << r.body;
  EXPECT_EQ(body.value("steps", -1), 100) << r.body;

  TempDir dir;
  const CliRun cli = run_cli(doc, dir, "run");
  ASSERT_EQ(cli.exit_code, 0) << "tubeguard run: expected exit 0, got " << cli.exit_code;
  EXPECT_EQ(comparable(body), comparable(cli.result)) << "expected the CLI's result\n"
                                                      << comparable(cli.result).dump(1) << "\ngot\n"
                                                      << comparable(body).dump(1);

  const HttpResponse csv = client().get(body["links"]["samples"].get<std::string>());
  ASSERT_EQ(csv.status, 200) << csv.describe();
  EXPECT_EQ(csv.header("content-type").rfind("text/csv", 0), 0u) << csv.header("content-type");
  EXPECT_TRUE(csv.body == cli.samples_csv) << first_difference(cli.samples_csv, csv.body);

  // The run's session is finished and keeps its result.
  const json d = describe(body["session"].get<std::string>());
  EXPECT_EQ(d.value("state", ""), "finished") << d.dump();
  const json res = client().get("/v1/sessions/" + d.value("id", "") + "/result").json_body();
  EXPECT_EQ(comparable(res), comparable(cli.result));
}

TEST_F(ServerTest, AFailingRunAnswers200WithOkFalse) {
  json doc = short_sensor_attack();
  doc["expect"] = {{"no_alarm", true}};
  const HttpResponse r = client().post("/v1/runs", doc, 90s);
  ASSERT_EQ(r.status, 200) << r.describe();
  EXPECT_EQ(r.json_body().value("ok", true), false) << r.body;
}

TEST_F(ServerTest, ConcurrentSessionsAtMaxPaceMatchTheCommandLine) {
  const std::vector<json> docs = {short_sensor_attack(), short_actuator_attack(),
                                  short_nominal_noise(), short_sensor_attack()};
  std::vector<std::string> ids(docs.size());
  std::vector<HttpResponse> created(docs.size());
  {
    std::vector<std::thread> threads;
    for (std::size_t i = 0; i < docs.size(); ++i)
      threads.emplace_back([&, i] {
        HttpClient c(port());
        created[i] = c.post("/v1/sessions", with_pace(docs[i], "max"));
      });
    for (auto& t : threads) t.join();
  }
  for (std::size_t i = 0; i < docs.size(); ++i) {
    ASSERT_EQ(created[i].status, 201) << created[i].describe();
    ids[i] = created[i].json_body()["id"];
  }
  EXPECT_EQ(client().get("/v1/sessions").json_body()["sessions"].size(), docs.size());

  TempDir dir;
  std::vector<CliRun> cli(docs.size() - 1);  // the fourth document is the first one again
  for (std::size_t i = 0; i + 1 < docs.size(); ++i)
    cli[i] = run_cli(docs[i], dir, "doc" + std::to_string(i));

  for (std::size_t i = 0; i < docs.size(); ++i) {
    const json d = wait_finished(ids[i], 90s);
    ASSERT_EQ(d.value("state", ""), "finished") << d.dump();
    const CliRun& expected = cli[i % cli.size()];
    const HttpResponse csv = client().get("/v1/sessions/" + ids[i] + "/samples?format=csv");
    ASSERT_EQ(csv.status, 200) << csv.describe();
    EXPECT_TRUE(csv.body == expected.samples_csv)
        << "session " << i << " (" << docs[i]["name"]
        << "): " << first_difference(expected.samples_csv, csv.body);
    const json res = client().get("/v1/sessions/" + ids[i] + "/result").json_body();
    EXPECT_EQ(comparable(res), comparable(expected.result)) << "session " << i;
  }
}

// Sessions on different steppers step at once on different threads; each still gives exactly
// the samples of its solo `tubeguard run`, and so do runs posted together.
TEST_F(ServerTest, SessionsSpreadOverTheSteppersMatchTheirSoloRuns) {
  const std::vector<json> docs = {short_sensor_attack(), short_actuator_attack(),
                                  short_nominal_noise(), short_sensor_attack()};
  std::vector<std::string> ids;
  for (const json& d : docs) ids.push_back(create(with_pace(d, "manual")));
  const std::string metrics = client().get("/metrics").body;
  for (int i = 0; i < kSteppers; ++i)
    EXPECT_NE(metrics.find("tubeguard_stepper_sessions{stepper=\"" + std::to_string(i) + "\"} 2"),
              std::string::npos)
        << "expected two sessions on each stepper:\n"
        << metrics;
  for (const auto& id : ids) command_ok(id, {{"cmd", "pace"}, {"pace", "max"}});

  std::vector<HttpResponse> runs(2);
  {
    std::vector<std::thread> threads;
    for (std::size_t i = 0; i < runs.size(); ++i)
      threads.emplace_back([&, i] {
        HttpClient c(port());
        runs[i] = c.post("/v1/runs", docs[i + 1], 90s);
      });
    for (auto& t : threads) t.join();
  }

  TempDir dir;
  std::vector<CliRun> cli;
  for (std::size_t i = 0; i + 1 < docs.size(); ++i)
    cli.push_back(run_cli(docs[i], dir, "doc" + std::to_string(i)));
  for (std::size_t i = 0; i < ids.size(); ++i) {
    const json d = wait_finished(ids[i], 90s);
    ASSERT_EQ(d.value("state", ""), "finished") << d.dump();
    const CliRun& expected = cli[i % cli.size()];
    const HttpResponse csv = client().get("/v1/sessions/" + ids[i] + "/samples?format=csv");
    EXPECT_TRUE(csv.body == expected.samples_csv)
        << "session " << i << ": " << first_difference(expected.samples_csv, csv.body);
  }
  for (std::size_t i = 0; i < runs.size(); ++i) {
    ASSERT_EQ(runs[i].status, 200) << runs[i].describe();
    const json body = runs[i].json_body();
    EXPECT_EQ(comparable(body), comparable(cli[i + 1].result)) << "run " << i;
    const HttpResponse csv = client().get(body["links"]["samples"].get<std::string>());
    EXPECT_TRUE(csv.body == cli[i + 1].samples_csv)
        << "run " << i << ": " << first_difference(cli[i + 1].samples_csv, csv.body);
  }
}

TEST_F(ServerTest, SamplesCanBeSlicedAndThinned) {
  const std::string id = create(live_doc("manual"));
  command_ok(id, {{"cmd", "step"}, {"n", 20}});
  const json s = client().get("/v1/sessions/" + id + "/samples?from=4&to=15&every=5").json_body();
  std::vector<long> ks;
  for (const auto& row : s.value("samples", json::array())) ks.push_back(row.value("k", -1L));
  EXPECT_EQ(ks, (std::vector<long>{4, 9, 14})) << s.dump();
  const HttpResponse csv = client().get("/v1/sessions/" + id + "/samples?format=csv&from=18");
  ASSERT_EQ(csv.status, 200) << csv.describe();
  EXPECT_EQ(std::count(csv.body.begin(), csv.body.end(), '\n'), 3)
      << "a header and rows 18, 19; got\n"
      << csv.body;
  EXPECT_EQ(csv.body.rfind("t,x1,x2,y1,y2,u,u_applied,ref1,ref2,residual,cusum,alarm,slack", 0), 0u)
      << csv.body;
  expect_error(client().get("/v1/sessions/" + id + "/samples?every=0"), 422, "every", "every=0");
  expect_error(client().get("/v1/sessions/" + id + "/samples?from=x"), 422, "from", "from=x");
  expect_error(client().get("/v1/sessions/" + id + "/samples?format=xml"), 422, "format",
               "format=xml");
}

// A run of a single step: the reply must be registered before the stepper can finish the run.
TEST_F(ServerTest, ARunOfOneStepAnswers) {
  json doc = short_sensor_attack();
  doc["duration"] = 0.1;
  doc.erase("expect");
  for (int i = 0; i < 5; ++i) {
    const HttpResponse r = client().post("/v1/runs", doc, 60s);
    ASSERT_EQ(r.status, 200) << "run " << i << " of one step: " << r.describe();
    EXPECT_EQ(r.json_body().value("steps", -1), 1) << r.body;
  }
}

TEST_F(ServerTest, DeletingASessionEndsItsStream) {
  const std::string id = create(live_doc(1.0));
  SseReader sse;
  ASSERT_EQ(sse.open(port(), "/v1/sessions/" + id + "/stream"), 200) << sse.head();
  ASSERT_TRUE(sse.next(20s)) << "expected the first 'state' event";
  ASSERT_EQ(client().del("/v1/sessions/" + id).status, 200);
  EXPECT_TRUE(sse.wait_end(20s)) << "expected the stream to end when its session is deleted";
}

TEST_F(ServerTest, DeletingARunInProgressAnswersTheRunWith410) {
  json doc = short_sensor_attack();
  doc["duration"] = 300.0;  // 3000 steps: far longer than this test
  HttpResponse run;
  std::thread runner([&] {
    HttpClient c(port());
    run = c.post("/v1/runs", doc, 120s);
  });
  json sessions;
  const auto deadline = Clock::now() + 30s;
  do {
    sessions = client().get("/v1/sessions").json_body()["sessions"];
    if (!sessions.empty()) break;
    std::this_thread::sleep_for(10ms);
  } while (Clock::now() < deadline);
  if (sessions.empty()) {
    runner.join();
    FAIL() << "expected the run's session in the list";
  }
  const std::string id = sessions[0]["id"];
  const json before = wait_for(
      id, [](const json& d) { return d.value("k", 0) >= 2; }, 30s);
  EXPECT_GE(before.value("k", 0), 2) << "expected the run to be stepping; " << before.dump();
  EXPECT_EQ(client().del("/v1/sessions/" + id).status, 200);
  runner.join();
  // 410 rather than 200: answered by the delete, part-way through its 3000 steps.
  expect_error(run, 410, std::nullopt, "the deleted run");
}

// A `step n` command takes its steps one per stepper round, between the other sessions' steps.
// The session list holds every session's k in one response, so polling it shows the order of
// the steps: what the other sessions did while the command was part-way through.
TEST_F(ServerTest, ALongStepCommandDoesNotStallOtherSessions) {
  // All three on the first stepper, each idle filler on the second (fewest sessions first,
  // ties to the first stepper): the guarantee under test is the turns within one stepper.
  static_assert(kSteppers == 2);
  const std::string manual = create(live_doc("manual", "manual"));
  create(live_doc("manual", "filler"));
  const std::string busy = create(live_doc("max", "max"));
  create(live_doc("manual", "filler"));
  const std::string realtime = create(live_doc(2.0, "real-time"));  // 20 steps a second
  const std::string metrics = client().get("/metrics").body;
  EXPECT_NE(metrics.find("tubeguard_stepper_sessions{stepper=\"0\"} 3"), std::string::npos)
      << metrics;
  wait_for(
      realtime, [](const json& d) { return d.value("k", 0) >= 2; }, 30s);
  constexpr long n = 200;
  std::atomic<bool> done{false};
  HttpResponse answer;
  std::thread stepper([&] {
    HttpClient c(port());
    answer = c.post("/v1/sessions/" + manual + "/commands", {{"cmd", "step"}, {"n", n}}, 110s);
    done = true;
  });
  struct Ks {
    long manual, realtime, busy;
  };
  std::vector<Ks> during;  // lists taken while the command was part-way through its steps
  const auto deadline = Clock::now() + 110s;
  while (!done && Clock::now() < deadline) {
    std::map<std::string, long> k;
    for (const auto& s : client().get("/v1/sessions").json_body().value("sessions", json::array()))
      k[s.value("id", "")] = s.value("k", -1L);
    if (k[manual] > 0 && k[manual] < n) during.push_back({k[manual], k[realtime], k[busy]});
    std::this_thread::sleep_for(2ms);
  }
  stepper.join();
  ASSERT_EQ(answer.status, 200) << answer.describe();
  EXPECT_EQ(answer.json_body().value("k_end", -1L), n) << answer.body;
  ASSERT_GE(during.size(), 2u) << "expected to see the command part-way through at least twice";
  const Ks& first = during.front();
  const Ks& last = during.back();
  const long commanded = last.manual - first.manual;
  ASSERT_GE(commanded, n / 2) << "expected to watch most of the command's " << n
                              << " steps; saw k go from " << first.manual << " to " << last.manual
                              << " in " << during.size() << " lists";
  // One step each per round; the list reads the sessions one after the other, hence the slack.
  EXPECT_GE(last.busy - first.busy, commanded / 2)
      << "a session at pace max should take turns with the command's steps: while the command "
         "made "
      << commanded << " steps it made " << (last.busy - first.busy);
  EXPECT_GT(last.realtime, first.realtime)
      << "a session at real-time pace should keep stepping while another session runs `step " << n
      << "`; its k stayed at " << first.realtime << " while the command made " << commanded
      << " steps";
}

// SIGTERM stops the stepper between two steps: a long `step n` is cut off, not waited for.
TEST_F(ServerTest, SigtermDuringALongStepCommandExitsWithoutFinishingIt) {
  // Noise and an attack make the solves slower than at rest, as in real use.
  json doc = with_pace(short_actuator_attack(), "manual");
  doc.erase("duration");  // open-ended, so that all 1000 steps run
  const std::string id = create(doc);
  HttpResponse answer;
  std::thread stepper([&] {
    HttpClient c(port());
    answer = c.post("/v1/sessions/" + id + "/commands", {{"cmd", "step"}, {"n", 1000}}, 110s);
  });
  const json started = wait_for(
      id, [](const json& d) { return d.value("k", 0) >= 1; }, 30s);
  EXPECT_GE(started.value("k", 0), 1) << "expected the command to be stepping; " << started.dump();
  const auto st = server_.signal_and_wait(SIGTERM, 60s);
  if (!st) server_.stop();  // so that the command's connection ends and the thread returns
  stepper.join();
  ASSERT_TRUE(st) << "expected an exit after SIGTERM";
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << "wait status " << *st;
  EXPECT_NE(answer.status, 200)
      << "expected the exit to cut the 1000 steps off; the command was answered: "
      << answer.describe();
}

// ---- Errors -----------------------------------------------------------------------------------

TEST_F(ServerTest, MalformedJsonIs400) {
  for (const std::string target : {"/v1/sessions", "/v1/runs"})
    expect_error(client().post_text(target, R"({"name": "x",)"), 400, std::nullopt,
                 "truncated JSON to " + target);
  const std::string id = create(live_doc("manual"));
  expect_error(client().post_text("/v1/sessions/" + id + "/commands", "{cmd: pause}"), 400,
               std::nullopt, "unquoted key");
}

TEST_F(ServerTest, EmptyBodyIs400) {
  expect_error(client().post_text("/v1/sessions", ""), 400, std::nullopt, "empty body");
  const std::string id = create(live_doc("manual"));
  expect_error(client().post_text("/v1/sessions/" + id + "/commands", ""), 400, std::nullopt,
               "empty command");
}

TEST_F(ServerTest, MalformedHttpIs400) {
  const std::string raw = raw_exchange(port(), "THIS IS NOT HTTP\r\n\r\n");
  EXPECT_EQ(raw_status(raw), 400) << "expected 400, got:\n" << raw;
}

TEST_F(ServerTest, UnknownIdsAndRoutesAre404) {
  expect_error(client().get("/v1/sessions/0123456789abcdef"), 404, "id", "unknown session");
  expect_error(client().post("/v1/sessions/0123456789abcdef/commands", {{"cmd", "pause"}}), 404,
               "id", "command to an unknown session");
  for (const std::string target : {"/", "/v2/health", "/v1/nothing", "/v1/sessions/x/y/z"})
    expect_error(client().get(target), 404, std::nullopt, "GET " + target);
  const std::string id = create(live_doc("manual"));
  expect_error(client().get("/v1/sessions/" + id + "/bogus"), 404, std::nullopt,
               "unknown sub-resource");
}

TEST_F(ServerTest, WrongMethodsAre405) {
  const std::string id = create(live_doc("manual"));
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"PUT", "/v1/sessions"},
      {"DELETE", "/v1/health"},
      {"GET", "/v1/runs"},
      {"POST", "/v1/sessions/" + id},
      {"PUT", "/v1/sessions/" + id + "/commands"},
      {"POST", "/v1/sessions/" + id + "/samples"},
      {"POST", "/metrics"},
      {"DELETE", "/v1/openapi.yaml"}};
  for (const auto& [method, target] : cases)
    expect_error(client().request(method, target, "{}", "application/json"), 405, std::nullopt,
                 method + " " + target);
}

TEST_F(ServerTest, CommandsToAFinishedSessionAre409) {
  json doc = short_sensor_attack();
  doc["duration"] = 1.0;
  const HttpResponse run = client().post("/v1/runs", doc, 60s);
  ASSERT_EQ(run.status, 200) << run.describe();
  const std::string id = run.json_body()["session"];
  for (const json& cmd : {json{{"cmd", "pause"}}, json{{"cmd", "step"}, {"n", 1}},
                          json{{"cmd", "set"}, {"params", {{"detector.delta", 0.01}}}}})
    expect_error(command(id, cmd), 409, std::nullopt, "command " + cmd.dump() + " when finished");
}

TEST_F(ServerTest, BodiesOverOneMebibyteAre413) {
  // A valid JSON document just over the limit: the description is padded.
  json doc = live_doc("manual");
  doc["description"] = std::string((1 << 20) + 16, 'x');
  const std::string body = doc.dump();
  const std::string raw = raw_exchange(
      port(),
      "POST /v1/sessions HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
      "Content-Length: " +
          std::to_string(body.size()) + "\r\n\r\n" + body);
  EXPECT_EQ(raw_status(raw), 413) << "expected 413, got:\n" << raw.substr(0, 400);
  EXPECT_NE(raw.find("\"error\""), std::string::npos) << raw.substr(0, 400);
  // A body announced as chunked is cut off at the limit too.
  std::string chunked =
      "POST /v1/sessions HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
      "Transfer-Encoding: chunked\r\n\r\n";
  const std::string chunk(64 * 1024, ' ');
  for (int i = 0; i < 20; ++i) chunked += "10000\r\n" + chunk + "\r\n";
  chunked += "0\r\n\r\n";
  const std::string raw_chunked = raw_exchange(port(), chunked);
  EXPECT_EQ(raw_status(raw_chunked), 413) << "chunked: expected 413, got:\n"
                                          << raw_chunked.substr(0, 400);
  // Just under the limit is fine.
  json small = live_doc("manual");
  small["description"] = std::string((1 << 20) - 200, 'x');
  EXPECT_EQ(client().post("/v1/sessions", small).status, 201);
}

// A client that writes its whole request before reading (curl, this test's HttpClient) often
// gets EPIPE/ECONNRESET instead of the 413: the server answers at the headers and closes
// without draining the body (http.cpp, on_read's body_limit branch, then shutdown()).
// See the report.
TEST_F(ServerTest, BodiesOverOneMebibyteAre413EvenForClientsThatWriteFirst) {
  json doc = live_doc("manual");
  doc["description"] = std::string(2 << 20, 'x');
  const std::string body = doc.dump();
  for (int i = 0; i < 10; ++i) {
    HttpClient c(port());
    expect_error(c.post_text("/v1/sessions", body), 413, std::nullopt,
                 "attempt " + std::to_string(i) + ": body over 1 MiB");
  }
}

TEST_F(ServerTest, NonJsonContentTypeIs415) {
  const std::string doc = live_doc("manual").dump();
  expect_error(client().post_text("/v1/sessions", doc, "text/plain"), 415, std::nullopt,
               "text/plain");
  expect_error(client().post_text("/v1/sessions", doc, ""), 415, std::nullopt, "no content type");
  expect_error(client().post_text("/v1/runs", doc, "application/x-www-form-urlencoded"), 415,
               std::nullopt, "form to /v1/runs");
  EXPECT_EQ(client().post_text("/v1/sessions", doc, "application/json; charset=utf-8").status, 201)
      << "a charset parameter is fine";
}

TEST_F(ServerTest, InvalidFieldsAre422NamingTheirPath) {
  json bad = live_doc("manual");
  bad["controller"] = {{"horizon", -3}};
  expect_error(client().post("/v1/sessions", bad), 422, "controller.horizon", "negative horizon");
  json typo = live_doc("manual");
  typo["detector"] = {{"treshold", 0.1}};
  expect_error(client().post("/v1/sessions", typo), 422, "detector.treshold", "misspelt key");
  json attack = short_sensor_attack();
  attack["attacks"][0]["profile"]["type"] = "teleport";
  expect_error(client().post("/v1/runs", attack), 422, "attacks[0].profile.type",
               "unknown profile");
  expect_error(client().post("/v1/runs", live_doc(1.0)), 422, "pace", "pace in a run");
  json no_duration = short_sensor_attack();
  no_duration.erase("duration");
  expect_error(client().post("/v1/runs", no_duration), 422, "duration", "a run without duration");
  expect_error(client().post("/v1/sessions", live_doc("slow")), 422, "pace", "unknown pace");

  const std::string id = create(live_doc("manual"));
  expect_error(command(id, {{"cmd", "set"}, {"params", {{"controller.tube.radius", -0.02}}}}), 422,
               "params.controller.tube.radius", "negative radius");
  expect_error(command(id, {{"cmd", "set"}, {"params", {{"controller.tube.radius", "wide"}}}}), 422,
               "params.controller.tube.radius", "radius as a string");
  expect_error(command(id, {{"cmd", "set"}, {"params", {{"controller.nothing", 1}}}}), 422,
               "params.controller.nothing", "unknown parameter");
  expect_error(command(id, {{"cmd", "attack"},
                            {"channel", "radio"},
                            {"profile", {{"type", "bias"}, {"value", 1}}}}),
               422, "channel", "unknown channel");
  expect_error(command(id, {{"cmd", "attack"},
                            {"channel", "sensor"},
                            {"index", 7},
                            {"profile", {{"type", "bias"}, {"value", 1}}}}),
               422, "index", "index out of range");
  expect_error(command(id, {{"cmd", "stop_attack"}, {"id", 3}}), 422, "id", "no such attack");
  expect_error(command(id, {{"cmd", "pause"}, {"now", true}}), 422, "now", "extra key");
  expect_error(command(id, {{"cmd", "pace"}, {"pace", 0}}), 422, "pace", "pace 0");
  // Nothing of the invalid set took effect.
  EXPECT_DOUBLE_EQ(describe(id)["parameters"].value("controller.tube.radius", 0.0), 0.01);
  EXPECT_EQ(client().get("/v1/sessions/" + id + "/commands").json_body()["commands"].size(), 0u)
      << "rejected commands are not logged";
}

TEST_F(ServerTest, NanAndInfinityTokensAre400) {
  const std::string id = create(live_doc("manual"));
  for (const std::string token : {"NaN", "Infinity", "-Infinity", "nan", "inf"}) {
    expect_error(client().post_text("/v1/sessions", R"({"name":"n","duration":)" + token + "}"),
                 400, std::nullopt, "duration " + token);
    expect_error(
        client().post_text("/v1/sessions/" + id + "/commands",
                           R"({"cmd":"set","params":{"controller.tube.radius":)" + token + "}}"),
        400, std::nullopt, "radius " + token);
  }
}

TEST_F(ServerTest, HugeNumbersAre400Or422) {
  const std::string id = create(live_doc("manual"));
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"/v1/sessions", R"({"name":"n","duration":1e999,"pace":"manual"})"},
      {"/v1/sessions", R"({"name":"n","duration":1e300,"pace":"manual"})"},
      {"/v1/sessions", R"({"name":"n","controller":{"horizon":1e999},"pace":"manual"})"},
      {"/v1/sessions",
       R"({"name":"n","controller":{"horizon":99999999999999999999999},"pace":"manual"})"},
      {"/v1/sessions/" + id + "/commands", R"({"cmd":"step","n":1e999})"},
      {"/v1/sessions/" + id + "/commands", R"({"cmd":"step","n":18446744073709551616})"},
      {"/v1/sessions/" + id + "/commands",
       R"({"cmd":"set","params":{"controller.tube.radius":-1e999}})"},
  };
  for (const auto& [target, body] : cases) {
    const HttpResponse r = client().post_text(target, body);
    EXPECT_TRUE(r.status == 400 || r.status == 422)
        << body << ": expected 400 or 422, got " << r.describe();
    expect_error(r, r.status == 422 ? 422 : 400, std::nullopt, body);
  }
  EXPECT_EQ(describe(id).value("k", -1), 0) << "nothing stepped";
}

TEST_F(ServerTest, WrongTypesAre422) {
  json doc = live_doc("manual");
  doc["duration"] = "ten";
  expect_error(client().post("/v1/sessions", doc), 422, "duration", "duration as a string");
  expect_error(client().post("/v1/sessions", json::array({1, 2})), 422, std::nullopt,
               "an array as the document");
  json name = live_doc("manual");
  name["name"] = 42;
  expect_error(client().post("/v1/sessions", name), 422, "name", "name as a number");
  const std::string id = create(live_doc("manual"));
  expect_error(command(id, {{"cmd", "step"}, {"n", "5"}}), 422, "n", "n as a string");
  expect_error(command(id, {{"cmd", "step"}, {"n", 2.5}}), 422, "n", "n as a fraction");
  expect_error(command(id, {{"cmd", 7}}), 422, "cmd", "cmd as a number");
  expect_error(command(id, {{"cmd", "set"}, {"params", json::array()}}), 422, "params",
               "params as an array");
  expect_error(command(id, json::array({"pause"})), 422, std::nullopt, "a command array");
  expect_error(command(id, {{"cmd", "set"}, {"params", {{"controller.tube.enabled", "yes"}}}}), 422,
               "params.controller.tube.enabled", "enabled as a string");
}

TEST_F(ServerTest, NegativeOrZeroStepCountsAre422) {
  const std::string id = create(live_doc("manual"));
  for (const long n : {-1L, 0L, -100000L, 100001L})
    expect_error(command(id, {{"cmd", "step"}, {"n", n}}), 422, "n",
                 "step n = " + std::to_string(n));
  EXPECT_EQ(describe(id).value("k", -1), 0) << "nothing stepped";
}

TEST_F(ServerTest, UnknownCommandIs422OnCmd) {
  const std::string id = create(live_doc("manual"));
  expect_error(command(id, {{"cmd", "selfdestruct"}}), 422, "cmd", "unknown command");
  expect_error(command(id, json::object()), 422, "cmd", "missing cmd");
}

class TwoSessionServerTest : public ServerTest {
 protected:
  std::vector<std::string> server_args() override {
    return {"--listen", "127.0.0.1:0", "--max-sessions", "2"};
  }
};

TEST_F(TwoSessionServerTest, MoreSessionsThanTheLimitAre429) {
  const std::string a = create(live_doc("manual"));
  create(live_doc("manual"));
  expect_error(client().post("/v1/sessions", live_doc("manual")), 429, std::nullopt,
               "a third session with --max-sessions 2");
  expect_error(client().post("/v1/runs", short_sensor_attack()), 429, std::nullopt,
               "a run beyond --max-sessions 2");
  EXPECT_EQ(client().get("/v1/sessions").json_body()["sessions"].size(), 2u);
  ASSERT_EQ(client().del("/v1/sessions/" + a).status, 200);
  EXPECT_EQ(client().post("/v1/sessions", live_doc("manual")).status, 201)
      << "deleting a session makes room";
}

// ---- Authentication ---------------------------------------------------------------------------

constexpr const char* kToken = "0123456789abcdefghijklmnopqrstuv";  // 32 characters

class TokenServerTest : public ServerTest {
 protected:
  std::vector<std::string> server_args() override {
    write_file(dir_.file("token"), std::string(kToken) + "\n");
    return {"--listen", "127.0.0.1:0", "--token-file", dir_.file("token")};
  }
  TempDir dir_;
};

TEST_F(TokenServerTest, RequestsWithoutTheBearerTokenAre401ButHealthIsOpen) {
  HttpClient anon(port());
  expect_error(anon.get("/v1/sessions"), 401, std::nullopt, "no Authorization header");
  expect_error(anon.post("/v1/sessions", live_doc("manual")), 401, std::nullopt,
               "create without a token");
  expect_error(anon.get("/metrics"), 401, std::nullopt, "metrics without a token");
  expect_error(anon.get("/v1/no-such-route"), 401, std::nullopt,
               "an unknown route without a token says nothing about routes");
  HttpClient wrong(port(), "0123456789abcdefghijklmnopqrstuw");
  expect_error(wrong.get("/v1/sessions"), 401, std::nullopt, "wrong token");
  HttpClient prefix(port(), std::string(kToken).substr(0, 16));
  expect_error(prefix.get("/v1/sessions"), 401, std::nullopt, "a prefix of the token");
  expect_error(anon.request("GET", "/v1/sessions", "", "", {{"Authorization", kToken}}), 401,
               std::nullopt, "token without 'Bearer'");

  EXPECT_EQ(anon.get("/v1/health").status, 200) << "health stays open";
  HttpClient right(port(), kToken);
  const HttpResponse list = right.get("/v1/sessions");
  EXPECT_EQ(list.status, 200) << list.describe();
  EXPECT_EQ(right.post("/v1/sessions", live_doc("manual")).status, 201);
  EXPECT_EQ(right.get("/metrics").status, 200);

  SseReader denied;
  EXPECT_EQ(denied.open(port(), "/v1/sessions/x/stream"), 401) << denied.head();
}

TEST_F(TokenServerTest, TheCiRunScriptSendsTheToken) {
  if (shell("command -v curl >/dev/null 2>&1") != 0) GTEST_SKIP() << "curl is not installed";
  json doc = short_sensor_attack();
  doc["duration"] = 2.0;
  doc.erase("expect");
  write_file(dir_.file("s.json"), doc.dump());
  const std::string base = "bash " + shell_quote(TUBEGUARD_CI_RUN) + " --server " +
                           shell_quote("http://127.0.0.1:" + std::to_string(port())) + " ";
  const std::string quiet = " >" + shell_quote(dir_.file("log")) + " 2>&1";
  EXPECT_EQ(shell(base + shell_quote(dir_.file("s.json")) + quiet), 2)
      << "without the token: HTTP 401 is an error; " << read_file(dir_.file("log"));
  EXPECT_NE(read_file(dir_.file("log")).find("401"), std::string::npos)
      << read_file(dir_.file("log"));
  EXPECT_EQ(shell(base + "--token " + kToken + " " + shell_quote(dir_.file("s.json")) + quiet), 0)
      << read_file(dir_.file("log"));
  EXPECT_EQ(shell("TUBEGUARD_TOKEN=" + std::string(kToken) + " " + base +
                  shell_quote(dir_.file("s.json")) + quiet),
            0)
      << "the token from $TUBEGUARD_TOKEN; " << read_file(dir_.file("log"));
}

TEST(ServeOptions, ListeningBeyondLoopbackWithoutATokenExitsWith2) {
  std::string err;
  const auto st = run_binary({"--listen", "0.0.0.0:0"}, 10s, &err);
  ASSERT_TRUE(st) << "expected the server to exit, it kept running; stderr:\n" << err;
  ASSERT_TRUE(WIFEXITED(*st)) << "expected a normal exit, got wait status " << *st;
  EXPECT_EQ(WEXITSTATUS(*st), 2) << "stderr:\n" << err;
  EXPECT_NE(err.find("token"), std::string::npos) << "the message mentions the token: " << err;
}

TEST(ServeOptions, BadOptionsExitWith2) {
  TempDir dir;
  write_file(dir.file("short"), "tooshort\n");
  const std::vector<std::vector<std::string>> cases = {{"--listen", "127.0.0.1"},
                                                       {"--listen", "nohost:80"},
                                                       {"--max-sessions", "0"},
                                                       {"--max-sessions", "many"},
                                                       {"--steppers", "0"},
                                                       {"--steppers", "65"},
                                                       {"--token-file", dir.file("none")},
                                                       {"--token-file", dir.file("short")},
                                                       {"--bogus"}};
  for (const auto& args : cases) {
    std::string err;
    const auto st = run_binary(args, 10s, &err);
    ASSERT_TRUE(st) << args[0] << ": expected an exit";
    EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 2)
        << args[0] << " " << (args.size() > 1 ? args[1] : "") << ": expected exit 2, got wait "
        << "status " << *st << "; stderr: " << err;
  }
}

// ---- Shutdown, metrics, OpenAPI ---------------------------------------------------------------

TEST_F(ServerTest, SigtermEndsOpenStreamsAndExitsZero) {
  const std::string id = create(live_doc(1.0, "running-at-shutdown"));
  SseReader sse;
  ASSERT_EQ(sse.open(port(), "/v1/sessions/" + id + "/stream"), 200) << sse.head();
  ASSERT_TRUE(sse.until("sample", 20s)) << "expected the session to be stepping";
  // A second client in the middle of a keep-alive connection.
  EXPECT_EQ(client().get("/v1/health").status, 200);

  const auto st = server_.signal_and_wait(SIGTERM, 60s);
  ASSERT_TRUE(st) << "expected an exit after SIGTERM; stderr:\n" << server_.stderr_text();
  EXPECT_TRUE(WIFEXITED(*st)) << "expected a normal exit, got wait status " << *st
                              << (WIFSIGNALED(*st)
                                      ? " (signal " + std::to_string(WTERMSIG(*st)) + ")"
                                      : "")
                              << "; stderr:\n"
                              << server_.stderr_text();
  if (WIFEXITED(*st)) {
    EXPECT_EQ(WEXITSTATUS(*st), 0) << server_.stderr_text();
  }
  EXPECT_TRUE(sse.wait_end(20s)) << "expected the event stream to end";
}

// SIGTERM while POST /v1/runs waits: the pending reply owns its connection, which must be
// destroyed before the io_context (it hung the process when the Service outlived it).
TEST_F(ServerTest, SigtermWithARunInProgressExitsZeroWithoutFinishingTheRun) {
  json long_run = short_sensor_attack();
  long_run["duration"] = 300.0;
  server_.stop();  // each attempt has its own server
  for (int attempt = 0; attempt < 5; ++attempt) {
    ServerProcess server;
    ASSERT_TRUE(server.start(server_args())) << server.stderr_text();
    HttpClient client(server.port());
    // As in the failure seen: a real-time session with an open stream as well.
    const HttpResponse created = client.post("/v1/sessions", live_doc(1.0));
    ASSERT_EQ(created.status, 201) << created.describe();
    SseReader sse;
    ASSERT_EQ(sse.open(server.port(),
                       "/v1/sessions/" + created.json_body()["id"].get<std::string>() + "/stream"),
              200);
    HttpResponse run;
    std::thread runner([&] {
      HttpClient c(server.port());
      run = c.post("/v1/runs", long_run, 110s);
    });
    // SIGTERM once the run has stepped (it has 3000 steps to go).
    bool stepping = false;
    for (const auto deadline = Clock::now() + 30s; !stepping && Clock::now() < deadline;) {
      for (const auto& s : client.get("/v1/sessions").json_body().value("sessions", json::array()))
        stepping = stepping || (s.value("name", "") == long_run["name"] && s.value("k", 0) >= 1);
      if (!stepping) std::this_thread::sleep_for(10ms);
    }
    EXPECT_TRUE(stepping) << "attempt " << attempt << ": expected the run to be stepping";
    const auto st = server.signal_and_wait(SIGTERM, 60s);
    if (!st) server.stop();  // so that the run's connection ends and the thread returns
    runner.join();
    ASSERT_TRUE(st) << "attempt " << attempt << ": expected an exit after SIGTERM";
    EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0)
        << "attempt " << attempt << ": wait status " << *st;
    EXPECT_NE(run.status, 200) << "attempt " << attempt
                               << ": the run in progress is cut off, not answered as complete";
  }
}

TEST_F(ServerTest, SigintExitsZero) {
  create(live_doc("max"));
  const auto st = server_.signal_and_wait(SIGINT, 60s);
  ASSERT_TRUE(st) << "expected an exit after SIGINT";
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << "wait status " << *st;
}

TEST_F(ServerTest, MetricsExposeSessionsByStateAndRequestCounts) {
  create(live_doc("manual"));
  client().get("/v1/nothing");
  const HttpResponse r = client().get("/metrics");
  ASSERT_EQ(r.status, 200) << r.describe();
  EXPECT_EQ(r.header("content-type").rfind("text/plain", 0), 0u) << r.header("content-type");
  EXPECT_NE(r.body.find("tubeguard_sessions{state=\"running\"} 1\n"), std::string::npos) << r.body;
  EXPECT_NE(r.body.find("tubeguard_sessions{state=\"paused\"} 0\n"), std::string::npos) << r.body;
  EXPECT_NE(r.body.find("# TYPE tubeguard_http_requests_total counter"), std::string::npos)
      << r.body;
  EXPECT_NE(r.body.find("tubeguard_http_requests_total{route=\"/v1/sessions\",status=\"201\"} 1"),
            std::string::npos)
      << r.body;
  EXPECT_NE(r.body.find("status=\"404\"} 1"), std::string::npos) << r.body;
  // Every sample line is "name{labels} value" or "name value".
  // (std::regex would do, but trips GCC 12's -Wmaybe-uninitialized under ASan.)
  auto is_sample = [](const std::string& l) {
    std::size_t i = 0;
    while (i < l.size() && (std::islower(static_cast<unsigned char>(l[i])) || l[i] == '_')) ++i;
    if (i == 0) return false;
    if (i < l.size() && l[i] == '{') {
      const auto close = l.find('}', i);
      if (close == std::string::npos) return false;
      i = close + 1;
    }
    if (i >= l.size() || l[i] != ' ' || i + 1 == l.size()) return false;
    return l.find_first_not_of("-+0123456789.eInf", i + 1) == std::string::npos;
  };
  std::istringstream lines(r.body);
  std::string line;
  while (std::getline(lines, line)) {
    if (!line.empty() && line[0] != '#') {
      EXPECT_TRUE(is_sample(line)) << "not a Prometheus sample line: " << line;
    }
  }
}

TEST_F(ServerTest, TheOpenApiDocumentIsServed) {
  const HttpResponse r = client().get("/v1/openapi.yaml");
  ASSERT_EQ(r.status, 200) << r.describe();
  EXPECT_EQ(r.body.rfind("openapi: 3", 0), 0u) << r.body.substr(0, 200);
  EXPECT_NE(r.header("content-type").find("yaml"), std::string::npos) << r.header("content-type");
}

TEST_F(ServerTest, KeepAliveServesManyRequestsOnOneConnection) {
  // Pipelined requests on one raw connection, answered in order.
  std::string reqs;
  for (int i = 0; i < 3; ++i) reqs += "GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\n";
  reqs += "GET /v1/health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n";
  const std::string raw = raw_exchange(port(), reqs);
  std::size_t n = 0;
  for (std::size_t p = raw.find("HTTP/1.1 200"); p != std::string::npos;
       p = raw.find("HTTP/1.1 200", p + 1))
    ++n;
  EXPECT_EQ(n, 4u) << raw;
}

// ---- The CI client script ---------------------------------------------------------------------

TEST_F(ServerTest, TheCiRunScriptReportsPassingAndFailingScenarios) {
  if (shell("command -v curl >/dev/null 2>&1") != 0) GTEST_SKIP() << "curl is not installed";
  TempDir dir;
  json pass = short_sensor_attack();
  pass["duration"] = 6.0;
  pass["expect"] = {{"no_alarm_before", 3.0}, {"alarm_between", {3.0, 6.0}}};
  json fail = pass;
  fail["name"] = "expects-no-alarm";
  fail["expect"] = {{"no_alarm", true}};
  write_file(dir.file("pass.json"), pass.dump(2));
  write_file(dir.file("fail.json"), fail.dump(2));
  const std::string script = "bash " + shell_quote(TUBEGUARD_CI_RUN) + " --server " +
                             shell_quote("http://127.0.0.1:" + std::to_string(port()));
  const std::string out = dir.file("out");

  auto run = [&](const std::string& args, const std::string& log) {
    return shell(script + " " + args + " > " + shell_quote(dir.file(log)) + " 2>&1");
  };
  EXPECT_EQ(run("--out " + shell_quote(out) + " " + shell_quote(dir.file("pass.json")), "a.log"), 0)
      << read_file(dir.file("a.log"));
  const std::string a = read_file(dir.file("a.log"));
  EXPECT_NE(a.find("short-sensor-bias"), std::string::npos) << a;
  EXPECT_NE(a.find("ok=true"), std::string::npos) << a;
  EXPECT_NE(a.find("first_alarm="), std::string::npos) << a;
  EXPECT_NE(a.find("detection_delay="), std::string::npos) << a;
  EXPECT_NE(a.find("false_alarms=0"), std::string::npos) << a;
  const json saved = json::parse(read_file(out + "/pass.result.json"), nullptr, false);
  EXPECT_EQ(saved.value("name", ""), "short-sensor-bias") << "expected the result saved in --out";
  EXPECT_EQ(saved.value("ok", false), true);
  EXPECT_EQ(client().get("/v1/sessions").json_body()["sessions"].size(), 0u)
      << "the script deletes its run's session unless --keep";

  // --samples saves the CLI's CSV.
  EXPECT_EQ(
      run("--samples --keep --out " + shell_quote(out) + " " + shell_quote(dir.file("pass.json")),
          "s.log"),
      0)
      << read_file(dir.file("s.log"));
  const CliRun cli = run_cli(pass, dir, "cli-pass");
  const std::string csv = read_file(out + "/pass.samples.csv");
  EXPECT_TRUE(csv == cli.samples_csv) << first_difference(cli.samples_csv, csv);
  EXPECT_EQ(client().get("/v1/sessions").json_body()["sessions"].size(), 1u) << "--keep keeps it";

  EXPECT_EQ(
      run(shell_quote(dir.file("pass.json")) + " " + shell_quote(dir.file("fail.json")), "b.log"),
      1)
      << read_file(dir.file("b.log"));
  const std::string b = read_file(dir.file("b.log"));
  EXPECT_NE(b.find("expects-no-alarm"), std::string::npos) << b;
  EXPECT_NE(b.find("ok=false"), std::string::npos) << b;
  EXPECT_TRUE(json::parse(read_file(dir.file("fail.result.json")), nullptr, false).is_object())
      << "without --out the result goes next to the scenario";

  // Usage and HTTP errors are 2.
  EXPECT_EQ(run("", "c.log"), 2) << read_file(dir.file("c.log"));
  write_file(dir.file("bad.json"), R"({"name": "bad", "duration": -1})");
  EXPECT_EQ(run(shell_quote(dir.file("bad.json")), "d.log"), 2) << read_file(dir.file("d.log"));
  EXPECT_NE(read_file(dir.file("d.log")).find("duration"), std::string::npos)
      << "the server's error is shown: " << read_file(dir.file("d.log"));
  EXPECT_EQ(shell("bash " + shell_quote(TUBEGUARD_CI_RUN) + " --server http://127.0.0.1:1 " +
                  shell_quote(dir.file("pass.json")) + " >/dev/null 2>&1"),
            2)
      << "an unreachable server";
}

// ---- Plots ------------------------------------------------------------------------------------

TEST_F(ServerTest, PlotOfASessionIsADecodablePngOfTheAskedSize) {
  const std::string id = create(with_pace(short_sensor_attack(), "max"));
  wait_finished(id);
  const HttpResponse r = client().get("/v1/sessions/" + id +
                                          "/plot.png?width=640&height=480&panels=levels%2Cresidual"
                                          ",cusum&theme=dark&inset=0:2",
                                      60s);
  ASSERT_EQ(r.status, 200) << r.describe();
  EXPECT_EQ(r.header("content-type"), "image/png");
  EXPECT_EQ(r.header("cache-control"), "no-store");
  const render::DecodedPng png = render::decode_png(r.body);
  EXPECT_EQ(png.image.width, 640);
  EXPECT_EQ(png.image.height, 480);
  bool titled = false;
  for (const auto& t : png.text)
    titled = titled || (t.key == "Title" && t.value == "short-sensor-bias");
  EXPECT_TRUE(titled) << "expected a Title chunk naming the scenario";
}

TEST_F(ServerTest, ThePlotOfAFinishedSessionIsTheSameBytesEveryTime) {
  const std::string id = create(with_pace(short_sensor_attack(), "max"));
  wait_finished(id);
  const std::string target = "/v1/sessions/" + id + "/plot.png?width=400&height=300";
  const HttpResponse a = client().get(target, 60s), b = client().get(target, 60s);
  ASSERT_EQ(a.status, 200) << a.describe();
  ASSERT_EQ(b.status, 200) << b.describe();
  EXPECT_TRUE(a.body == b.body) << "expected identical PNG bytes, sizes " << a.body.size()
                                << " and " << b.body.size();
}

TEST_F(ServerTest, BadPlotParametersAre422NamingTheParameter) {
  const std::string id = create(with_pace(short_sensor_attack(), "max"));
  wait_finished(id);
  const std::string base = "/v1/sessions/" + id + "/plot.png?";
  const std::pair<const char*, const char*> cases[] = {{"width=10", "width"},
                                                       {"height=100000", "height"},
                                                       {"width=abc", "width"},
                                                       {"scale=9", "scale"},
                                                       {"theme=blue", "theme"},
                                                       {"panels=levels,foo", "panels"},
                                                       {"panels=", "panels"},
                                                       {"from=5&to=1", "from"},
                                                       {"inset=3:1", "inset"},
                                                       {"inset=abc", "inset"},
                                                       {"from=nan", "from"},
                                                       {"colour=red", "colour"},
                                                       {"width=8192&height=8192", "width"}};
  for (const auto& [query, path] : cases)
    expect_error(client().get(base + query), 422, std::string(path), query);
}

TEST_F(ServerTest, PlotOfAnUnknownSessionIs404AndOtherMethodsAre405) {
  expect_error(client().get("/v1/sessions/nope/plot.png"), 404, std::string("id"), "unknown id");
  const std::string id = create(with_pace(short_sensor_attack(), "manual"));
  expect_error(
      client().request("POST", "/v1/sessions/" + id + "/plot.png", "{}", "application/json"), 405,
      std::nullopt, "POST plot.png");
}

TEST_F(ServerTest, PlotOfASessionWithoutSamplesIs409) {
  const std::string id = create(with_pace(short_sensor_attack(), "manual"));
  expect_error(client().get("/v1/sessions/" + id + "/plot.png"), 409, std::nullopt,
               "plot before the first step");
}

TEST_F(ServerTest, PlotsAreDrawnWhileTheSessionRunsAndOtherRequestsAreServed) {
  const std::string id = create(live_doc(20.0, "running"));
  wait_for(
      id, [](const json& d) { return d["k"].get<long>() > 5; }, 30s);
  std::atomic<int> ok{0};
  std::thread plotter([&] {
    HttpClient c(port(), "");
    for (int i = 0; i < 3; ++i)
      if (c.get("/v1/sessions/" + id + "/plot.png?width=800&height=600", 60s).status == 200) ++ok;
  });
  for (int i = 0; i < 20; ++i) EXPECT_EQ(client().get("/v1/health").status, 200);
  plotter.join();
  EXPECT_EQ(ok.load(), 3) << "expected every plot of a running session to succeed";
}

}  // namespace
}  // namespace tubeguard::test
