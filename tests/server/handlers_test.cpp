// The route handlers in process, without sockets: each class made with the collaborators it
// uses (a registry, a stepper pool, a store without a database, the metrics), driven through a
// Call as the router gives one, and through the route table for what the table decides.
#include <gtest/gtest.h>

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>

#include "server/campaign_queue.hpp"
#include "server/handlers.hpp"
#include "server/log.hpp"
#include "server/routes.hpp"
#include "server/service.hpp"
#include "tests/server/answer.hpp"

namespace tubeguard::server {
namespace {

using nlohmann::json;

using test::Answer;

Request post(const std::string& path, const json& body) {
  Request r;
  r.method = "POST";
  r.path = path;
  r.content_type = "application/json";
  r.body = body.dump();
  return r;
}

// A manual-pace session on the default plant: it steps only when told.
const json kManual = {{"name", "manual"}, {"pace", "manual"}};

class HandlersTest : public ::testing::Test {
 protected:
  explicit HandlersTest(ServiceOptions options = {})
      : options_(std::move(options)),
        memory_(options_.max_model_memory),
        registry_(options_.max_sessions, memory_),
        store_(options_),
        steppers_(1, registry_, store_, metrics_),
        factory_(options_, steppers_.interrupt()),
        sessions_(registry_, steppers_, store_, factory_, options_),
        outputs_(renderer_),
        service_(registry_, metrics_, steppers_.size(), streams_, websockets_) {
    log::configure(log::Format::text, log::Level::error);
    steppers_.start();
  }
  ~HandlersTest() override {
    steppers_.stop();
    renderer_.stop();
  }

  // A Call as the router makes one for a matched row.
  Call call(Request& req, Answer& a, const std::string& label) {
    Call c{req, a.reply(), metrics_};
    c.label = label;
    return c;
  }
  std::shared_ptr<Entry> created(Answer& a) {
    const Response r = a.get();
    EXPECT_EQ(r.status, 201) << r.body;
    return registry_.find(json::parse(r.body).value("id", ""));
  }

  ServiceOptions options_;
  Metrics metrics_;
  ModelMemory memory_;
  SessionRegistry registry_;
  SessionStore store_;
  StepperPool steppers_;
  SessionFactory factory_;
  RenderWorker renderer_;
  std::atomic<std::size_t> streams_{0}, websockets_{0};
  SessionHandlers sessions_;
  OutputHandlers outputs_;
  ServiceHandlers service_;
};

TEST_F(HandlersTest, ACreatedSessionStepsOnCommandAndServesItsSamples) {
  Request create = post("/v1/sessions", kManual);
  Answer made;
  Call c = call(create, made, "/v1/sessions");
  sessions_.create_session(c);
  const auto e = created(made);
  ASSERT_TRUE(e);
  EXPECT_EQ(e->current_state(), api::State::running);

  Request step = post("/v1/sessions/" + e->id + "/commands", {{"cmd", "step"}, {"n", 5}});
  Answer stepped;
  Call s = call(step, stepped, "/v1/sessions/{id}/commands");
  s.entry = e;
  s.session = e->id;
  sessions_.command(s);
  const Response answer = stepped.get();
  EXPECT_EQ(answer.status, 200) << answer.body;
  EXPECT_EQ(json::parse(answer.body).value("k_end", -1L), 5) << answer.body;

  Request read;
  read.method = "GET";
  Answer samples;
  Call r = call(read, samples, "/v1/sessions/{id}/samples");
  r.entry = e;
  r.query = {{"format", "json"}};
  outputs_.samples(r);
  const json body = json::parse(samples.get().body);
  ASSERT_TRUE(body.contains("samples")) << body.dump();
  ASSERT_EQ(body["samples"].size(), 5u) << body.dump();
  EXPECT_EQ(body["samples"][0]["k"], 0);
  EXPECT_EQ(body["samples"][4]["k"], 4);
}

// With a state folder: the session and its commands are stored in their stepper's round and
// answered once it has committed.
class StoredHandlersTest : public HandlersTest {
 protected:
  StoredHandlersTest() : HandlersTest(in(folder())) {}
  ~StoredHandlersTest() override {
    steppers_.stop();
    std::filesystem::remove_all(folder());
  }
  static std::filesystem::path folder() {
    static const auto dir =
        std::filesystem::temp_directory_path() / ("tubeguard-handlers-state-" + new_id());
    return dir;
  }
  static ServiceOptions in(const std::filesystem::path& dir) {
    ServiceOptions o;
    o.state_dir = dir.string();
    return o;
  }
};

TEST_F(StoredHandlersTest, ASessionAndItsCommandAreStoredBeforeTheyAreAnswered) {
  Request create = post("/v1/sessions", kManual);
  Answer made;
  Call c = call(create, made, "/v1/sessions");
  sessions_.create_session(c);
  const auto e = created(made);
  ASSERT_TRUE(e);
  EXPECT_TRUE(e->kept);

  Request pause = post("/v1/sessions/" + e->id + "/commands", {{"cmd", "pause"}});
  Answer paused;
  Call p = call(pause, paused, "/v1/sessions/{id}/commands");
  p.entry = e;
  p.session = e->id;
  sessions_.command(p);
  EXPECT_EQ(paused.get().status, 200);

  const auto stored = store_.with([](StateStore& db) { return db.load(); });
  ASSERT_EQ(stored.size(), 1u);
  EXPECT_EQ(stored[0].id, e->id);
  ASSERT_EQ(stored[0].commands.size(), 1u);
  EXPECT_EQ(json::parse(stored[0].commands[0].command), json({{"cmd", "pause"}}));
  EXPECT_EQ(metrics_.requests("/v1/sessions", 201), 1);
  EXPECT_EQ(metrics_.requests("/v1/sessions/{id}/commands", 200), 1);
}

TEST_F(HandlersTest, ABadDocumentIsRefusedNamingItsField) {
  Request create = post("/v1/sessions",
                        {{"name", "bad"}, {"pace", "manual"}, {"controller", {{"horizon", -3}}}});
  Answer a;
  Call c = call(create, a, "/v1/sessions");
  try {
    sessions_.create_session(c);
    ADD_FAILURE() << "created";
  } catch (...) {
    const HttpError e = http_error(std::current_exception());
    EXPECT_EQ(e.status, 422);
    EXPECT_EQ(e.path, "controller.horizon") << e.message;
  }
  EXPECT_EQ(registry_.entries().size(), 0u);
}

TEST_F(HandlersTest, TheRouteTableAnswers404And4xxWithTheFieldAndCountsEachReply) {
  struct NoExchange : ExternalExchange {
    void exchange(const std::string&, std::string, ExchangeDone done) override {
      done(409, error_body("conflict", "not external"));
    }
  } exchange;
  StreamHandlers streams(options_, std::make_shared<std::atomic<std::size_t>>(0), exchange);
  const auto dir = std::filesystem::temp_directory_path() / ("tubeguard-handlers-" + new_id());
  CampaignQueue held(
      dir, CampaignLimits{}, CampaignSolveBounds{}, api::ParseOptions{}, [] { return false; },
      memory_);
  CampaignHandlers campaigns(held);
  ModelHandlers models(memory_);
  ExternalHandlers external(registry_, steppers_, store_, metrics_);
  const Router router(
      route_table(service_, sessions_, streams, outputs_, campaigns, models, external), "",
      registry_, metrics_);

  Request missing;
  missing.method = "GET";
  missing.path = "/v1/sessions/0123456789abcdef";
  Answer a404;
  router.handle(missing, a404.reply());
  const Response r404 = a404.get();
  EXPECT_EQ(r404.status, 404);
  EXPECT_EQ(json::parse(r404.body)["error"]["path"], "id") << r404.body;

  Request bad = post("/v1/sessions",
                     {{"name", "bad"}, {"pace", "manual"}, {"controller", {{"horizon", 1.5}}}});
  Answer a422;
  router.handle(bad, a422.reply());
  const Response r422 = a422.get();
  EXPECT_EQ(r422.status, 422) << r422.body;
  EXPECT_EQ(json::parse(r422.body)["error"]["path"], "controller.horizon") << r422.body;

  Request good = post("/v1/sessions", kManual);
  Answer a201;
  router.handle(good, a201.reply());
  EXPECT_EQ(a201.get().status, 201);

  EXPECT_EQ(metrics_.requests("/v1/sessions/{id}", 404), 1);
  EXPECT_EQ(metrics_.requests("/v1/sessions", 422), 1);
  EXPECT_EQ(metrics_.requests("/v1/sessions", 201), 1);

  Request scrape;
  scrape.method = "GET";
  scrape.path = "/metrics";
  Answer text;
  router.handle(scrape, text.reply());
  const std::string m = text.get().body;
  EXPECT_NE(m.find("tubeguard_http_requests_total{route=\"/v1/sessions\",status=\"201\"} 1\n"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("tubeguard_sessions{state=\"running\"} 1\n"), std::string::npos) << m;
  EXPECT_EQ(metrics_.requests("/metrics", 200), 1) << "counted once sent";
  held.stop();
  std::filesystem::remove_all(dir);
}

// Room for two sessions: a third document is refused on the thread that received it, before a
// stepper is asked to build its controller (a flood of them costs the steppers nothing).
class FullHandlersTest : public HandlersTest {
 protected:
  FullHandlersTest() : HandlersTest(two()) {}
  static ServiceOptions two() {
    ServiceOptions o;
    o.max_sessions = 2;
    return o;
  }
};

TEST_F(FullHandlersTest, AFullServerRefusesANewSessionBeforeAStepperBuildsIt) {
  for (int i = 0; i < 2; ++i) {
    Request create = post("/v1/sessions", kManual);
    Answer made;
    Call c = call(create, made, "/v1/sessions");
    sessions_.create_session(c);
    ASSERT_TRUE(created(made));
  }
  Request more = post("/v1/sessions", kManual);
  Answer refused;
  Call c = call(more, refused, "/v1/sessions");
  try {
    sessions_.create_session(c);
    ADD_FAILURE() << "a third session was handed to a stepper";
  } catch (const HttpError& e) {
    EXPECT_EQ(e.status, 429);
    EXPECT_STREQ(e.code, "too_many_sessions");
  }
  EXPECT_EQ(steppers_.making(), 0);
  EXPECT_EQ(registry_.entries().size(), 2u);
}

// A campaign folder whose status.json names a state this version does not know (a newer
// one's, an edit) is kept with its records and listed failed, saying why; never removed.
TEST(CampaignRecovery, AFolderWithAnUnknownStateIsKeptAndShownFailed) {
  log::configure(log::Format::text, log::Level::error);
  const auto dir = std::filesystem::temp_directory_path() / ("tubeguard-campaigns-" + new_id());
  const std::string id = "c" + new_id();
  const auto folder = dir / id;
  std::filesystem::create_directories(folder);
  const json campaign = {{"name", "kept"},
                         {"base", {{"name", "short"}, {"duration", 1.0}}},
                         {"seeds", {{"from", 1}, {"count", 2}}}};
  std::ofstream(folder / "campaign.json") << campaign.dump();
  std::ofstream(folder / "status.json") << R"({"seq":1,"state":"archived"})";
  {
    ModelMemory memory(1 << 20);
    CampaignQueue q(
        dir, CampaignLimits{}, CampaignSolveBounds{}, api::ParseOptions{}, [] { return false; },
        memory, true);
    const auto d = q.describe(id);
    ASSERT_TRUE(d) << q.list().dump();
    EXPECT_EQ(d->value("state", ""), "failed") << d->dump();
    EXPECT_NE(d->value("error", "").find("unknown state archived"), std::string::npos) << d->dump();
  }
  EXPECT_TRUE(std::filesystem::exists(folder / "campaign.json"));
  std::filesystem::remove_all(dir);
}

// A status.json whose seq is no integer the queue can count on (past 64 bits, negative, a
// fraction) keeps its folder as well, listed failed; the next campaign is numbered past the rest.
TEST(CampaignRecovery, AFolderWithAnInvalidSeqIsKeptAndShownFailed) {
  log::configure(log::Format::text, log::Level::error);
  const auto dir = std::filesystem::temp_directory_path() / ("tubeguard-campaigns-" + new_id());
  const json campaign = {{"name", "kept"},
                         {"base", {{"name", "short"}, {"duration", 1.0}}},
                         {"seeds", {{"from", 1}, {"count", 2}}}};
  const std::vector<std::string> seqs = {"4009223372036854775807", "9223372036854775807", "-3",
                                         "2.5", "\"7\""};
  std::vector<std::string> ids;
  for (const std::string& seq : seqs) {
    ids.push_back("c" + new_id());
    std::filesystem::create_directories(dir / ids.back());
    std::ofstream(dir / ids.back() / "campaign.json") << campaign.dump();
    std::ofstream(dir / ids.back() / "status.json")
        << R"({"seq":)" + seq + R"(,"state":"finished"})";
  }
  {
    ModelMemory memory(1 << 20);
    CampaignQueue q(
        dir, CampaignLimits{}, CampaignSolveBounds{}, api::ParseOptions{}, [] { return false; },
        memory, true);
    for (std::size_t i = 0; i < ids.size(); ++i) {
      const auto d = q.describe(ids[i]);
      ASSERT_TRUE(d) << seqs[i] << ": " << q.list().dump();
      EXPECT_EQ(d->value("state", ""), "failed") << seqs[i] << ": " << d->dump();
      EXPECT_NE(d->value("error", "").find("no valid seq"), std::string::npos) << d->dump();
    }
  }
  for (const std::string& id : ids)
    EXPECT_TRUE(std::filesystem::exists(dir / id / "campaign.json"));
  std::filesystem::remove_all(dir);
}

// The model memory's leases: each gives its bytes back once, whichever way it goes.
TEST(ModelMemoryLeases, GiveTheirBytesBackOnceWhicheverWayTheyGo) {
  ModelMemory memory(100);
  std::optional<ModelMemory::Lease> a = memory.take(60);
  ASSERT_TRUE(a);
  EXPECT_FALSE(memory.take(41)) << "60 + 41 is past 100";
  EXPECT_FALSE(memory.take(101, 1000)) << "more than the bound never fits";
  std::optional<ModelMemory::Lease> b = memory.take(41, 10);  // a finished run's 10 to evict
  ASSERT_TRUE(b);
  EXPECT_TRUE(memory.over());
  EXPECT_EQ(memory.held(), 101u);
  ModelMemory::Lease moved = std::move(*b);
  b.reset();
  EXPECT_EQ(memory.held(), 101u) << "a moved-from lease holds nothing";
  moved.release();
  moved.release();
  EXPECT_EQ(memory.held(), 60u);
  { const ModelMemory::Lease forced = memory.force(500); }
  EXPECT_EQ(memory.held(), 60u);
  const std::atomic<bool> stop{true};
  EXPECT_FALSE(memory.wait(50, stop)) << "a stopped wait takes nothing";
  a.reset();
  EXPECT_EQ(memory.held(), 0u);
  const HttpError e = memory.full(7, "plant.model");
  EXPECT_EQ(e.status, 429);
  EXPECT_STREQ(e.code, "model_memory");
  EXPECT_EQ(e.path, "plant.model");
}

// The registry gives an entry's share back as it leaves: a deletion, a finished run evicted for
// the bytes a new one needs; and refuses an entry whose share would leave it over the bound.
TEST(RegistryModelMemory, AnEntrysShareGoesBackAsItLeavesAndOneOverTheBoundIsRefused) {
  ModelMemory memory(100);
  SessionRegistry registry(10, memory);
  const auto forget = [](const std::string&) { return true; };
  const auto admit = [](const std::vector<long>&) { return 0; };
  auto entry = [&](const std::string& id, std::size_t bytes, std::size_t spare) {
    auto e = std::make_shared<Entry>();
    e->id = id;
    e->run = true;
    std::optional<ModelMemory::Lease> l = memory.take(bytes, spare);
    if (l) e->model_memory = std::move(*l);
    return l ? e : nullptr;
  };
  auto a = entry("a", 60, registry.spare_memory());
  registry.add(a, 1, forget, admit);
  EXPECT_FALSE(entry("b", 50, registry.spare_memory())) << "a running run is no room";
  {
    std::lock_guard l(a->snap_m);
    a->state = api::State::finished;
  }
  EXPECT_EQ(registry.spare_memory(), 60u);
  auto b = entry("b", 50, registry.spare_memory());
  ASSERT_TRUE(b) << "a finished run's bytes are room";
  EXPECT_EQ(memory.held(), 110u);
  registry.add(b, 1, forget, admit);
  EXPECT_FALSE(registry.find("a")) << "evicted for the bytes";
  EXPECT_EQ(a->model_memory.bytes(), 0u);
  EXPECT_EQ(memory.held(), 50u) << "its share went with it, though the entry lives on here";
  auto c = entry("c", 40, 0);
  registry.add(c, 1, forget, admit);
  auto over = std::make_shared<Entry>();
  over->id = "d";
  over->model_memory = memory.force(20);
  try {
    registry.add(over, 1, forget, admit);
    ADD_FAILURE() << "added over the bound";
  } catch (const HttpError& e) {
    EXPECT_STREQ(e.code, "model_memory");
  }
  over.reset();
  EXPECT_EQ(memory.held(), 90u) << "a refused entry's share goes with it";
  registry.erase("b");
  registry.erase("c");
  EXPECT_EQ(memory.held(), 0u);
  EXPECT_TRUE(b && c);  // the entries outlive their places, their shares do not
}

// POST /v1/models/check holds its model's bytes while it works: past the bound it is 429.
TEST_F(HandlersTest, AModelCheckPastTheModelMemoryIs429) {
  ModelMemory tiny(1000);  // less than a built-in model's plant (3,192 bytes)
  ModelHandlers models(tiny);
  Request req = post("/v1/models/check", {{"model", "coupled_tanks"}});
  Answer a;
  Call c = call(req, a, "/v1/models/check");
  try {
    models.check_model(c);
    ADD_FAILURE() << "no 429";
  } catch (const HttpError& e) {
    EXPECT_EQ(e.status, 429);
    EXPECT_STREQ(e.code, "model_memory");
    EXPECT_EQ(e.path, "model");
  }
  EXPECT_EQ(tiny.held(), 0u);
  ModelMemory room(1 << 20);
  ModelHandlers checked(room);
  Answer b;
  Call d = call(req, b, "/v1/models/check");
  checked.check_model(d);
  EXPECT_EQ(b.get().status, 200);
  EXPECT_EQ(room.held(), 0u) << "given back once answered";
}

}  // namespace
}  // namespace tubeguard::server
