// `tubeguard serve` as an operated service: its event log on standard error (text and JSON),
// the configuration file, and readiness notification to systemd.
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <cstring>
#include <sstream>

#include "harness.hpp"

namespace tubeguard::test {
namespace {

using namespace std::chrono_literals;

// A live session at the setpoint, stepped only on command.
const json kManual = {{"name", "ops"}, {"plant", {{"x0", {0.8, 0.8}}}}, {"pace", "manual"}};
const json kAttack = {{"cmd", "attack"},
                      {"channel", "sensor"},
                      {"index", 0},
                      {"profile", {{"type", "bias"}, {"value", -0.3}}}};

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

// ISO-8601 UTC with milliseconds: 2024-05-01T12:00:00.123Z.
bool is_timestamp(const std::string& s) {
  const std::string shape = "dddd-dd-ddTdd:dd:dd.dddZ";
  if (s.size() != shape.size()) return false;
  for (std::size_t i = 0; i < s.size(); ++i)
    if (shape[i] == 'd' ? !std::isdigit(static_cast<unsigned char>(s[i])) : s[i] != shape[i])
      return false;
  return true;
}

// Creates a session, attacks it, steps it into an alarm, deletes it; returns its id.
std::string exercise(HttpClient& client) {
  const HttpResponse created = client.post("/v1/sessions", kManual);
  EXPECT_EQ(created.status, 201) << created.describe();
  const std::string id = created.json_body().value("id", "");
  const std::string commands = "/v1/sessions/" + id + "/commands";
  EXPECT_EQ(client.post(commands, kAttack).status, 200);
  const HttpResponse stepped = client.post(commands, {{"cmd", "step"}, {"n", 20}});
  EXPECT_EQ(stepped.status, 200) << stepped.describe();
  EXPECT_EQ(client.post_text("/v1/sessions", "{oops").status, 400);
  EXPECT_EQ(client.del("/v1/sessions/" + id).status, 200);
  return id;
}

int exit_code_after_sigterm(ServerProcess& server) {
  const auto st = server.signal_and_wait(SIGTERM, 60s);
  if (!st || !WIFEXITED(*st)) return -1;
  return WEXITSTATUS(*st);
}

TEST(ServeLog, JsonFormatIsOneObjectPerLineWithTsLevelMsgAndSession) {
  ServerProcess server;
  ASSERT_TRUE(server.start({"--listen", "127.0.0.1:0", "--log-format", "json"}))
      << server.stderr_text();
  HttpClient client(server.port());
  const std::string id = exercise(client);
  ASSERT_EQ(exit_code_after_sigterm(server), 0) << server.stderr_text();

  std::map<std::string, json> by_msg;
  for (const std::string& line : lines_of(server.stderr_text())) {
    const json j = json::parse(line, nullptr, false);
    ASSERT_TRUE(j.is_object()) << "not a JSON object: " << line;
    EXPECT_TRUE(j.contains("ts") && j["ts"].is_string() && is_timestamp(j["ts"])) << line;
    EXPECT_TRUE(j.contains("level") && j["level"].is_string()) << line;
    ASSERT_TRUE(j.contains("msg") && j["msg"].is_string()) << line;
    by_msg.emplace(j["msg"].get<std::string>(), j);
  }
  const std::string listening = "listening on http://127.0.0.1:" + std::to_string(server.port());
  ASSERT_TRUE(by_msg.count(listening)) << server.stderr_text();
  EXPECT_EQ(by_msg[listening]["level"], "info");
  for (const char* msg : {"session created", "attack started", "alarm raised", "session deleted"}) {
    ASSERT_TRUE(by_msg.count(msg)) << "no '" << msg << "' line in:\n" << server.stderr_text();
    EXPECT_EQ(by_msg[msg].value("session", ""), id) << by_msg[msg].dump();
  }
  EXPECT_EQ(by_msg["alarm raised"]["level"], "warning");
  EXPECT_EQ(by_msg["attack started"].value("channel", ""), "sensor");
  EXPECT_EQ(by_msg["shutting down"].value("signal", ""), "SIGTERM");
  EXPECT_TRUE(by_msg.count("stopped"));
  EXPECT_FALSE(by_msg.count("request rejected")) << "a client's 400 is a debug event";
}

TEST(ServeLog, TextFormatIsLevelMessageThenSession) {
  ServerProcess server;
  ASSERT_TRUE(server.start({"--listen", "127.0.0.1:0", "--log-level", "debug"}))
      << server.stderr_text();
  HttpClient client(server.port());
  const std::string id = exercise(client);
  ASSERT_EQ(exit_code_after_sigterm(server), 0) << server.stderr_text();
  const std::string err = server.stderr_text();
  for (const std::string& want : std::vector<std::string>{
           "info: session created session=" + id + " name=ops pace=manual",
           "info: attack started session=" + id + " ", "warning: alarm raised session=" + id + " ",
           "info: session deleted session=" + id + "\n", "debug: request rejected ",
           "info: shutting down signal=SIGTERM\n", "info: stopped\n"})
    EXPECT_NE(err.find(want), std::string::npos) << "no '" << want << "' in:\n" << err;
  for (const std::string& line : lines_of(err))
    EXPECT_TRUE(line.rfind("debug: ", 0) == 0 || line.rfind("info: ", 0) == 0 ||
                line.rfind("warning: ", 0) == 0 || line.rfind("error: ", 0) == 0)
        << "a line without its level: " << line;
}

TEST(ServeLog, LevelWarningLeavesOutInfo) {
  // No "listening on" line, so no port to talk to: the server is only seen to keep running.
  std::string err;
  const auto st = run_binary({"--listen", "127.0.0.1:0", "--log-level", "warning"}, 1s, &err);
  EXPECT_FALSE(st) << "expected it to keep serving; stderr:\n" << err;
  EXPECT_EQ(err.find("info:"), std::string::npos) << err;
}

// ---- The configuration file -------------------------------------------------------------------

TEST(ServeConfigFile, ValuesApplyAndTheCommandLineWins) {
  TempDir dir;
  write_file(dir.file("c.conf"),
             "# the file says json and port 1; the command line says text and port 0\n"
             "listen = 127.0.0.1:1\n"
             "log-format = json\n"
             "max-sessions = 1\n");
  ServerProcess server;
  ASSERT_TRUE(server.start(
      {"--listen", "127.0.0.1:0", "--config", dir.file("c.conf"), "--log-format", "text"}))
      << server.stderr_text();
  EXPECT_EQ(server.stderr_text().rfind("info: listening on", 0), 0u) << server.stderr_text();
  HttpClient client(server.port());
  EXPECT_EQ(client.post("/v1/sessions", kManual).status, 201);
  const HttpResponse second = client.post("/v1/sessions", kManual);
  EXPECT_EQ(second.status, 429) << "max-sessions = 1 from the file; " << second.describe();
}

TEST(ServeConfigFile, ErrorsExitWith2NamingFileLineAndKey) {
  TempDir dir;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"listen = 127.0.0.1:0\nmax-sesions = 3\n", ":2: max-sesions: unknown key"},
      {"threads = lots\n", ":1: threads: must be a number from 1 to 64"},
  };
  for (const auto& [text, message] : cases) {
    write_file(dir.file("c.conf"), text);
    std::string err;
    const auto st = run_binary({"--config", dir.file("c.conf")}, 10s, &err);
    ASSERT_TRUE(st) << "expected an exit; stderr:\n" << err;
    EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 2) << "wait status " << *st << ": " << err;
    EXPECT_NE(err.find(dir.file("c.conf") + message), std::string::npos) << err;
  }
  std::string err;
  const auto st = run_binary({"--config", dir.file("missing.conf")}, 10s, &err);
  ASSERT_TRUE(st);
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 2) << err;
  EXPECT_NE(err.find("cannot read " + dir.file("missing.conf")), std::string::npos) << err;
}

// ---- systemd readiness ------------------------------------------------------------------------

// The unit is Type=notify: READY=1 once listening, STOPPING=1 on SIGTERM, to $NOTIFY_SOCKET.
TEST(ServeNotify, TellsSystemdWhenReadyAndWhenStopping) {
  TempDir dir;
  const std::string path = dir.file("notify");
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(fd, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  ASSERT_LT(path.size(), sizeof addr.sun_path);
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0) << strerror(errno);
  auto receive = [fd]() -> std::string {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 10'000) != 1) return "(nothing within 10 s)";
    char buf[512];
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : "(recv failed)";
  };

  ServerProcess server;
  ::setenv("NOTIFY_SOCKET", path.c_str(), 1);  // inherited by the child only: one test a process
  const bool started = server.start({"--listen", "127.0.0.1:0"});
  ::unsetenv("NOTIFY_SOCKET");
  ASSERT_TRUE(started) << server.stderr_text();
  const std::string ready = receive();
  EXPECT_EQ(ready.rfind("READY=1\n", 0), 0u) << ready;
  EXPECT_NE(ready.find("STATUS=listening on http://127.0.0.1:" + std::to_string(server.port())),
            std::string::npos)
      << ready;
  ::kill(server.pid(), SIGTERM);
  EXPECT_EQ(receive(), "STOPPING=1");
  EXPECT_EQ(exit_code_after_sigterm(server), 0) << server.stderr_text();
  ::close(fd);
}

}  // namespace
}  // namespace tubeguard::test
