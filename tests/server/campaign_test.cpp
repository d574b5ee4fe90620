// /v1/campaigns over real HTTP: a finished campaign serves the bytes `tubeguard campaign` writes
// for the same document; bad documents are 422 naming the field; outputs of an unfinished one
// are 409; DELETE cancels; the campaign's threads run at nice 19; the bound on campaigns held.
#include <dirent.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "harness.hpp"

namespace tubeguard::test {
namespace {

using namespace std::chrono_literals;

std::string campaign_path() {
  return std::string(TUBEGUARD_SCENARIO_DIR) + "/../campaigns/small.json";
}
json small_campaign() { return json::parse(read_file(campaign_path())); }

// Many runs: it is still running whenever the test looks.
json long_campaign() {
  json c = small_campaign();
  c["seeds"] = {{"from", 1}, {"count", 250}};
  return c;
}

// The nice values of the process's threads.
std::vector<int> thread_nices(pid_t pid) {
  std::vector<int> out;
  const std::string dir = "/proc/" + std::to_string(pid) + "/task";
  DIR* d = opendir(dir.c_str());
  if (!d) return out;
  while (dirent* e = readdir(d)) {
    if (e->d_name[0] == '.') continue;
    std::ifstream in(dir + "/" + e->d_name + "/stat");
    std::string stat((std::istreambuf_iterator<char>(in)), {});
    const auto paren = stat.rfind(')');
    if (paren == std::string::npos) continue;
    std::istringstream fields(stat.substr(paren + 2));
    std::string f;
    // Fields from the third (state); nice is the 19th.
    for (int i = 3; i <= 19 && fields >> f; ++i)
      if (i == 19) out.push_back(std::stoi(f));
  }
  closedir(d);
  return out;
}

class CampaignServer : public ::testing::Test {
 protected:
  // At nice 0: on a loaded machine (CI runs two tests at once, under sanitizers) nice 19
  // would leave these campaigns a few percent of a core.
  virtual std::vector<std::string> args() {
    return {"--listen", "127.0.0.1:0", "--no-state", "--campaign-nice", "0"};
  }
  void SetUp() override {
    ::signal(SIGPIPE, SIG_IGN);
    ASSERT_TRUE(server_.start(args())) << server_.stderr_text();
    client_ = std::make_unique<HttpClient>(server_.port());
  }
  void TearDown() override { server_.stop(); }

  std::string create(const json& doc) {
    const HttpResponse r = client_->post("/v1/campaigns", doc);
    EXPECT_EQ(r.status, 201) << r.describe();
    const std::string id = r.json_body().value("id", "");
    EXPECT_EQ(r.header("location"), "/v1/campaigns/" + id);
    return id;
  }
  // Polls until the campaign leaves "queued" and "running" (a hang guard, not a time bound).
  json wait_end(const std::string& id) {
    json d;
    for (int i = 0; i < 12000; ++i) {
      d = client_->get("/v1/campaigns/" + id).json_body();
      if (d.value("state", "") != "queued" && d.value("state", "") != "running") break;
      std::this_thread::sleep_for(50ms);
    }
    return d;
  }
  void expect_error(const HttpResponse& r, int status, const json& path) {
    EXPECT_EQ(r.status, status) << r.describe();
    EXPECT_EQ(r.json_body()["error"]["path"], path) << r.body;
  }

  ServerProcess server_;
  std::unique_ptr<HttpClient> client_;
};

TEST_F(CampaignServer, AFinishedCampaignServesTheBytesTheCliWrites) {
  const std::string id = create(small_campaign());
  const json d = wait_end(id);
  ASSERT_EQ(d.value("state", ""), "finished") << d.dump();
  EXPECT_EQ(d["runs"], 6);
  EXPECT_EQ(d["runs_done"], 6);
  EXPECT_EQ(d["progress"], 1.0);
  EXPECT_EQ(d["summary"]["points"].size(), 2u);
  ASSERT_EQ(d["files"]["figures"].size(), 3u) << d.dump();

  TempDir dir;
  ASSERT_EQ(shell(shell_quote(TUBEGUARD_BIN) + " campaign " + shell_quote(campaign_path()) +
                  " --quiet --out " + shell_quote(dir.file("out"))),
            0);
  const HttpResponse runs = client_->get("/v1/campaigns/" + id + "/runs.csv");
  ASSERT_EQ(runs.status, 200) << runs.describe();
  EXPECT_EQ(runs.header("content-type"), "text/csv");
  EXPECT_EQ(runs.body, read_file(dir.file("out/runs.csv")));
  EXPECT_EQ(client_->get("/v1/campaigns/" + id + "/summary.csv").body,
            read_file(dir.file("out/summary.csv")));
  EXPECT_EQ(d["summary"], json::parse(read_file(dir.file("out/summary.json"))));
  ASSERT_EQ(d["files"]["summary_json"], "/v1/campaigns/" + id + "/summary.json");
  const HttpResponse summary = client_->get("/v1/campaigns/" + id + "/summary.json");
  EXPECT_EQ(summary.header("content-type"), "application/json");
  EXPECT_EQ(summary.body, read_file(dir.file("out/summary.json")));
  for (const char* name : {"tradeoff", "roc", "delays"}) {
    const HttpResponse png = client_->get("/v1/campaigns/" + id + "/figure.png?name=" + name);
    ASSERT_EQ(png.status, 200) << name;
    EXPECT_EQ(png.header("content-type"), "image/png");
    EXPECT_EQ(png.body, read_file(dir.file(std::string("out/figures/") + name + ".png"))) << name;
  }
  expect_error(client_->get("/v1/campaigns/" + id + "/figure.png?name=nope"), 404, "name");
  expect_error(client_->get("/v1/campaigns/" + id + "/figure.png?name=..%2Fruns"), 422, "name");
  const json list = client_->get("/v1/campaigns").json_body();
  ASSERT_EQ(list["campaigns"].size(), 1u);
  EXPECT_FALSE(list["campaigns"][0].contains("summary"));
  EXPECT_EQ(client_->del("/v1/campaigns/" + id).status, 200);
  expect_error(client_->get("/v1/campaigns/" + id), 404, "id");
}

// MUMPS is not reentrant: a campaign whose runs solve with it, on two steppers and beside a live
// MUMPS session, ran two MUMPS solves at once and crashed the server. Now the campaign finishes
// with the CLI's bytes and the session is stepped to its end beside it.
class MumpsCampaignServer : public CampaignServer {
 protected:
  std::vector<std::string> args() override {
    auto a = CampaignServer::args();
    a.insert(a.end(), {"--steppers", "2"});
    return a;
  }
};

TEST_F(MumpsCampaignServer, AMumpsCampaignBesideAMumpsSessionFinishesWithTheCliBytes) {
  json c = small_campaign();
  c["base"]["controller"]["solver"] = {{"linear_solver", "mumps"}};
  c["base"]["duration"] = 8.0;  // the attack from 6 s
  c["seeds"] = {{"from", 1}, {"count", 3}};
  json session = c["base"];
  session["pace"] = "max";  // on stepper 0, beside the campaign
  const HttpResponse made = client_->post("/v1/sessions", session);
  ASSERT_EQ(made.status, 201) << made.describe();
  const std::string sid = made.json_body().value("id", "");
  const std::string id = create(c);
  const json d = wait_end(id);
  ASSERT_EQ(d.value("state", ""), "finished") << d.dump() << server_.stderr_text();
  ASSERT_TRUE(server_.running()) << server_.stderr_text();
  EXPECT_EQ(client_->get("/v1/health").status, 200);
  json s;
  for (int i = 0; i < 12000; ++i) {  // a hang guard, not a time bound
    s = client_->get("/v1/sessions/" + sid).json_body();
    if (s.value("state", "") != "running") break;
    std::this_thread::sleep_for(50ms);
  }
  EXPECT_EQ(s.value("state", ""), "finished") << s.dump();

  TempDir dir;
  std::ofstream(dir.file("mumps.json")) << c.dump();
  ASSERT_EQ(shell(shell_quote(TUBEGUARD_BIN) + " campaign " + shell_quote(dir.file("mumps.json")) +
                  " --quiet --jobs 2 --out " + shell_quote(dir.file("out"))),
            0);
  EXPECT_EQ(client_->get("/v1/campaigns/" + id + "/runs.csv").body,
            read_file(dir.file("out/runs.csv")));
}

// A campaign folder that cannot be made (a full state disk, here a file where the folder goes)
// is 503 as for sessions, and the message carries no path of the server's.
class StatefulCampaignServer : public CampaignServer {
 protected:
  std::vector<std::string> args() override {
    return {"--listen", "127.0.0.1:0", "--state-dir", state_.path(), "--campaign-nice", "0"};
  }
  TempDir state_;
};

TEST_F(StatefulCampaignServer, AnUnwritableCampaignFolderIs503WithoutAPath) {
  std::filesystem::remove_all(state_.file("campaigns"));
  std::ofstream(state_.file("campaigns")) << "not a folder";
  const HttpResponse r = client_->post("/v1/campaigns", small_campaign());
  EXPECT_EQ(r.status, 503) << r.describe();
  EXPECT_EQ(r.json_body()["error"]["code"], "unavailable") << r.body;
  EXPECT_EQ(r.body.find(state_.path()), std::string::npos) << r.body;
  EXPECT_EQ(client_->get("/v1/campaigns").json_body()["campaigns"].size(), 0u);
  EXPECT_EQ(client_->get("/v1/health").status, 200);
}

// Campaigns live in the state folder: after a kill -9 a finished one is listed again with its
// outputs, an unfinished one resumes from its records to the bytes of an uninterrupted run,
// and a deleted one's folder is gone; no folder is left behind.
TEST_F(StatefulCampaignServer, CampaignsOutliveAKilledServer) {
  json a = small_campaign();
  a["seeds"] = {{"from", 1}, {"count", 1}};
  const std::string done = create(a);
  ASSERT_EQ(wait_end(done).value("state", ""), "finished");
  const std::string runs_before = client_->get("/v1/campaigns/" + done + "/runs.csv").body;
  const std::string gone = create(a);
  ASSERT_EQ(client_->del("/v1/campaigns/" + gone).status, 200);
  const std::string resumed = create(small_campaign());
  long before = 0;
  for (int i = 0; i < 12000 && before < 1; ++i) {  // a hang guard, not a time bound
    before = client_->get("/v1/campaigns/" + resumed).json_body().value("runs_done", 0L);
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_GE(before, 1);
  ASSERT_TRUE(server_.signal_and_wait(SIGKILL, 10s));

  ServerProcess again;
  ASSERT_TRUE(again.start(args())) << again.stderr_text();
  client_ = std::make_unique<HttpClient>(again.port());
  const json list = client_->get("/v1/campaigns").json_body();
  ASSERT_EQ(list["campaigns"].size(), 2u) << list.dump();
  EXPECT_EQ(list["campaigns"][0]["id"], done);
  EXPECT_EQ(list["campaigns"][0]["state"], "finished");
  EXPECT_EQ(list["campaigns"][1]["id"], resumed);
  EXPECT_GE(list["campaigns"][1]["runs_done"].get<long>(), before);
  EXPECT_EQ(client_->get("/v1/campaigns/" + done + "/runs.csv").body, runs_before);
  ASSERT_EQ(wait_end(resumed).value("state", ""), "finished") << again.stderr_text();

  TempDir dir;
  ASSERT_EQ(shell(shell_quote(TUBEGUARD_BIN) + " campaign " + shell_quote(campaign_path()) +
                  " --quiet --out " + shell_quote(dir.file("out"))),
            0);
  EXPECT_EQ(client_->get("/v1/campaigns/" + resumed + "/runs.csv").body,
            read_file(dir.file("out/runs.csv")));
  EXPECT_EQ(client_->get("/v1/campaigns/" + resumed + "/summary.json").body,
            read_file(dir.file("out/summary.json")));
  std::vector<std::string> folders;
  for (const auto& e : std::filesystem::directory_iterator(state_.file("campaigns")))
    folders.push_back(e.path().filename().string());
  std::sort(folders.begin(), folders.end());
  std::vector<std::string> expected{done, resumed};
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(folders, expected);
  again.stop();
}

TEST_F(CampaignServer, BadDocumentsAre422NamingTheField) {
  json c = small_campaign();
  c["seeds"]["count"] = 0;
  expect_error(client_->post("/v1/campaigns", c), 422, "seeds.count");
  c = small_campaign();
  c["base"] = "../scenarios/paper-fig3-tube-sensor-attack.json";  // no files from clients
  expect_error(client_->post("/v1/campaigns", c), 422, "base");
  c = small_campaign();
  c["grid"]["controller.horizon"] = {20, 1000};  // past the server's --max-horizon
  expect_error(client_->post("/v1/campaigns", c), 422, "grid[\"controller.horizon\"][1]");
  c = small_campaign();
  c["base"]["response"] = {{"mode", "model"}};
  expect_error(client_->post("/v1/campaigns", c), 422, "sweeps.primary");
  c = small_campaign();
  c["seeds"]["count"] = 100000;
  expect_error(client_->post("/v1/campaigns", c), 422, "seeds.count");
  EXPECT_EQ(client_->post_text("/v1/campaigns", "{\"name\": ").status, 400);
  expect_error(client_->get("/v1/campaigns/nope"), 404, "id");
  EXPECT_EQ(client_->get("/v1/campaigns").json_body()["campaigns"].size(), 0u);
}

// The service's default nice value.
class NiceCampaignServer : public CampaignServer {
 protected:
  std::vector<std::string> args() override { return {"--listen", "127.0.0.1:0", "--no-state"}; }
};

TEST_F(NiceCampaignServer, AnUnfinishedCampaignIs409ForItsOutputsRunsAtNice19AndDeleteCancelsIt) {
  const std::string id = create(long_campaign());
  expect_error(client_->get("/v1/campaigns/" + id + "/runs.csv"), 409, nullptr);
  // Its threads show up at nice 19 once it runs (the server's own threads are at 0).
  bool seen = false;
  for (int i = 0; i < 6000 && !seen; ++i) {
    for (int n : thread_nices(server_.pid())) seen = seen || n == 19;
    if (!seen) std::this_thread::sleep_for(20ms);
  }
  EXPECT_TRUE(seen) << "no thread of the server at nice 19";
  EXPECT_EQ(client_->get("/v1/campaigns/" + id).json_body().value("state", ""), "running");
  const HttpResponse del = client_->del("/v1/campaigns/" + id);
  ASSERT_EQ(del.status, 200) << del.describe();
  EXPECT_EQ(del.json_body()["state_before"], "running");
  expect_error(client_->get("/v1/campaigns/" + id), 404, "id");
  // The cancelled campaign's threads end (nothing left at nice 19).
  bool gone = false;
  for (int i = 0; i < 6000 && !gone; ++i) {
    const auto nices = thread_nices(server_.pid());
    gone = std::none_of(nices.begin(), nices.end(), [](int n) { return n == 19; });
    if (!gone) std::this_thread::sleep_for(20ms);
  }
  EXPECT_TRUE(gone);
}

class OneCampaignServer : public CampaignServer {
 protected:
  std::vector<std::string> args() override {
    return {"--listen", "127.0.0.1:0",         "--no-state", "--max-campaigns",
            "1",        "--max-campaign-runs", "600",        "--campaign-nice",
            "0"};
  }
};

TEST_F(OneCampaignServer, AnUnfinishedCampaignKeepsItsPlace) {
  const std::string id = create(long_campaign());
  expect_error(client_->post("/v1/campaigns", small_campaign()), 409, nullptr);
  ASSERT_EQ(client_->del("/v1/campaigns/" + id).status, 200);
  const std::string next = create(small_campaign());
  EXPECT_EQ(wait_end(next).value("state", ""), "finished");
  // A finished one gives its place to the next.
  const std::string third = create(small_campaign());
  expect_error(client_->get("/v1/campaigns/" + next), 404, "id");
  EXPECT_EQ(wait_end(third).value("state", ""), "finished");
}

}  // namespace
}  // namespace tubeguard::test
