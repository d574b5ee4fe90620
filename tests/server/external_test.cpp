// External plants over real HTTP on loopback: the exchange of a measurement for an input
// (POST /v1/sessions/{id}/measurements), its refusals, the rate limit, the deadline and its
// misses, the record, the session limit, the Modbus allow list, and an external session brought
// back by a restarted server from its stored exchanges.
//
// Nothing here waits for a time to pass: a test that needs misses polls until they are counted,
// and the rate limit is reached by count (a burst of retries, each cheaper than any solve).
#include <gtest/gtest.h>
#include <signal.h>

#include <string>
#include <vector>

#include "harness.hpp"

namespace tubeguard::test {
namespace {

using namespace std::chrono_literals;

// An external coupled-tanks session; `external` is its plant.external object. A deadline of an
// hour unless told: no miss comes in the middle of a test that does not want one.
json external_doc(json external = json::object(), const std::string& name = "external") {
  if (!external.contains("timeout")) external["timeout"] = 3600.0;
  return {{"name", name},
          {"plant", {{"model", "coupled_tanks"}, {"x0", {0.8, 0.8}}, {"external", external}}}};
}

// The measurement of step k: the tanks near their setpoint, a little different each step.
json measurement(long k) {
  const double d = 0.001 * static_cast<double>(k % 7);
  return {{"k", k}, {"y", {0.8 - d, 0.79 + d}}};
}

class ExternalTest : public ::testing::Test {
 protected:
  void SetUp() override { ::signal(SIGPIPE, SIG_IGN); }

  void start(const std::vector<std::string>& extra = {}) {
    std::vector<std::string> a = {"--listen", "127.0.0.1:0", "--steppers", "2"};
    if (!state_dir_.empty()) a.insert(a.end(), {"--state-dir", state_dir_});
    a.insert(a.end(), extra.begin(), extra.end());
    server_ = std::make_unique<ServerProcess>();
    ASSERT_TRUE(server_->start(a, 300s)) << "the server did not start:\n" << server_->stderr_text();
    client_ = std::make_unique<HttpClient>(server_->port());
  }
  void TearDown() override {
    client_.reset();
    if (server_) server_->stop();
  }

  HttpClient& client() { return *client_; }

  std::string create(const json& doc) {
    const HttpResponse r = client().post("/v1/sessions", doc);
    EXPECT_EQ(r.status, 201) << "creating " << doc.dump() << ": " << r.describe();
    const json b = r.json_body();
    return r.status == 201 && b.is_object() ? b.value("id", std::string()) : std::string();
  }
  json describe(const std::string& id) {
    const HttpResponse r = client().get("/v1/sessions/" + id);
    EXPECT_EQ(r.status, 200) << r.describe();
    return r.json_body();
  }
  HttpResponse measure(const std::string& id, const json& msg) {
    return client().post("/v1/sessions/" + id + "/measurements", msg, 60s);
  }
  HttpResponse measure_text(const std::string& id, const std::string& text,
                            const std::string& content_type = "application/json") {
    return client().post_text("/v1/sessions/" + id + "/measurements", text, content_type);
  }
  // A measurement that must be taken; returns the answer.
  json measure_ok(const std::string& id, long k) {
    const HttpResponse r = measure(id, measurement(k));
    EXPECT_EQ(r.status, 200) << "measurement of step " << k << ": " << r.describe();
    return r.json_body();
  }
  // Polls the session until its external object satisfies `pred` (a bounded wait).
  template <typename Pred>
  json wait_external(const std::string& id, Pred pred, std::chrono::seconds timeout = 60s) {
    const auto deadline = Clock::now() + timeout;
    json d;
    do {
      d = describe(id);
      if (d.is_object() && d.contains("external") && pred(d["external"])) return d;
      std::this_thread::sleep_for(10ms);
    } while (Clock::now() < deadline);
    return d;
  }

  void expect_error(const HttpResponse& r, int status, const std::string& code,
                    const std::optional<std::string>& path, const std::string& what) {
    EXPECT_EQ(r.status, status) << what << ": " << r.describe();
    const json b = r.json_body();
    ASSERT_TRUE(b.is_object() && b.contains("error") && b["error"].is_object())
        << what << ": " << r.body;
    EXPECT_EQ(b["error"].value("code", ""), code) << what << ": " << r.body;
    if (path) {
      EXPECT_EQ(b["error"].value("path", json()), json(*path)) << what << ": " << r.body;
    }
  }

  std::string state_dir_;
  std::unique_ptr<ServerProcess> server_;
  std::unique_ptr<HttpClient> client_;
};

TEST_F(ExternalTest, MeasurementsAreAnsweredInOrderAndARetryGetsTheSameBody) {
  start();
  const std::string id = create(external_doc());
  ASSERT_FALSE(id.empty());
  EXPECT_EQ(describe(id)["external"].value("expected_k", -1L), 0);
  std::string last;
  for (long k = 0; k < 5; ++k) {
    const HttpResponse r = measure(id, measurement(k));
    ASSERT_EQ(r.status, 200) << r.describe();
    const json a = r.json_body();
    EXPECT_EQ(a.value("k", -1L), k) << r.body;
    ASSERT_TRUE(a.contains("u") && a["u"].is_array() && a["u"].size() == 1u) << r.body;
    for (const char* key : {"alarm", "statistic", "response", "missed"})
      EXPECT_TRUE(a.contains(key)) << key << " in " << r.body;
    EXPECT_EQ(a.value("missed", -1L), 0) << r.body;
    last = r.body;
  }
  const HttpResponse retry = measure(id, measurement(4));
  EXPECT_EQ(retry.status, 200) << retry.describe();
  EXPECT_EQ(retry.body, last) << "a retry of the last k answers the same body";
  EXPECT_EQ(describe(id)["external"].value("expected_k", -1L), 5) << "a retry takes no step";

  for (const long k : {3L, 6L, 0L}) {
    const HttpResponse r = measure(id, measurement(k));
    expect_error(r, 409, "conflict", "k", "k = " + std::to_string(k));
    EXPECT_EQ(r.json_body()["error"].value("expected_k", -1L), 5) << r.body;
  }
  expect_error(measure(id, {{"k", 5}, {"y", {0.8}}}), 422, "invalid", "y", "one value of two");
  expect_error(measure(id, {{"k", 5}, {"y", {0.8, 0.8, 0.8}}}), 422, "invalid", "y",
               "three values of two");
  expect_error(measure(id, {{"k", 5}, {"y", {0.8, 1e300}}}), 422, "invalid", "y[1]", "huge y[1]");
  expect_error(measure(id, {{"k", 5}, {"y", {0.8, "x"}}}), 422, "invalid", "y[1]", "a string");
  expect_error(measure(id, {{"k", 5}}), 422, "invalid", "y", "no y");
  expect_error(measure(id, {{"k", 5}, {"y", {0.8, 0.8}}, {"x_true", {0.8}}}), 422, "invalid",
               "x_true", "one x_true of two");
  // JSON has no infinity or NaN: a number past a double's range is refused by the JSON parser,
  // as in every request body.
  expect_error(measure_text(id, R"({"k": 5, "y": [0.8, 1e999]})"), 400, "bad_request", std::nullopt,
               "an infinite y[1]");
  expect_error(measure_text(id, R"({"k": 5, "y": [0.8, NaN]})"), 400, "bad_request", std::nullopt,
               "NaN");
  expect_error(measure_text(id, "{\"k\": 5, \"y\": [0.8,"), 400, "bad_request", std::nullopt,
               "not JSON");
  expect_error(measure_text(id, "k=5&y=0.8,0.8"), 400, "bad_request", std::nullopt,
               "not JSON at all");
  expect_error(measure_text(id, measurement(5).dump(), "text/plain"), 415, "unsupported_media_type",
               std::nullopt, "not sent as JSON");
  EXPECT_EQ(describe(id)["external"].value("expected_k", -1L), 5) << "no refusal took a step";
  EXPECT_EQ(measure_ok(id, 5).value("k", -1L), 5) << "the session still takes measurements";
}

TEST_F(ExternalTest, ASimulatedSessionIs409AndAnUnknownOne404) {
  start();
  const std::string sim =
      create({{"name", "simulated"}, {"plant", {{"x0", {0.8, 0.8}}}}, {"pace", "manual"}});
  ASSERT_FALSE(sim.empty());
  expect_error(measure(sim, measurement(0)), 409, "conflict", std::nullopt, "a simulated session");
  EXPECT_EQ(client().get("/v1/sessions/" + sim + "/record").status, 409);
  EXPECT_EQ(measure("s-nope", measurement(0)).status, 404);
  EXPECT_EQ(client().get("/v1/sessions/s-nope/record").status, 404);
}

TEST_F(ExternalTest, ABurstPastMaxRateIs429Rate) {
  start();
  const std::string id = create(external_doc({{"max_rate", 5}}));
  ASSERT_FALSE(id.empty());
  measure_ok(id, 0);
  // At 5 a second the burst allowance is 0.2 s, one measurement's worth: of quick retries (no
  // solve each), the second or the third is refused.
  int refused_at = -1;
  for (int i = 0; i < 20 && refused_at < 0; ++i) {
    const HttpResponse r = measure(id, measurement(0));
    if (r.status == 429) {
      expect_error(r, 429, "rate", std::nullopt, "past max_rate");
      refused_at = i;
    } else {
      EXPECT_EQ(r.status, 200) << r.describe();
    }
  }
  EXPECT_GE(refused_at, 0) << "no 429 in 20 quick measurements at max_rate 5";
  EXPECT_LE(refused_at, 2) << "the burst allows one more measurement, not " << refused_at;
}

TEST_F(ExternalTest, MissedDeadlinesHoldTheSafeInputStallAfterMaxMissedAndAMeasurementResumes) {
  start();
  const std::string id = create(
      external_doc({{"timeout", 0.05}, {"safe_input", {0.1}}, {"max_missed", 3}}, "deadline"));
  ASSERT_FALSE(id.empty());
  measure_ok(id, 0);
  json d = wait_external(id, [](const json& x) { return x.value("missed", 0L) >= 3; });
  ASSERT_EQ(d["external"].value("missed", 0L), 3) << d.dump();
  EXPECT_TRUE(d["external"].value("stalled", false)) << d.dump();
  EXPECT_EQ(d["external"].value("expected_k", -1L), 4) << d.dump();
  EXPECT_EQ(d["external"].value("consecutive_missed", -1L), 3) << d.dump();
  // Stalled: the stepper's deadline passes again and again, and no miss is recorded.
  std::this_thread::sleep_for(300ms);
  d = describe(id);
  EXPECT_EQ(d["external"].value("missed", 0L), 3) << "a stalled session records no miss";
  EXPECT_EQ(d["external"].value("expected_k", -1L), 4) << d.dump();

  const HttpResponse s = client().get("/v1/sessions/" + id + "/samples?format=json");
  ASSERT_EQ(s.status, 200) << s.describe();
  const json rows = s.json_body().value("samples", json::array());
  ASSERT_EQ(rows.size(), 4u) << s.body;
  for (const json& row : rows) {
    const long k = row.value("k", -1L);
    EXPECT_EQ(row.value("missed", false), k > 0) << row.dump();
    if (k > 0) {
      EXPECT_EQ(row["u_applied"], json({0.1})) << "the safe input at a miss: " << row.dump();
    }
  }

  const json a = measure_ok(id, 4);
  EXPECT_EQ(a.value("k", -1L), 4) << a.dump();
  EXPECT_EQ(a.value("missed", -1L), 3) << a.dump();
  d = describe(id);
  EXPECT_FALSE(d["external"].value("stalled", true)) << d.dump();
  EXPECT_GE(d["external"].value("expected_k", -1L), 5) << d.dump();

  const HttpResponse rec = client().get("/v1/sessions/" + id + "/record");
  ASSERT_EQ(rec.status, 200) << rec.describe();
  const json ex = rec.json_body().value("exchanges", json::array());
  ASSERT_GE(ex.size(), 5u) << rec.body;
  EXPECT_EQ(ex[0]["y"], measurement(0)["y"]) << "the measurement as sent: " << ex[0].dump();
  for (long k = 1; k <= 3; ++k) {
    EXPECT_EQ(ex[k].value("k", -1L), k) << ex[k].dump();
    EXPECT_TRUE(ex[k].value("missed", false)) << ex[k].dump();
    EXPECT_FALSE(ex[k].contains("y")) << ex[k].dump();
    EXPECT_EQ(ex[k]["u"], json({0.1})) << ex[k].dump();
  }
  EXPECT_EQ(ex[4]["y"], measurement(4)["y"]) << ex[4].dump();
  EXPECT_FALSE(ex[4].value("missed", false)) << ex[4].dump();
  EXPECT_EQ(ex[4]["u"], a["u"]) << "the input answered is the one recorded";
}

TEST_F(ExternalTest, TheRecordHoldsTheExchangesAsSent) {
  start();
  const std::string id = create(external_doc());
  ASSERT_FALSE(id.empty());
  std::vector<json> answers;
  for (long k = 0; k < 4; ++k) {
    json m = measurement(k);
    // Values with every digit a double has: the record must keep them exactly.
    m["y"][1] = 0.1 + 0.2 + 1e-17 * static_cast<double>(k);
    if (k == 2) m["x_true"] = {0.812345678901234, 0.798765432109876};
    const HttpResponse r = measure(id, m);
    ASSERT_EQ(r.status, 200) << r.describe();
    answers.push_back(r.json_body());
  }
  const HttpResponse rec = client().get("/v1/sessions/" + id + "/record");
  ASSERT_EQ(rec.status, 200) << rec.describe();
  const json b = rec.json_body();
  EXPECT_EQ(b.value("format", ""), "tubeguard-record") << rec.body;
  EXPECT_EQ(b.value("session", ""), id) << rec.body;
  EXPECT_EQ(b["scenario"], external_doc()) << "the document as created";
  const json ex = b.value("exchanges", json::array());
  ASSERT_EQ(ex.size(), 4u) << rec.body;
  for (long k = 0; k < 4; ++k) {
    EXPECT_EQ(ex[k].value("k", -1L), k);
    EXPECT_EQ(ex[k]["y"][0].get<double>(), measurement(k)["y"][0].get<double>());
    EXPECT_EQ(ex[k]["y"][1].get<double>(), 0.1 + 0.2 + 1e-17 * static_cast<double>(k));
    EXPECT_EQ(ex[k]["u"], answers[k]["u"]);
    EXPECT_EQ(ex[k].contains("x_true"), k == 2) << ex[k].dump();
    EXPECT_FALSE(ex[k].value("missed", false));
  }
  EXPECT_EQ(ex[2]["x_true"], json({0.812345678901234, 0.798765432109876}));
}

TEST_F(ExternalTest, ExternalSessionsCountInMaxSessions) {
  start({"--max-sessions", "2"});
  create(external_doc());
  create(external_doc());
  expect_error(client().post("/v1/sessions", external_doc()), 429, "too_many_sessions",
               std::nullopt, "a third external session with --max-sessions 2");
  EXPECT_EQ(client()
                .post("/v1/sessions",
                      {{"name", "sim"}, {"plant", {{"x0", {0.8, 0.8}}}}, {"pace", "manual"}})
                .status,
            429)
      << "a simulated one past two external ones";
}

json modbus_doc(const std::string& host, int port) {
  return external_doc(
      {{"modbus",
        {{"host", host},
         {"port", port},
         {"measurements", {{{"register", 0}, {"scale", 1e-4}}, {{"register", 1}, {"scale", 1e-4}}}},
         {"inputs", {{{"register", 10}, {"scale", 1e-4}}}}}}},
      "modbus");
}

TEST_F(ExternalTest, AModbusHostOutsideTheAllowListIs422) {
  start();
  expect_error(client().post("/v1/sessions", modbus_doc("10.0.0.1", 502)), 422, "invalid",
               "plant.external.modbus.host", "10.0.0.1 with the default allow list");
  // Loopback is allowed by default: made, whether or not anything listens there.
  const std::string id = create(modbus_doc("127.0.0.1", 1));
  EXPECT_FALSE(id.empty());
}

TEST_F(ExternalTest, ModbusAllowReplacesTheDefaultList) {
  start({"--modbus-allow", "127.0.0.1:1502,192.168.*:502"});
  EXPECT_FALSE(create(modbus_doc("127.0.0.1", 1502)).empty()) << "listed";
  EXPECT_FALSE(create(modbus_doc("192.168.0.7", 502)).empty()) << "matched by a pattern";
  for (const auto& [host, port] : std::vector<std::pair<std::string, int>>{
           {"127.0.0.1", 1}, {"192.168.0.7", 503}, {"10.0.0.1", 502}}) {
    const HttpResponse r = client().post("/v1/sessions", modbus_doc(host, port));
    expect_error(r, 422, "invalid", "plant.external.modbus.host",
                 host + ":" + std::to_string(port) + " not in --modbus-allow");
    EXPECT_NE(r.body.find("127.0.0.1:1502, 192.168.*:502"), std::string::npos)
        << "the message lists what is allowed: " << r.body;
  }
}

// ---- Recovery ---------------------------------------------------------------------------------

class ExternalRecoveryTest : public ExternalTest {
 protected:
  void SetUp() override {
    ExternalTest::SetUp();
    state_dir_ = dir_.file("state");
  }
  void wait_recovered() {
    const auto deadline = Clock::now() + 300s;
    while (client().get("/v1/health").json_body().value("recovering", -1L) != 0 &&
           Clock::now() < deadline)
      std::this_thread::sleep_for(10ms);
    ASSERT_EQ(client().get("/v1/health").json_body().value("recovering", -1L), 0);
  }

  // Measurements, an attack command and a miss, then the server stopped by `sig`, and a new one
  // on the same state folder: the session is back where it was and goes on.
  void survives(int sig) {
    start();
    // One miss in a row stalls the session: the misses are then exactly those waited for.
    const std::string id = create(
        external_doc({{"timeout", 0.05}, {"safe_input", {0.1}}, {"max_missed", 1}}, "recovered"));
    ASSERT_FALSE(id.empty());
    measure_ok(id, 0);
    json d = wait_external(id, [](const json& x) { return x.value("stalled", false); });
    ASSERT_EQ(d["external"].value("expected_k", -1L), 2) << d.dump();
    const HttpResponse attack = client().post("/v1/sessions/" + id + "/commands",
                                              {{"cmd", "attack"},
                                               {"channel", "sensor"},
                                               {"index", 0},
                                               {"duration", 10.0},
                                               {"profile", {{"type", "bias"}, {"value", -0.1}}}});
    ASSERT_EQ(attack.status, 200) << attack.describe();
    measure_ok(id, 2);
    d = wait_external(id, [](const json& x) { return x.value("stalled", false); });
    ASSERT_TRUE(d["external"].value("stalled", false)) << d.dump();
    const long expected = d["external"].value("expected_k", -1L);
    const long missed = d["external"].value("missed", -1L);
    ASSERT_GE(missed, 2) << d.dump();
    // A command after the misses: it is answered once they are stored too, so that after a kill
    // they come back with it (a miss no answer depended on may be lost with the last second).
    const HttpResponse set =
        client().post("/v1/sessions/" + id + "/commands",
                      {{"cmd", "set"}, {"params", {{"detector.delta", 0.02}}}});
    ASSERT_EQ(set.status, 200) << set.describe();
    const HttpResponse before = client().get("/v1/sessions/" + id + "/record");
    ASSERT_EQ(before.status, 200) << before.describe();
    const json commands = client().get("/v1/sessions/" + id + "/commands").json_body();

    client_.reset();
    ASSERT_TRUE(server_->signal_and_wait(sig, 30s)) << "the server did not exit on " << sig;
    start();
    wait_recovered();
    d = describe(id);
    EXPECT_EQ(d.value("state", ""), "running") << d.dump();
    EXPECT_EQ(d.value("k", -1L), expected) << d.dump();
    EXPECT_EQ(d["external"].value("expected_k", -1L), expected) << d.dump();
    EXPECT_EQ(d["external"].value("missed", -1L), missed) << d.dump();
    const HttpResponse after = client().get("/v1/sessions/" + id + "/record");
    ASSERT_EQ(after.status, 200) << after.describe();
    EXPECT_EQ(after.json_body(), before.json_body()) << "the record after the restart:\n"
                                                     << after.body << "\nbefore:\n"
                                                     << before.body;
    EXPECT_EQ(client().get("/v1/sessions/" + id + "/commands").json_body(), commands);
    const json a = measure_ok(id, expected);
    EXPECT_EQ(a.value("k", -1L), expected) << a.dump();
    EXPECT_EQ(a.value("missed", -1L), missed) << a.dump();
  }

  TempDir dir_;
};

TEST_F(ExternalRecoveryTest, AfterACleanStopTheSessionIsBackWithItsRecordAndGoesOn) {
  survives(SIGTERM);
}

TEST_F(ExternalRecoveryTest, AfterSigkillTheSessionIsBackWithItsRecordAndGoesOn) {
  survives(SIGKILL);
}

// One that had finished comes back ended, and its record is read back from the database.
TEST_F(ExternalRecoveryTest, AFinishedSessionsRecordIsExportedAfterARestart) {
  start();
  json doc = external_doc({}, "finished");
  doc["duration"] = 0.3;
  const std::string id = create(doc);
  ASSERT_FALSE(id.empty());
  for (long k = 0; k < 3; ++k) measure_ok(id, k);
  const json d = describe(id);
  ASSERT_EQ(d.value("state", ""), "finished") << d.dump();
  const HttpResponse before = client().get("/v1/sessions/" + id + "/record");
  ASSERT_EQ(before.status, 200) << before.describe();
  ASSERT_EQ(before.json_body()["exchanges"].size(), 3u) << before.body;

  client_.reset();
  ASSERT_TRUE(server_->signal_and_wait(SIGTERM, 30s));
  start();
  wait_recovered();
  EXPECT_EQ(describe(id).value("state", ""), "finished");
  const HttpResponse after = client().get("/v1/sessions/" + id + "/record");
  ASSERT_EQ(after.status, 200) << after.describe();
  EXPECT_EQ(after.json_body(), before.json_body()) << after.body << "\nbefore:\n" << before.body;
}

}  // namespace
}  // namespace tubeguard::test
