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
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <random>
#include <regex>
#include <set>
#include <sstream>

#include "harness.hpp"
#include "sql.hpp"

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

// As fast as the stepper goes: long enough to be running when the server is killed (a second
// and more after it passed kMaxReached, thousands of steps on an idle machine).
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
          {"duration", 1000.0},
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
  std::string db() const { return state() + "/tubeguard.db"; }
  std::vector<std::string> args() const {
    return {"--listen", "127.0.0.1:0", "--state-dir", state()};
  }
  std::vector<std::string> json_args() const {
    std::vector<std::string> a = args();
    a.insert(a.end(), {"--log-format", "json"});
    return a;
  }
  void start(ServerProcess& p, const std::vector<std::string>& extra = {}) {
    std::vector<std::string> a = args();
    a.insert(a.end(), extra.begin(), extra.end());
    ASSERT_TRUE(p.start(a, 300s)) << "the server did not start; stderr:\n" << p.stderr_text();
  }
  // Running sessions are brought back after the server listens: until then each is
  // "recovering". Waits for the health check to count none.
  static void wait_recovered(HttpClient& c, std::chrono::seconds timeout = 300s) {
    const auto deadline = Clock::now() + timeout;
    while (c.get("/v1/health").json_body().value("recovering", -1L) != 0 && Clock::now() < deadline)
      std::this_thread::sleep_for(10ms);
    ASSERT_EQ(c.get("/v1/health").json_body().value("recovering", -1L), 0)
        << "sessions still recovering";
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
  // Checkpoints often enough that the sessions at pace "max" have several by the kill: each
  // comes back from its newest, and replays only the steps after it.
  const std::vector<std::string> every50 = {"--checkpoint-steps", "50"};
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
    start(server, every50);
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
    // Every stepper stores its sessions' progress once a second, with a checkpoint when 50
    // steps or more have passed since the last: on a quiet machine one of each is past
    // kMaxReached - 50 by now.
    std::this_thread::sleep_for(1200ms);
    // Mid-flight: every client has a command on its way.
    const auto status = server.signal_and_wait(SIGKILL, 10s);
    for (auto& t : clients) t.join();
    ASSERT_FALSE(odd) << "a command was refused before the kill";
    ASSERT_TRUE(status && WIFSIGNALED(*status) && WTERMSIG(*status) == SIGKILL);
  }

  ServerProcess server;
  const auto t0 = Clock::now();
  start(server, every50);
  HttpClient c(server.port());
  wait_recovered(c);
  const double restart_s = std::chrono::duration<double>(Clock::now() - t0).count();
  const std::string log_text = server.stderr_text();

  // Gone stays gone; finished stays finished, with its result.
  EXPECT_EQ(c.get("/v1/sessions/" + deleted_id).status, 404);
  const json fd = c.get("/v1/sessions/" + finished_id).json_body();
  EXPECT_EQ(fd.value("state", ""), "finished") << fd.dump();
  EXPECT_EQ(comparable(c.get("/v1/sessions/" + finished_id + "/result").json_body()),
            comparable(finished_result));

  long acknowledged = 0, recovered = 0, running = 0, progress = 0, max_running = 0;
  std::string reached;
  std::vector<json> logs(n);
  for (std::size_t i = 0; i < n; ++i) {
    const json d = c.get("/v1/sessions/" + ids[i]).json_body();
    ASSERT_TRUE(d.is_object() && d.contains("state")) << d.dump();
    if (d["state"] == "running" || d["state"] == "paused") ++running;
    reached += (reached.empty() ? "" : ", ") + std::to_string(d.value("k", -1L));
    const json rec = d.value("recovery", json::object());
    const json ck = rec.value("checkpoint_k", json());
    progress += rec.value("replayed_steps", 0L) + (ck.is_number() ? ck.get<long>() : 0L);
    if (i >= static_cast<std::size_t>(kManual) && d.contains("recovery")) {
      // Past kMaxReached steps, with a checkpoint stored at every progress write 50 steps or
      // more past the last: restored from the newest, and replayed from there (to the last
      // command, which may lie up to a second of steps past the progress stored).
      // Where the newest fell depends on when the last progress write came, which a loaded
      // machine delays: only that one was taken after the start is asserted.
      ++max_running;
      ASSERT_TRUE(ck.is_number()) << d.dump();
      EXPECT_GT(ck.get<long>(), 0) << d.dump();
      EXPECT_GE(rec.value("replayed_steps", -1L), 0) << d.dump();
    }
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
      std::regex(
          R"(sessions recovered.* from_checkpoints=(\d+).* replay_ms=([0-9.]+).* replayed_steps=(\d+))"));
  ASSERT_TRUE(found) << log_text;
  // The steps run at the restart are those after the checkpoints, fewer than the steps reached.
  EXPECT_GE(max_running, 1) << "no session at pace max was still running at the kill";
  EXPECT_GE(std::stol(m[1].str()), max_running) << log_text;
  EXPECT_LT(std::stol(m[3].str()), progress) << log_text;
  std::cout << "recovery: " << n + 2 << " sessions (steps reached " << reached << "), "
            << acknowledged << " commands acknowledged, " << recovered
            << " recovered, restart took " << restart_s << " s"
            << ", " << m[1].str() << " from a checkpoint, " << m[3].str() << " of " << progress
            << " steps replayed in " << m[2].str() << " ms"
            << "\n";
}

// ---- Damaged rows ---------------------------------------------------------------------------

// The lines of a server's --log-format json log.
std::vector<json> log_lines(const std::string& text) {
  std::vector<json> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    json j = json::parse(line, nullptr, false);
    if (j.is_object()) out.push_back(std::move(j));
  }
  return out;
}

// The error lines that name `session`.
std::vector<json> errors_of(const std::vector<json>& lines, const std::string& session) {
  std::vector<json> out;
  for (const json& l : lines)
    if (l.value("level", "") == "error" && l.value("session", "") == session) out.push_back(l);
  return out;
}

// What a client sees of a session that must survive a restart unchanged.
struct Seen {
  json description, commands;
  std::string csv;
};

Seen seen(HttpClient& c, const std::string& id) {
  json d = c.get("/v1/sessions/" + id).json_body();
  if (d.is_object()) d.erase("recovery");
  return {d, c.get("/v1/sessions/" + id + "/commands").json_body(),
          c.get("/v1/sessions/" + id + "/samples?format=csv").body};
}

// Three manual sessions, each stepped 20 steps, set, and stepped 5 more (k = 25, 3 commands).
const json kThreeCommands[] = {{{"cmd", "step"}, {"n", 20}},
                               {{"cmd", "set"}, {"params", {{"detector.threshold", 0.2}}}},
                               {{"cmd", "step"}, {"n", 5}}};

TEST_F(RecoveryTest, StoredProgressOrCommandsOutOfBoundsFailOnlyTheirSessionWithTheReason) {
  json open = manual_doc(1);
  open.erase("duration");  // open-ended: bounded by the most steps a document may ask for
  const std::vector<std::pair<std::string, json>> docs = {
      {"far", open}, {"negative", manual_doc(2)}, {"late", open}, {"intact", manual_doc(3)}};
  std::map<std::string, std::string> id;
  Seen intact;
  {
    ServerProcess server;
    start(server);
    HttpClient c(server.port());
    for (const auto& [role, doc] : docs) {
      const HttpResponse r = c.post("/v1/sessions", doc);
      ASSERT_EQ(r.status, 201) << r.describe();
      id[role] = r.json_body()["id"];
      for (const json& cmd : kThreeCommands) {
        const HttpResponse a = c.post("/v1/sessions/" + id[role] + "/commands", cmd);
        ASSERT_EQ(a.status, 200) << a.describe();
      }
    }
    intact = seen(c, id["intact"]);
    ASSERT_EQ(intact.description.value("k", 0L), 25);
    server.stop();
  }
  run_sql(db(), "UPDATE sessions SET progress = 100000000 WHERE id = '" + id["far"] +
                    "'; UPDATE sessions SET progress = -5 WHERE id = '" + id["negative"] +
                    "'; INSERT INTO commands (session, seq, k, command) VALUES ('" + id["late"] +
                    "', 3, 20000000, '{\"cmd\":\"ack_alarm\"}')");

  ServerProcess server;
  // The guard is only against a hang: what is left to replay is a hundred steps.
  ASSERT_TRUE(server.start(json_args(), 120s)) << "not listening; stderr:\n"
                                               << server.stderr_text().substr(0, 4000);
  HttpClient c(server.port());
  EXPECT_EQ(c.get("/v1/health").status, 200);
  wait_recovered(c);
  const std::vector<json> lines = log_lines(server.stderr_text());

  // role: the number its failure names, and the step it is replayed to: the commands that fit
  // and, when none is missing, the steps of the last (a step command's 5).
  const std::map<std::string, std::pair<std::string, long>> named = {
      {"far", {"100000000", 25}}, {"negative", {"-5", 25}}, {"late", {"20000000", 20}}};
  for (const auto& [role, expected] : named) {
    const auto& [number, k] = expected;
    const json d = c.get("/v1/sessions/" + id[role]).json_body();
    EXPECT_EQ(d.value("state", ""), "failed") << role << ": " << d.dump();
    EXPECT_NE(d.value("failure", "").find(number), std::string::npos) << role << ": " << d.dump();
    EXPECT_EQ(d.value("k", -1L), k) << role;
    ASSERT_TRUE(d.contains("recovery")) << role << ": " << d.dump();
    const json& lost = d["recovery"]["lost"];
    ASSERT_EQ(lost.size(), 1u) << role << ": " << d.dump();
    EXPECT_NE(lost[0].value("reason", "").find(number), std::string::npos) << lost.dump();
    EXPECT_EQ(d["recovery"].value("commands_replayed", -1L), 3) << role;
    EXPECT_EQ(d["recovery"].value("replayed_steps", -1L), k) << role;
    EXPECT_EQ(errors_of(lines, id[role]).size(), 1u) << role << ":\n" << server.stderr_text();
  }
  const json far = c.get("/v1/sessions/" + id["far"]).json_body();
  EXPECT_EQ(far["recovery"]["lost"][0].value("what", ""), "progress");
  EXPECT_EQ(far["recovery"]["lost"][0].value("k", 0L), 100000000);
  EXPECT_NE(far.value("failure", "").find("10000000 steps an open-ended session may reach"),
            std::string::npos)
      << far.dump();
  const json late = c.get("/v1/sessions/" + id["late"]).json_body();
  EXPECT_EQ(late["recovery"]["lost"][0].value("what", ""), "commands");
  EXPECT_EQ(late["recovery"]["lost"][0]["seq"], json::array({3}));
  EXPECT_EQ(c.get("/v1/sessions/" + id["late"] + "/commands").json_body()["commands"].size(), 3u);

  // The sound session comes back as it was, byte for byte, and says how: from the checkpoint
  // the clean stop stored, with nothing to replay (the others' do not fit their sound rows).
  const Seen after = seen(c, id["intact"]);
  EXPECT_EQ(after.description, intact.description);
  EXPECT_EQ(after.commands, intact.commands);
  EXPECT_TRUE(after.csv == intact.csv) << first_difference(intact.csv, after.csv);
  const json r = c.get("/v1/sessions/" + id["intact"]).json_body().value("recovery", json());
  EXPECT_EQ(r, json({{"replayed_steps", 0},
                     {"commands_replayed", 0},
                     {"checkpoint_k", 25},
                     {"lost", json::array()}}));
  EXPECT_TRUE(errors_of(lines, id["intact"]).empty()) << server.stderr_text();

  // Failed stays failed, with its reason, after another restart.
  server.stop();
  ServerProcess again;
  ASSERT_TRUE(again.start(json_args(), 120s)) << again.stderr_text();
  HttpClient c2(again.port());
  wait_recovered(c2);
  const json far2 = c2.get("/v1/sessions/" + id["far"]).json_body();
  EXPECT_EQ(far2.value("state", ""), "failed");
  EXPECT_EQ(far2.value("failure", ""), far.value("failure", ""));
  EXPECT_EQ(far2.value("recovery", json()), far.value("recovery", json()));
  EXPECT_TRUE(seen(c2, id["intact"]).csv == intact.csv);
}

// ---- Checkpoints and the retained window ----------------------------------------------------

// The lines of `csv` (header first) of the steps k in [from, to) (its first field is t = k dt).
std::string csv_steps(const std::string& csv, long from, long to, double dt = 0.1) {
  std::istringstream in(csv);
  std::string line, out;
  std::getline(in, line);
  out = line + "\n";
  while (std::getline(in, line)) {
    const long k = std::lround(std::stod(line.substr(0, line.find(','))) / dt);
    if (k >= from && k < to) out += line + "\n";
  }
  return out;
}

TEST_F(RecoveryTest, ADamagedCheckpointGivesWayToTheOneBeforeAndTheRetainedWindowComesBack) {
  // A window of 150 samples, a checkpoint every 40 steps: at k = 300 the newest is at 300 and
  // the one before at 200 (on a quiet machine), whose window [50, 200) is kept in blocks.
  const std::vector<std::string> extra = {"--checkpoint-steps", "40",  "--max-samples", "150",
                                          "--log-format",       "json"};
  const json doc = manual_doc(5);
  json long_doc = manual_doc(6);
  long_doc.erase("duration");
  std::string windowed, slow;
  {
    ServerProcess server;
    start(server, extra);
    HttpClient c(server.port());
    for (auto [id, d] : {std::pair{&windowed, doc}, std::pair{&slow, long_doc}}) {
      const HttpResponse r = c.post("/v1/sessions", d);
      ASSERT_EQ(r.status, 201) << r.describe();
      *id = r.json_body()["id"];
    }
    auto command = [&](const std::string& id, const json& cmd) {
      const HttpResponse r = c.post("/v1/sessions/" + id + "/commands", cmd, 120s);
      ASSERT_EQ(r.status, 200) << r.describe();
    };
    // Each second the progress is stored, and with it a checkpoint if 40 steps have passed.
    for (int i = 0; i < 3; ++i) {
      if (i == 2) command(windowed, {{"cmd", "set"}, {"params", {{"detector.threshold", 0.3}}}});
      command(windowed, {{"cmd", "step"}, {"n", 100}});
      command(slow, {{"cmd", "step"}, {"n", 1000}});
      command(slow, {{"cmd", "step"}, {"n", 1000}});
      std::this_thread::sleep_for(1300ms);
    }
    const auto status = server.signal_and_wait(SIGKILL, 10s);
    ASSERT_TRUE(status && WIFSIGNALED(*status));
  }
  // Where the checkpoints fell is read back: on a loaded machine 100 steps take more than a
  // second, and a store in the middle of a command takes one there (at 255, say).
  const std::string of_windowed = " WHERE session = '" + windowed + "'";
  const auto checkpoints =
      sql_rows(db(), "SELECT k, commands FROM checkpoints" + of_windowed + " ORDER BY k DESC");
  ASSERT_GE(checkpoints.size(), 2u);
  const long newest_k = checkpoints[0][0], before_k = checkpoints[1][0];
  const long commands_after =
      sql_int(db(), "SELECT count(*) FROM commands" + of_windowed) - checkpoints[1][1];
  // The windowed session's newest checkpoint damaged; the slow one has none left, so that it
  // replays its 6000 steps from the start (a few seconds): "recovering" meanwhile.
  run_sql(db(), "UPDATE checkpoints SET data = zeroblob(64)" + of_windowed +
                    " AND k = " + std::to_string(newest_k) +
                    "; DELETE FROM checkpoints WHERE session = '" + slow + "'");

  ServerProcess server;
  start(server, extra);
  HttpClient c(server.port());
  const json d = c.get("/v1/sessions/" + slow).json_body();
  EXPECT_EQ(d.value("state", ""), "recovering") << d.dump();
  EXPECT_EQ(d.value("k", -1L), 6000) << d.dump();
  const HttpResponse samples = c.get("/v1/sessions/" + slow + "/samples");
  EXPECT_EQ(samples.status, 503) << samples.describe();
  EXPECT_EQ(samples.header("retry-after"), "1");
  EXPECT_EQ(samples.json_body()["error"].value("code", ""), "recovering");
  EXPECT_EQ(c.post("/v1/sessions/" + slow + "/commands", {{"cmd", "ack_alarm"}}).status, 503);
  EXPECT_EQ(c.del("/v1/sessions/" + slow).status, 503);
  EXPECT_GE(c.get("/v1/health").json_body().value("recovering", 0L), 1);
  wait_recovered(c);
  const std::vector<json> lines = log_lines(server.stderr_text());

  const json s = c.get("/v1/sessions/" + slow).json_body();
  EXPECT_EQ(s.value("state", ""), "running") << s.dump();
  EXPECT_EQ(s.value("k", -1L), 6000);
  EXPECT_EQ(s["recovery"].value("replayed_steps", -1L), 6000) << s.dump();
  EXPECT_TRUE(s["recovery"]["checkpoint_k"].is_null()) << s.dump();

  // The damaged one is named in a warning, and the one before it used.
  bool warned = false;
  for (const json& l : lines)
    warned = warned || (l.value("level", "") == "warning" && l.value("session", "") == windowed &&
                        l.value("k", 0L) == newest_k);
  EXPECT_TRUE(warned) << server.stderr_text();
  const json w = c.get("/v1/sessions/" + windowed).json_body();
  EXPECT_EQ(w.value("k", -1L), 300) << w.dump();
  EXPECT_EQ(w["recovery"].value("checkpoint_k", -1L), before_k) << w.dump();
  EXPECT_EQ(w["recovery"].value("replayed_steps", -1L), 300 - before_k) << w.dump();
  EXPECT_EQ(w["recovery"].value("commands_replayed", -1L), commands_after) << w.dump();
  EXPECT_EQ(w["samples"], json({{"retained", 150}, {"dropped", 150}})) << w.dump();

  // Its window, [150, 300): the first 50 samples as kept at the checkpoint, the rest replayed;
  // byte for byte those of tubeguard run.
  const json log = c.get("/v1/sessions/" + windowed + "/commands").json_body()["commands"];
  json solo_doc = as_solo_document(doc, log);
  solo_doc["duration"] = 30.0;
  TempDir solo;
  const CliRun cli = run_cli(solo_doc, solo, "windowed");
  ASSERT_TRUE(cli.exit_code == 0 || cli.exit_code == 1);
  const std::string csv = c.get("/v1/sessions/" + windowed + "/samples?format=csv").body;
  const std::string expected = csv_steps(cli.samples_csv, 150, 300);
  EXPECT_TRUE(csv == expected) << first_difference(expected, csv);
}

// ---- A damaged WAL ----------------------------------------------------------------------------

std::uint32_t be32(const std::string& b, std::size_t at) {
  const auto* u = reinterpret_cast<const unsigned char*>(b.data() + at);
  return (std::uint32_t{u[0]} << 24) | (std::uint32_t{u[1]} << 16) | (std::uint32_t{u[2]} << 8) |
         u[3];
}

// Random bytes over the middle of the page of the first WAL frame that starts at or after byte
// `from`, as a bad disk or a stray write would leave them; the frame's index (from 0).
long damage_wal_frame_after(const std::string& wal, std::uintmax_t from) {
  std::string bytes = read_file(wal);
  const std::size_t page = be32(bytes, 8), frame = 24 + page;
  const std::size_t index = (static_cast<std::size_t>(from) - 32 + frame - 1) / frame;
  const std::size_t at = 32 + index * frame + 24 + page / 2;
  std::mt19937 rng(7);
  for (std::size_t i = 0; i < 64; ++i) bytes[at + i] = static_cast<char>(rng());
  std::ofstream(wal, std::ios::binary | std::ios::trunc) << bytes;
  return static_cast<long>(index);
}

TEST_F(RecoveryTest, CommitsLostToADamagedWalAreNamedPerSessionInTheLogAndTheSession) {
  const std::string wal = db() + "-wal";
  std::string a, b, late;
  long damaged = 0;
  {
    ServerProcess server;
    start(server);
    HttpClient c(server.port());
    auto command = [&](const std::string& id, const json& cmd) {
      const HttpResponse r = c.post("/v1/sessions/" + id + "/commands", cmd);
      ASSERT_EQ(r.status, 200) << r.describe();
    };
    for (std::string* id : {&a, &b}) {
      const HttpResponse r = c.post("/v1/sessions", manual_doc(id == &a ? 0 : 1));
      ASSERT_EQ(r.status, 201) << r.describe();
      *id = r.json_body()["id"];
      command(*id, {{"cmd", "step"}, {"n", 3}});
      command(*id, {{"cmd", "set"}, {"params", {{"detector.threshold", 0.3}}}});
    }
    std::this_thread::sleep_for(1500ms);  // the steps reached stored too
    // Everything committed from here on lies after the frame damaged below.
    const std::uintmax_t mark = fs::file_size(wal);
    const HttpResponse r = c.post("/v1/sessions", manual_doc(2));
    ASSERT_EQ(r.status, 201) << r.describe();
    late = r.json_body()["id"];
    command(a, {{"cmd", "set"}, {"params", {{"detector.threshold", 0.4}}}});  // seq 2
    command(a, {{"cmd", "step"}, {"n", 2}});                                  // seq 3
    command(b, {{"cmd", "ack_alarm"}});                                       // seq 2
    command(late, {{"cmd", "step"}, {"n", 4}});                               // seq 0
    // One more session: its creation rewrites the sessions' page after the damaged frame, so
    // that `late`'s row is there whatever the progress writes did.
    const HttpResponse last = c.post("/v1/sessions", manual_doc(3));
    ASSERT_EQ(last.status, 201) << last.describe();
    std::this_thread::sleep_for(1500ms);  // and the steps reached
    const auto status = server.signal_and_wait(SIGKILL, 10s);
    ASSERT_TRUE(status && WIFSIGNALED(*status));
    damaged = damage_wal_frame_after(wal, mark);
    ASSERT_GT(fs::file_size(wal),
              32 + static_cast<std::uintmax_t>(damaged + 2) * (24 + be32(read_file(wal), 8)))
        << "the damaged frame is the last: nothing after it to lose";
  }

  ServerProcess server;
  ASSERT_TRUE(server.start(json_args(), 120s)) << server.stderr_text();
  HttpClient c(server.port());
  EXPECT_EQ(c.get("/v1/health").status, 200);
  wait_recovered(c);
  const std::vector<json> lines = log_lines(server.stderr_text());
  bool said = false;
  for (const json& l : lines)
    if (l.value("level", "") == "error" && l.value("msg", "").find("WAL") != std::string::npos) {
      said = true;
      EXPECT_EQ(l.value("first_bad_frame", 0L), damaged + 1) << l.dump();
      EXPECT_GE(l.value("lost_commits", 0L), 1) << l.dump();
    }
  EXPECT_TRUE(said) << "no error line about the WAL:\n" << server.stderr_text();

  // Each session says which of its commands were lost, and fails: it no longer matches what its
  // clients were answered.
  const std::map<std::string, json> lost_seqs = {{a, {2, 3}}, {b, {2}}};
  for (const auto& [id, seqs] : lost_seqs) {
    const json d = c.get("/v1/sessions/" + id).json_body();
    EXPECT_EQ(d.value("state", ""), "failed") << d.dump();
    EXPECT_NE(d.value("failure", "").find("lost"), std::string::npos) << d.dump();
    bool found = false;
    for (const json& l : d.value("recovery", json::object()).value("lost", json::array()))
      found = found || (l.value("what", "") == "commands" && l["seq"] == seqs);
    EXPECT_TRUE(found) << "no lost commands " << seqs.dump() << " in " << d.dump();
    EXPECT_EQ(c.get("/v1/sessions/" + id + "/commands").json_body()["commands"].size(), 2u);
    EXPECT_FALSE(errors_of(lines, id).empty()) << id << ":\n" << server.stderr_text();
  }
  // The session created after the damage is listed again, failed, with what was lost.
  const json d = c.get("/v1/sessions/" + late).json_body();
  EXPECT_EQ(d.value("state", ""), "failed") << d.dump();
  EXPECT_EQ(d.value("name", ""), "manual-2") << d.dump();
  std::set<std::string> what;
  for (const json& l : d.value("recovery", json::object()).value("lost", json::array()))
    what.insert(l.value("what", ""));
  EXPECT_TRUE(what.count("session")) << d.dump();
  EXPECT_TRUE(what.count("commands")) << d.dump();
  EXPECT_FALSE(errors_of(lines, late).empty()) << server.stderr_text();
  EXPECT_EQ(c.get("/v1/sessions").json_body()["sessions"].size(), 4u);
}

// ---- Retries ----------------------------------------------------------------------------------

HttpResponse post_keyed(HttpClient& c, const std::string& target, const json& body,
                        const std::string& key,
                        std::chrono::milliseconds timeout = std::chrono::seconds(30)) {
  return c.request("POST", target, body.dump(), "application/json", {{"Idempotency-Key", key}},
                   timeout);
}

TEST_F(RecoveryTest, ACommandRetriedWithItsIdempotencyKeyAfterAKillIsAppliedOnce) {
  json doc = manual_doc(4);
  doc.erase("duration");  // open-ended: the 1000 steps all run
  const json step = {{"cmd", "step"}, {"n", 1000}};
  const json set = {{"cmd", "set"}, {"params", {{"detector.threshold", 0.25}}}};
  std::string commands;
  HttpResponse first_set;
  {
    ServerProcess server;
    start(server);
    HttpClient c(server.port());
    const HttpResponse r = c.post("/v1/sessions", doc);
    ASSERT_EQ(r.status, 201) << r.describe();
    const std::string id = r.json_body()["id"];
    commands = "/v1/sessions/" + id + "/commands";
    first_set = post_keyed(c, commands, set, "set-1");
    ASSERT_EQ(first_set.status, 200) << first_set.describe();
    // The step's client waits on a connection of its own; the kill comes while its steps run
    // (stored, not yet answered).
    int step_status = -1;
    std::thread waiting([&] {
      HttpClient w(server.port());
      step_status = post_keyed(w, commands, step, "step-1", 120s).status;
    });
    const auto deadline = Clock::now() + 60s;
    while (c.get("/v1/sessions/" + id).json_body().value("k", 0L) < 10 && Clock::now() < deadline)
      std::this_thread::sleep_for(5ms);
    const auto status = server.signal_and_wait(SIGKILL, 10s);
    waiting.join();
    ASSERT_TRUE(status && WIFSIGNALED(*status));
    ASSERT_EQ(step_status, 0) << "the step was answered before the kill: the test proves little";
  }

  ServerProcess server;
  start(server);
  HttpClient c(server.port());
  wait_recovered(c);
  const std::string session = commands.substr(0, commands.size() - std::string("/commands").size());
  // The retry gets the step's answer, and the session stays where the one step took it.
  const HttpResponse again = post_keyed(c, commands, step, "step-1");
  ASSERT_EQ(again.status, 200) << again.describe();
  const json a = again.json_body();
  EXPECT_EQ(a.value("seq", -1L), 1) << a.dump();
  EXPECT_EQ(a.value("k", -1L), 0) << a.dump();
  EXPECT_EQ(a.value("k_end", -1L), 1000) << a.dump();
  EXPECT_EQ(a.value("steps", -1L), 1000) << a.dump();
  EXPECT_EQ(c.get(session).json_body().value("k", -1L), 1000);
  // So does any command: the same status and body as its first answer, before the restart.
  const HttpResponse set_again = post_keyed(c, commands, set, "set-1");
  EXPECT_EQ(set_again.status, first_set.status);
  EXPECT_EQ(set_again.body, first_set.body);
  EXPECT_EQ(c.get(commands).json_body()["commands"].size(), 2u);
  // A key is one command's: another command with it is refused, and applies nothing.
  const HttpResponse other = post_keyed(c, commands, {{"cmd", "ack_alarm"}}, "set-1");
  EXPECT_EQ(other.status, 422) << other.describe();
  // A new key is a new command, and its repeat is answered without applying it again.
  const HttpResponse fresh = post_keyed(c, commands, set, "set-2");
  ASSERT_EQ(fresh.status, 200) << fresh.describe();
  EXPECT_EQ(fresh.json_body().value("seq", -1L), 2);
  EXPECT_EQ(post_keyed(c, commands, set, "set-2").body, fresh.body);
  EXPECT_EQ(c.get(commands).json_body()["commands"].size(), 3u);
  EXPECT_EQ(post_keyed(c, commands, set, std::string(256, 'k')).status, 400);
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
