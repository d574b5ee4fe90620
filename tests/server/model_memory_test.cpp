// --max-model-memory at its limit: the model memory of every session, run and model check
// (api::run_model_bytes, which tests/engine/model_memory_test.cpp holds to the allocator's
// figures) adds up to at most the bound; the next one is 429 model_memory, and a deletion or an
// evicted run gives its share back. Counted in bytes from /metrics, never timed.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "api/model_document.hpp"
#include "api/models.hpp"
#include "harness.hpp"
#include "tests/api/maximal_document.hpp"

namespace tubeguard::test {
namespace {

constexpr std::size_t kMiB = std::size_t{1} << 20;

// The largest document the bounds accept: 8 states, 8 inputs, both tapes near 100,000 entries.
struct Maximal {
  json model;
  std::size_t bytes = 0;  // what one session of it holds
};

const Maximal& maximal() {
  static const Maximal m = [] {
    Maximal x;
    x.model = testing::maximal_document(8, 8, testing::maximal_terms(8, 8));
    x.bytes = api::run_model_bytes(*api::load_model_document(x.model, "plant.model"));
    return x;
  }();
  return m;
}

std::size_t builtin_bytes() {
  return api::run_model_bytes(*api::find_model("coupled_tanks")->compiled);
}

json session(const json& model) {
  json doc = {{"name", "memory"}, {"pace", "manual"}, {"controller", {{"horizon", 2}}}};
  if (!model.is_null()) doc["plant"] = {{"model", model}};
  return doc;
}

// A server whose model memory holds exactly `fit` maximal sessions (and half of one more).
class ModelMemoryTest : public ::testing::Test {
 protected:
  static constexpr int kFit = 3;

  void start(std::vector<std::string> extra = {}) {
    ::signal(SIGPIPE, SIG_IGN);
    limit_mib_ = (2 * kFit + 1) * maximal().bytes / 2 / kMiB;
    ASSERT_GE(limit_mib_ * kMiB, kFit * maximal().bytes);
    ASSERT_LT(limit_mib_ * kMiB, (kFit + 1) * maximal().bytes);
    std::vector<std::string> args = {"--listen", "127.0.0.1:0",        "--steppers",
                                     "1",        "--max-model-memory", std::to_string(limit_mib_)};
    args.insert(args.end(), extra.begin(), extra.end());
    ASSERT_TRUE(server_.start(args)) << server_.stderr_text();
    client_ = std::make_unique<HttpClient>(server_.port(), "");
  }
  void TearDown() override {
    client_.reset();
    server_.stop();
  }
  HttpClient& client() { return *client_; }

  // tubeguard_model_memory_bytes (and _limit_bytes) from /metrics.
  std::size_t gauge(const std::string& name) {
    const std::string text = client().get("/metrics").body;
    const std::string key = "\n" + name + " ";
    const auto at = text.find(key);
    if (at == std::string::npos) {
      ADD_FAILURE() << name << " is not in /metrics:\n" << text;
      return 0;
    }
    return std::stoull(text.substr(at + key.size()));
  }
  std::size_t held() { return gauge("tubeguard_model_memory_bytes"); }

  std::string create(const json& doc) {
    const HttpResponse r = client().post("/v1/sessions", doc, std::chrono::seconds(60));
    EXPECT_EQ(r.status, 201) << r.describe();
    return r.json_body().value("id", "");
  }
  void expect_full(const HttpResponse& r, const std::string& path, const char* what) {
    EXPECT_EQ(r.status, 429) << what << ": " << r.describe();
    const json e = r.json_body()["error"];
    EXPECT_EQ(e.value("code", ""), "model_memory") << what << ": " << r.body;
    EXPECT_EQ(e.value("path", ""), path) << what << ": " << r.body;
    EXPECT_NE(e.value("message", "").find(path), std::string::npos) << what << ": " << r.body;
    EXPECT_NE(e.value("message", "").find(std::to_string(maximal().bytes)), std::string::npos)
        << what << ": the message says what the model needs: " << r.body;
  }

  std::size_t limit_mib_ = 0;
  ServerProcess server_;
  std::unique_ptr<HttpClient> client_;
};

TEST_F(ModelMemoryTest, MaximalSessionsFillTheBoundExactlyAndADeletionGivesItsShareBack) {
  start();
  const std::size_t b = maximal().bytes;
  EXPECT_EQ(gauge("tubeguard_model_memory_limit_bytes"), limit_mib_ * kMiB);
  EXPECT_EQ(held(), 0u);
  std::vector<std::string> ids;
  for (int i = 0; i < kFit; ++i) ids.push_back(create(session(maximal().model)));
  EXPECT_EQ(held(), kFit * b);
  expect_full(client().post("/v1/sessions", session(maximal().model)), "plant.model",
              "one maximal session past the bound");
  expect_full(client().post("/v1/models/check", {{"model", maximal().model}}), "model",
              "a model check past the bound");
  EXPECT_EQ(held(), kFit * b) << "a refused document holds nothing";
  // What is left of the bound still takes a built-in model's session: bytes are counted, not
  // documents.
  const std::string small = create(session(nullptr));
  EXPECT_EQ(held(), kFit * b + builtin_bytes());

  ASSERT_EQ(client().del("/v1/sessions/" + ids[0]).status, 200);
  EXPECT_EQ(held(), (kFit - 1) * b + builtin_bytes()) << "the deleted session's share is back";
  ids[0] = create(session(maximal().model));
  EXPECT_EQ(held(), kFit * b + builtin_bytes());
  expect_full(client().post("/v1/sessions", session(maximal().model)), "plant.model", "full again");
  for (const std::string& id : ids) ASSERT_EQ(client().del("/v1/sessions/" + id).status, 200);
  ASSERT_EQ(client().del("/v1/sessions/" + small).status, 200);
  EXPECT_EQ(held(), 0u) << "nothing is held once every session is gone";
}

TEST_F(ModelMemoryTest, TheBoundAndMaxSessionsHoldTogether) {
  start({"--max-sessions", std::to_string(kFit + 1)});
  const std::size_t b = maximal().bytes;
  std::vector<std::string> ids;
  for (int i = 0; i < kFit; ++i) ids.push_back(create(session(maximal().model)));
  const std::string small = create(session(nullptr));
  EXPECT_EQ(held(), kFit * b + builtin_bytes());
  // Both bounds are reached: the count is checked first.
  const HttpResponse many = client().post("/v1/sessions", session(nullptr));
  EXPECT_EQ(many.status, 429) << many.describe();
  EXPECT_EQ(many.json_body()["error"].value("code", ""), "too_many_sessions") << many.body;
  // A place, but not the bytes.
  ASSERT_EQ(client().del("/v1/sessions/" + small).status, 200);
  expect_full(client().post("/v1/sessions", session(maximal().model)), "plant.model",
              "a place free, the bytes not");
  EXPECT_EQ(held(), kFit * b);
  // The bytes and a place.
  ASSERT_EQ(client().del("/v1/sessions/" + ids[0]).status, 200);
  create(session(maximal().model));
  EXPECT_EQ(held(), kFit * b);
  EXPECT_EQ(client().get("/v1/health").status, 200);
}

TEST_F(ModelMemoryTest, FinishedRunsAreEvictedForTheBytesASessionNeeds) {
  start();
  const std::size_t b = maximal().bytes;
  json run = session(maximal().model);
  run.erase("pace");
  run["duration"] = 0.1;  // one step
  for (int i = 0; i < kFit; ++i) {
    const HttpResponse r = client().post("/v1/runs", run, std::chrono::seconds(120));
    ASSERT_EQ(r.status, 200) << r.describe();
  }
  EXPECT_EQ(held(), kFit * b) << "a finished run is kept, with its model, until evicted";
  // The oldest finished run makes room, and its share goes with it.
  create(session(maximal().model));
  EXPECT_EQ(held(), kFit * b);
  const json listed = client().get("/v1/sessions").json_body();
  EXPECT_EQ(listed["sessions"].size(), static_cast<std::size_t>(kFit)) << listed.dump();
}

TEST_F(ModelMemoryTest, ACampaignsRunWaitsForTheBytesTheSessionsHold) {
  start();
  const std::size_t b = maximal().bytes;
  std::vector<std::string> ids;
  for (int i = 0; i < kFit; ++i) ids.push_back(create(session(maximal().model)));
  json base = session(maximal().model);
  base.erase("pace");
  base["duration"] = 0.1;
  const json campaign = {{"name", "waits"}, {"base", base}, {"seeds", {{"from", 1}, {"count", 1}}}};
  const HttpResponse c = client().post("/v1/campaigns", campaign, std::chrono::seconds(60));
  ASSERT_EQ(c.status, 201) << c.describe();
  const std::string path = "/v1/campaigns/" + c.json_body().value("id", "");
  // Running, its run waiting: the bound is full of sessions, and no run starts past it.
  json d = json::object();
  for (int i = 0; i < 2000 && d.value("state", "") != "running"; ++i) {
    d = client().get(path).json_body();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_EQ(d.value("state", ""), "running") << d.dump();
  for (int i = 0; i < 10; ++i) {
    EXPECT_EQ(held(), kFit * b);
    EXPECT_EQ(client().get(path).json_body().value("runs_done", -1), 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  // A session's share back, and the run takes it.
  ASSERT_EQ(client().del("/v1/sessions/" + ids[0]).status, 200);
  for (int i = 0; i < 6000 && d.value("state", "") == "running"; ++i) {
    d = client().get(path).json_body();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(d.value("state", ""), "finished") << d.dump();
  EXPECT_EQ(d.value("runs_done", -1), 1) << d.dump();
  EXPECT_EQ(held(), (kFit - 1) * b) << "the run's share is back once it has ended";
}

}  // namespace
}  // namespace tubeguard::test
