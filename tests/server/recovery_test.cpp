// Sessions survive the server process: a server killed with SIGKILL while clients send commands
// to several sessions is restarted on the same --state-dir, and then every acknowledged command
// is in its session's log and every session's samples equal, byte for byte, those of a solo
// `tubeguard run` of its document with the logged commands written in as attacks and events.
// Also: what the server does with a state database that is damaged or another program's.
#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <regex>

#include "harness.hpp"

namespace tubeguard::test {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

// ---- Documents --------------------------------------------------------------------------------

// Stepped only by step commands.
json manual_doc(int i) {
  return {{"name", "manual-" + std::to_string(i)},
          {"plant", {{"x0", {0.8, 0.8}}}},
          {"noise", {{"sensor_std", {0.002, 0.002}}, {"seed", 10 + i}}},
          {"duration", 40.0},
          {"pace", "manual"}};
}

// As fast as the stepper goes: long enough to be running when the server is killed.
json max_doc(int i) {
  return {{"name", "max-" + std::to_string(i)},
          {"plant", {{"x0", {0.75, 0.8}}}},
          {"noise", {{"sensor_std", {0.002, 0.002}}, {"seed", 20 + i}}},
          {"attacks",
           {{{"channel", "sensor"},
             {"index", 1},
             {"start", 6.0},
             {"end", 9.0},
             {"profile", {{"type", "bias"}, {"value", 0.05}}}}}},
          {"duration", 100.0},
          {"pace", "max"}};
}

// The i-th command a client sends to a session; `last_attack` is the id of its newest attack.
json nth_command(bool manual, long i, long last_attack) {
  const double v = 0.001 * static_cast<double>(i % 17);
  switch (i % (manual ? 7 : 5)) {
    case 0:
      return {{"cmd", "set"}, {"params", {{"detector.threshold", 0.1 + v}}}};
    case 1:
      return {{"cmd", "attack"},
              {"channel", i % 2 ? "sensor" : "actuator"},
              {"duration", 1.5},
              {"profile", {{"type", "bias"}, {"value", i % 2 ? -0.05 - v : 0.1}}}};
    case 2:
      return {{"cmd", "set"}, {"params", {{"controller.tube.radius", 0.01 + v}}}};
    case 3:
      return last_attack >= 0 ? json{{"cmd", "stop_attack"}, {"id", last_attack}}
                              : json{{"cmd", "ack_alarm"}};
    case 4:
      return manual ? json{{"cmd", "step"}, {"n", 9}} : json{{"cmd", "ack_alarm"}};
    case 5:
      return {{"cmd", "step"}, {"n", 4}};
    default:
      return {{"cmd", "set"}, {"params", {{"controller.setpoint", {0.8, 0.78 + v}}}}};
  }
}

// The solo-run equivalent of a session: its document with the logged commands written in.
// An attack command becomes a document attack with the start and end of its answer; stop_attack
// ends it at the step it took effect (one that had not started is dropped); `set` becomes an
// event at the step it took effect. pause, resume, step, pace and ack_alarm change no sample.
json as_solo_document(json doc, const json& log) {
  doc.erase("pace");
  json attacks = doc.value("attacks", json::array());
  std::vector<std::optional<std::size_t>> slot(attacks.size());  // attack id -> index
  for (std::size_t i = 0; i < attacks.size(); ++i) slot[i] = i;
  json events = doc.value("events", json::array());
  for (const json& e : log) {
    const json& cmd = e["command"];
    const json& answer = e["answer"];
    const std::string name = cmd["cmd"];
    if (name == "attack") {
      json a = {{"channel", cmd["channel"]},
                {"index", cmd.value("index", 0)},
                {"profile", cmd["profile"]},
                {"start", answer["start"]},
                {"end", answer["end"]}};
      slot.resize(answer["id"].get<std::size_t>() + 1);
      slot[answer["id"].get<std::size_t>()] = attacks.size();
      attacks.push_back(a);
    } else if (name == "stop_attack") {
      const auto& at = slot.at(cmd["id"].get<std::size_t>());
      if (!at) continue;
      json& a = attacks[*at];
      const double now = answer["t"];
      if (a["start"].get<double>() >= now - 1e-9) {
        a = nullptr;  // never started, never will
      } else if (a["end"].is_null() || a["end"].get<double>() > now) {
        a["end"] = now;
      }
    } else if (name == "set") {
      events.push_back({{"at", answer["t"]}, {"set", cmd["params"]}});
    }
  }
  json kept = json::array();
  for (const json& a : attacks)
    if (!a.is_null()) kept.push_back(a);
  doc["attacks"] = kept;
  doc["events"] = events;
  return doc;
}

// The result without what depends on wall-clock time or on where the attacks were declared:
// detection_delay and false_alarms count from the first attack of the document, and a live
// attack command is not one, while in the solo document it is.
json comparable(json result) {
  if (result.contains("solver") && result["solver"].is_object())
    for (const char* k : {"median_ms", "p90_ms", "max_ms"}) result["solver"].erase(k);
  for (const char* k :
       {"session", "links", "name", "description", "detection_delay", "false_alarms"})
    result.erase(k);
  return result;
}

std::string first_difference(const std::string& a, const std::string& b) {
  std::size_t i = 0;
  while (i < a.size() && i < b.size() && a[i] == b[i]) ++i;
  if (i == a.size() && i == b.size()) return "identical";
  const auto line = std::count(a.begin(), a.begin() + static_cast<long>(i), '\n') + 1;
  return "first difference at byte " + std::to_string(i) + " (line " + std::to_string(line) +
         ", sizes " + std::to_string(a.size()) + " vs " + std::to_string(b.size()) + ")";
}

// ---- Fixture ----------------------------------------------------------------------------------

class RecoveryTest : public ::testing::Test {
 protected:
  void SetUp() override { ::signal(SIGPIPE, SIG_IGN); }

  std::string state() const { return dir_.file("state"); }
  std::vector<std::string> args() const {
    return {"--listen", "127.0.0.1:0", "--state-dir", state()};
  }
  void start(ServerProcess& p) {
    ASSERT_TRUE(p.start(args(), 300s)) << "the server did not start; stderr:\n" << p.stderr_text();
  }

  json wait_finished(HttpClient& c, const std::string& id, std::chrono::seconds timeout) {
    const auto deadline = Clock::now() + timeout;
    json d;
    do {
      d = c.get("/v1/sessions/" + id).json_body();
      if (d.is_object() && (d["state"] == "finished" || d["state"] == "failed")) return d;
      std::this_thread::sleep_for(20ms);
    } while (Clock::now() < deadline);
    return d;
  }

  TempDir dir_;
};

struct Ack {
  json command;
  json answer;
};

TEST_F(RecoveryTest, AfterSigkillEveryAcknowledgedCommandIsBackAndSamplesEqualASoloRun) {
  constexpr int kManual = 2, kMax = 2;
  // The kill comes once this many commands were acknowledged, all sessions together, and the
  // sessions at pace "max" have gone this far (so that the replay has real work).
  constexpr long kKillAfter = 60, kMaxReached = 200;
  std::vector<json> docs;
  for (int i = 0; i < kManual; ++i) docs.push_back(manual_doc(i));
  for (int i = 0; i < kMax; ++i) docs.push_back(max_doc(i));
  const std::size_t n = docs.size();

  std::vector<std::string> ids(n);
  std::vector<std::vector<Ack>> acks(n);
  std::string finished_id, deleted_id;
  json finished_result;
  {
    ServerProcess server;
    start(server);
    HttpClient c(server.port());
    // One that ends before the kill, and one deleted before it: neither may change.
    const HttpResponse f =
        c.post("/v1/sessions", {{"name", "short"}, {"duration", 2.0}, {"pace", "max"}});
    ASSERT_EQ(f.status, 201) << f.describe();
    finished_id = f.json_body()["id"];
    const HttpResponse g = c.post("/v1/sessions", manual_doc(9));
    ASSERT_EQ(g.status, 201) << g.describe();
    deleted_id = g.json_body()["id"];
    ASSERT_EQ(c.del("/v1/sessions/" + deleted_id).status, 200);
    ASSERT_EQ(wait_finished(c, finished_id, 120s)["state"], "finished");
    finished_result = c.get("/v1/sessions/" + finished_id + "/result").json_body();

    for (std::size_t i = 0; i < n; ++i) {
      const HttpResponse r = c.post("/v1/sessions", docs[i]);
      ASSERT_EQ(r.status, 201) << r.describe();
      ids[i] = r.json_body()["id"];
    }
    std::atomic<long> acknowledged{0};
    std::atomic<bool> odd{false};
    std::vector<std::thread> clients;
    for (std::size_t i = 0; i < n; ++i)
      clients.emplace_back([&, i] {
        HttpClient client(server.port());
        const bool manual = docs[i]["pace"] == "manual";
        long last_attack = -1;
        for (long j = 0;; ++j) {
          const json cmd = nth_command(manual, j, last_attack);
          const HttpResponse r = client.post("/v1/sessions/" + ids[i] + "/commands", cmd, 60s);
          if (r.status == 0) return;  // the server is gone
          if (r.status != 200) {
            odd = true;
            std::cerr << "session " << i << ": " << cmd.dump() << ": " << r.describe() << "\n";
            return;
          }
          const json answer = r.json_body();
          if (cmd["cmd"] == "attack") last_attack = answer["id"];
          if (cmd["cmd"] == "stop_attack") last_attack = -1;
          acks[i].push_back({cmd, answer});
          ++acknowledged;
          // A breath between commands, so that the sessions also step between them (each
          // round of commands costs the stepper a disk sync).
          std::this_thread::sleep_for(10ms);
        }
      });
    auto far_enough = [&] {
      for (std::size_t i = kManual; i < n; ++i)
        if (c.get("/v1/sessions/" + ids[i]).json_body().value("k", 0L) < kMaxReached) return false;
      return true;
    };
    while ((acknowledged < kKillAfter || !far_enough()) && !odd) std::this_thread::sleep_for(5ms);
    // Mid-flight: every client has a command on its way.
    const auto status = server.signal_and_wait(SIGKILL, 10s);
    for (auto& t : clients) t.join();
    ASSERT_FALSE(odd) << "a command was refused before the kill";
    ASSERT_TRUE(status && WIFSIGNALED(*status) && WTERMSIG(*status) == SIGKILL);
  }

  ServerProcess server;
  const auto t0 = Clock::now();
  start(server);
  const double restart_s = std::chrono::duration<double>(Clock::now() - t0).count();
  HttpClient c(server.port());
  const std::string log_text = server.stderr_text();

  // Gone stays gone; finished stays finished, with its result.
  EXPECT_EQ(c.get("/v1/sessions/" + deleted_id).status, 404);
  const json fd = c.get("/v1/sessions/" + finished_id).json_body();
  EXPECT_EQ(fd.value("state", ""), "finished") << fd.dump();
  EXPECT_EQ(comparable(c.get("/v1/sessions/" + finished_id + "/result").json_body()),
            comparable(finished_result));

  long acknowledged = 0, recovered = 0, running = 0;
  std::string reached;
  std::vector<json> logs(n);
  for (std::size_t i = 0; i < n; ++i) {
    const json d = c.get("/v1/sessions/" + ids[i]).json_body();
    ASSERT_TRUE(d.is_object() && d.contains("state")) << d.dump();
    if (d["state"] == "running" || d["state"] == "paused") ++running;
    reached += (reached.empty() ? "" : ", ") + std::to_string(d.value("k", -1L));
    const HttpResponse r = c.get("/v1/sessions/" + ids[i] + "/commands");
    ASSERT_EQ(r.status, 200) << r.describe();
    logs[i] = r.json_body()["commands"];
    ASSERT_TRUE(logs[i].is_array());
    acknowledged += static_cast<long>(acks[i].size());
    recovered += static_cast<long>(logs[i].size());
    // Every acknowledged command, at its place, with the answer its client got. The log may
    // also hold commands committed whose answer the kill cut off.
    ASSERT_GE(logs[i].size(), acks[i].size()) << "session " << i;
    for (const Ack& a : acks[i]) {
      const std::size_t seq = a.answer["seq"];
      ASSERT_LT(seq, logs[i].size());
      EXPECT_EQ(logs[i][seq]["command"], a.command) << "session " << i << " seq " << seq;
      EXPECT_EQ(logs[i][seq]["answer"], a.answer) << "session " << i << " seq " << seq;
    }
  }
  EXPECT_GE(acknowledged, kKillAfter);
  EXPECT_GE(running, 1) << "no session was still running at the kill: the test proves little";

  // Let every session run to its end: the manual ones at pace "max" (pace changes no sample).
  for (std::size_t i = 0; i < kManual; ++i) {
    const HttpResponse r =
        c.post("/v1/sessions/" + ids[i] + "/commands", {{"cmd", "pace"}, {"pace", "max"}});
    ASSERT_TRUE(r.status == 200 || r.status == 409) << r.describe();
  }
  TempDir solo;
  for (std::size_t i = 0; i < n; ++i) {
    const json d = wait_finished(c, ids[i], 300s);
    ASSERT_EQ(d.value("state", ""), "finished") << d.dump();
    const json log = c.get("/v1/sessions/" + ids[i] + "/commands").json_body()["commands"];
    const CliRun cli = run_cli(as_solo_document(docs[i], log), solo, "solo" + std::to_string(i));
    ASSERT_EQ(cli.exit_code == 0 || cli.exit_code == 1, true) << "session " << i;
    const HttpResponse csv = c.get("/v1/sessions/" + ids[i] + "/samples?format=csv");
    ASSERT_EQ(csv.status, 200) << csv.describe();
    EXPECT_TRUE(csv.body == cli.samples_csv)
        << "session " << i << ": " << first_difference(cli.samples_csv, csv.body);
    EXPECT_EQ(comparable(c.get("/v1/sessions/" + ids[i] + "/result").json_body()),
              comparable(cli.result))
        << "session " << i;
  }

  std::smatch m;
  const bool found = std::regex_search(
      log_text, m,
      std::regex(R"(sessions recovered.* replay_ms=([0-9.]+).* replayed_steps=(\d+))"));
  EXPECT_TRUE(found) << log_text;
  std::cout << "recovery: " << n + 2 << " sessions (steps reached " << reached << "), "
            << acknowledged << " commands acknowledged, " << recovered
            << " recovered, restart took " << restart_s << " s"
            << (found ? ", " + m[2].str() + " steps replayed in " + m[1].str() + " ms" : "")
            << "\n";
}

// ---- An unusable database ---------------------------------------------------------------------

TEST_F(RecoveryTest, ADamagedDatabaseIsMovedAsideWithAnErrorAndTheServerStartsAfresh) {
  fs::create_directories(state());
  const std::string junk(8192, '\x17');
  write_file(state() + "/tubeguard.db", junk);
  ServerProcess server;
  start(server);
  const std::string err = server.stderr_text();
  EXPECT_NE(err.find("not an SQLite database"), std::string::npos) << err;
  EXPECT_NE(err.find("moved aside"), std::string::npos) << err;
  std::string aside;
  for (const auto& e : fs::directory_iterator(state()))
    if (e.path().filename().string().rfind("tubeguard.db.unusable-", 0) == 0) aside = e.path();
  ASSERT_FALSE(aside.empty()) << "no tubeguard.db.unusable-* in " << state();
  EXPECT_EQ(read_file(aside), junk);

  // The fresh database keeps sessions like any other.
  HttpClient c(server.port());
  const HttpResponse r = c.post("/v1/sessions", manual_doc(0));
  ASSERT_EQ(r.status, 201) << r.describe();
  server.stop();
  ServerProcess again;
  start(again);
  HttpClient c2(again.port());
  EXPECT_EQ(c2.get("/v1/sessions/" + r.json_body()["id"].get<std::string>()).status, 200);
  EXPECT_EQ(again.stderr_text().find("moved aside"), std::string::npos) << again.stderr_text();
}

TEST_F(RecoveryTest, AnotherProgramsDatabaseIsMovedAsideUntouched) {
  fs::create_directories(state());
  const std::string db = state() + "/tubeguard.db";
  sqlite3* h = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &h), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(h,
                         "PRAGMA application_id = 1234; CREATE TABLE t (x); "
                         "INSERT INTO t VALUES (42)",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(h);
  const std::string before = read_file(db);
  ServerProcess server;
  start(server);
  const std::string err = server.stderr_text();
  EXPECT_NE(err.find("not a tubeguard state database"), std::string::npos) << err;
  std::string aside;
  for (const auto& e : fs::directory_iterator(state()))
    if (e.path().filename().string().rfind("tubeguard.db.unusable-", 0) == 0) aside = e.path();
  ASSERT_FALSE(aside.empty());
  EXPECT_EQ(read_file(aside), before);
  HttpClient c(server.port());
  EXPECT_EQ(c.get("/v1/sessions").json_body()["sessions"].size(), 0u);
}

TEST_F(RecoveryTest, AStateFolderThatCannotBeUsedExitsWith2AndSaysWhy) {
  write_file(dir_.file("plain-file"), "x");
  std::string err;
  const auto st = run_binary(
      {"--listen", "127.0.0.1:0", "--state-dir", dir_.file("plain-file") + "/state"}, 20s, &err);
  ASSERT_TRUE(st && WIFEXITED(*st)) << err;
  EXPECT_EQ(WEXITSTATUS(*st), 2) << err;
  EXPECT_NE(err.find("cannot use the state folder"), std::string::npos) << err;
}

TEST_F(RecoveryTest, ASecondServerOnTheSameStateFolderExitsWith2) {
  ServerProcess first;
  start(first);
  std::string err;
  const auto st = run_binary(args(), 20s, &err);
  ASSERT_TRUE(st && WIFEXITED(*st)) << err;
  EXPECT_EQ(WEXITSTATUS(*st), 2) << err;
  EXPECT_NE(err.find("another tubeguard serve"), std::string::npos) << err;
  EXPECT_TRUE(first.running());
}

TEST_F(RecoveryTest, WithoutAStateDirNothingIsKeptAcrossARestart) {
  ServerProcess server;
  ASSERT_TRUE(server.start({"--listen", "127.0.0.1:0"})) << server.stderr_text();
  HttpClient c(server.port());
  const HttpResponse r = c.post("/v1/sessions", manual_doc(0));
  ASSERT_EQ(r.status, 201);
  server.signal_and_wait(SIGKILL, 10s);
  ServerProcess again;
  ASSERT_TRUE(again.start({"--listen", "127.0.0.1:0"})) << again.stderr_text();
  HttpClient c2(again.port());
  EXPECT_EQ(c2.get("/v1/sessions").json_body()["sessions"].size(), 0u);
}

}  // namespace
}  // namespace tubeguard::test
