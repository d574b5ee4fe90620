// The server's Modbus/TCP client: the register conversions, the link against a simulated PLC
// (tests/server/modbus_tanks_server.cpp, a child process on a free loopback port), and the
// driver's loop through a proportional controller, across a killed and restarted server. The
// simulated plant steps once per input written, so every count here is exact whatever the load;
// waits are bounded polls of a condition, never a duration asserted.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "api/models.hpp"
#include "engine/model.hpp"
#include "engine/plant.hpp"
#include "server/modbus_driver.hpp"
#include "server/modbus_link.hpp"

namespace {

using tubeguard::api::ModbusConfig;
using tubeguard::api::ModbusRegister;
using tubeguard::server::ExchangeDone;
using tubeguard::server::ExternalExchange;
using tubeguard::server::modbus_blocks;
using tubeguard::server::modbus_decode;
using tubeguard::server::modbus_encode;
using tubeguard::server::modbus_exchange;
using tubeguard::server::ModbusAnswer;
using tubeguard::server::ModbusDone;
using tubeguard::server::ModbusDriver;
using tubeguard::server::ModbusError;
using tubeguard::server::ModbusLink;
using Type = ModbusRegister::Type;

ModbusRegister reg(Type t, double scale = 1.0, double offset = 0.0, bool high = true,
                   int address = 0) {
  return {address, t, scale, offset, high};
}

// ---- Conversions ----------------------------------------------------------------------------

TEST(ModbusConversion, Uint16RoundsScalesAndClamps) {
  const ModbusRegister r = reg(Type::uint16, 1e-3, 0.5);
  std::uint16_t w = 0;
  ASSERT_TRUE(modbus_encode(r, 0.5 + 1.2344, &w));
  EXPECT_EQ(w, 1234);
  ASSERT_TRUE(modbus_encode(r, 0.5 + 1.2346, &w));
  EXPECT_EQ(w, 1235);
  EXPECT_DOUBLE_EQ(modbus_decode(r, &w), 1.235 + 0.5);
  ASSERT_TRUE(modbus_encode(r, -10.0, &w));
  EXPECT_EQ(w, 0) << "below the range: clamped to 0";
  ASSERT_TRUE(modbus_encode(r, 1e9, &w));
  EXPECT_EQ(w, 65535);
  w = 65535;
  EXPECT_DOUBLE_EQ(modbus_decode(r, &w), 65.535 + 0.5);
}

TEST(ModbusConversion, Int16IsSignedAndClamped) {
  const ModbusRegister r = reg(Type::int16, 0.5);
  std::uint16_t w = 0xFFFF;
  EXPECT_DOUBLE_EQ(modbus_decode(r, &w), -0.5);
  w = 0x8000;
  EXPECT_DOUBLE_EQ(modbus_decode(r, &w), -16384.0);
  ASSERT_TRUE(modbus_encode(r, -3.0, &w));
  EXPECT_EQ(w, 0xFFFA);
  ASSERT_TRUE(modbus_encode(r, -1e9, &w));
  EXPECT_EQ(w, 0x8000);
  ASSERT_TRUE(modbus_encode(r, 1e9, &w));
  EXPECT_EQ(w, 0x7FFF);
}

TEST(ModbusConversion, Uint32InBothWordOrders) {
  std::uint16_t w[2] = {0x0001, 0x0002};
  EXPECT_DOUBLE_EQ(modbus_decode(reg(Type::uint32), w), 65538.0);
  EXPECT_DOUBLE_EQ(modbus_decode(reg(Type::uint32, 1, 0, false), w), 131073.0);
  ASSERT_TRUE(modbus_encode(reg(Type::uint32), 65538.0, w));
  EXPECT_EQ(w[0], 1);
  EXPECT_EQ(w[1], 2);
  ASSERT_TRUE(modbus_encode(reg(Type::uint32, 1, 0, false), 65538.0, w));
  EXPECT_EQ(w[0], 2);
  EXPECT_EQ(w[1], 1);
  ASSERT_TRUE(modbus_encode(reg(Type::uint32), 1e12, w));
  EXPECT_EQ(w[0], 0xFFFF);
  EXPECT_EQ(w[1], 0xFFFF);
  ASSERT_TRUE(modbus_encode(reg(Type::uint32), -1.0, w));
  EXPECT_EQ(w[0], 0);
  EXPECT_EQ(w[1], 0);
}

TEST(ModbusConversion, Int32InBothWordOrders) {
  std::uint16_t w[2] = {0xFFFF, 0xFFFE};
  EXPECT_DOUBLE_EQ(modbus_decode(reg(Type::int32), w), -2.0);
  EXPECT_DOUBLE_EQ(modbus_decode(reg(Type::int32, 1, 0, false), w), -65537.0);
  ASSERT_TRUE(modbus_encode(reg(Type::int32, 0.01, 0, false), -2.0, w));  // raw -200
  EXPECT_EQ(w[0], 0xFF38);
  EXPECT_EQ(w[1], 0xFFFF);
  ASSERT_TRUE(modbus_encode(reg(Type::int32), -1e12, w));
  EXPECT_EQ(w[0], 0x8000);
  EXPECT_EQ(w[1], 0x0000);
  ASSERT_TRUE(modbus_encode(reg(Type::int32), 1e12, w));
  EXPECT_EQ(w[0], 0x7FFF);
  EXPECT_EQ(w[1], 0xFFFF);
}

TEST(ModbusConversion, Float32InBothWordOrdersUnrounded) {
  std::uint16_t w[2] = {0x3FC0, 0x0000};  // 1.5f
  EXPECT_DOUBLE_EQ(modbus_decode(reg(Type::float32), w), 1.5);
  EXPECT_DOUBLE_EQ(modbus_decode(reg(Type::float32, 2.0, 1.0), w), 4.0);
  ASSERT_TRUE(modbus_encode(reg(Type::float32, 1, 0, false), 0.15625, w));  // 0x3E200000
  EXPECT_EQ(w[0], 0x0000);
  EXPECT_EQ(w[1], 0x3E20);
  EXPECT_DOUBLE_EQ(modbus_decode(reg(Type::float32, 1, 0, false), w), 0.15625);
  ASSERT_TRUE(modbus_encode(reg(Type::float32), 0.123456789, w));
  EXPECT_EQ(modbus_decode(reg(Type::float32), w), static_cast<double>(0.123456789f));
  ASSERT_TRUE(modbus_encode(reg(Type::float32), 1e300, w));
  EXPECT_EQ(modbus_decode(reg(Type::float32), w), std::numeric_limits<float>::max());
}

TEST(ModbusConversion, NotANumberIsRefusedAndNothingWritten) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (const Type t : {Type::uint16, Type::int16, Type::uint32, Type::int32, Type::float32}) {
    std::uint16_t w[2] = {7, 9};
    EXPECT_FALSE(modbus_encode(reg(t), nan, w));
    EXPECT_FALSE(modbus_encode(reg(t), inf, w));
    EXPECT_FALSE(modbus_encode(reg(t), -inf, w));
    EXPECT_FALSE(modbus_encode(reg(t, 0.0), 0.0, w)) << "0 / 0 is no register value";
    EXPECT_EQ(w[0], 7);
    EXPECT_EQ(w[1], 9);
  }
}

TEST(ModbusConversion, ReadsAreMergedAcrossSmallGapsWritesOnlyWhenConsecutive) {
  const std::vector<ModbusRegister> regs{
      reg(Type::float32, 1, 0, true, 20), reg(Type::uint16, 1, 0, true, 0),
      reg(Type::uint16, 1, 0, true, 3), reg(Type::uint16, 1, 0, true, 200)};
  const auto reads = modbus_blocks(regs, 8, 125);
  ASSERT_EQ(reads.size(), 3u);
  EXPECT_EQ(reads[0].start, 0);
  EXPECT_EQ(reads[0].count, 4);
  EXPECT_EQ(reads[1].start, 20);
  EXPECT_EQ(reads[1].count, 2);
  EXPECT_EQ(reads[2].start, 200);
  EXPECT_EQ(modbus_blocks(regs, 1000, 125).size(), 2u) << "a request reads 125 registers at most";
  const auto writes =
      modbus_blocks({reg(Type::uint16, 1, 0, true, 10), reg(Type::int32, 1, 0, true, 11)}, 0, 123);
  ASSERT_EQ(writes.size(), 1u);
  EXPECT_EQ(writes[0].count, 3);
  EXPECT_EQ(modbus_blocks({reg(Type::uint16), reg(Type::uint16, 1, 0, true, 2)}, 0, 123).size(),
            2u);
}

// ---- The simulated PLC ----------------------------------------------------------------------

bool wait_for(const std::function<bool()>& done,
              std::chrono::seconds bound = std::chrono::seconds(60)) {
  const auto until = std::chrono::steady_clock::now() + bound;
  while (!done()) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

// modbus_tanks_server as a child process; its port from the first line it prints.
class TanksServer {
 public:
  explicit TanksServer(std::vector<std::string> args) {
    int out[2];
    if (pipe(out) != 0) return;
    std::vector<std::string> all{TUBEGUARD_MODBUS_TANKS};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_ = fork();
    if (pid_ == 0) {
      prctl(PR_SET_PDEATHSIG, SIGKILL);  // outlives no test
      dup2(out[1], STDOUT_FILENO);
      close(out[0]);
      close(out[1]);
      execv(argv[0], argv.data());
      _exit(127);
    }
    close(out[1]);
    std::string line;
    pollfd p{out[0], POLLIN, 0};
    char c = 0;
    while (poll(&p, 1, 20000) > 0 && read(out[0], &c, 1) == 1 && c != '\n') line += c;
    close(out[0]);
    if (line.rfind("port ", 0) == 0) port_ = std::stoi(line.substr(5));
  }
  TanksServer(const TanksServer&) = delete;
  TanksServer& operator=(const TanksServer&) = delete;
  ~TanksServer() { stop(SIGTERM); }

  int port() const { return port_; }
  // The exit status (waitpid's form).
  int stop(int sig) {
    if (pid_ <= 0) return -1;
    kill(pid_, sig);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    return status;
  }

 private:
  pid_t pid_ = -1;
  int port_ = 0;
};

// Keeps a port of 127.0.0.1 bound but not listening while a server there is down: connections
// to it are refused, yet no other process's server (the tests run side by side) can be given
// it, which would answer the driver in the stopped server's place. A server started there again
// binds it beside this socket (both have SO_REUSEADDR, neither listening yet).
class PortHold {
 public:
  explicit PortHold(int port) : fd_(socket(AF_INET, SOCK_STREAM, 0)) {
    const int on = 1;
    setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    held_ = bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0;
  }
  PortHold(const PortHold&) = delete;
  PortHold& operator=(const PortHold&) = delete;
  ~PortHold() { close(fd_); }
  bool held() const { return held_; }

 private:
  int fd_;
  bool held_ = false;
};

ModbusConfig tanks_config(int port, Type type = Type::uint16, bool high = true) {
  const bool wide = type == Type::float32;
  const double scale = wide ? 1.0 : 2e-5;
  ModbusConfig c;
  c.host = "127.0.0.1";
  c.port = port;
  c.measurements = {reg(type, scale, 0, high, 0), reg(type, scale, 0, high, wide ? 2 : 1)};
  c.inputs = {reg(type, scale, 0, high, 10)};
  c.response_timeout = 5.0;  // a loaded machine is slow, not disconnected
  return c;
}

std::vector<std::vector<double>> read_steps(const std::string& path) {
  std::vector<std::vector<double>> rows;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<double> row;
    std::stringstream s(line);
    std::string cell;
    while (std::getline(s, cell, ',')) row.push_back(std::stod(cell));
    rows.push_back(row);
  }
  return rows;
}

std::string temp_path(const std::string& name) {
  const auto p =
      std::filesystem::temp_directory_path() / (name + "-" + std::to_string(getpid()) + ".csv");
  std::filesystem::remove(p);
  return p.string();
}

// ---- The link -------------------------------------------------------------------------------

TEST(ModbusLinkTest, ReadsTheTanksAndAWriteStepsThem) {
  const std::string steps = temp_path("modbus-link");
  TanksServer server({"--port", "0", "--steps-file", steps});
  ASSERT_GT(server.port(), 0);
  ModbusLink link(tanks_config(server.port()), 1.0);
  ASSERT_EQ(link.read_blocks().size(), 1u) << "h1 and h2 in one request";
  link.connect();
  std::vector<double> y;
  link.read_measurements(y);
  ASSERT_EQ(y.size(), 2u);
  EXPECT_EQ(y[0], 0.0);
  EXPECT_EQ(y[1], 0.0);
  link.write_inputs({0.5});
  link.read_measurements(y);
  EXPECT_NEAR(y[0], 0.1 * 1.75 * 0.5, 1e-5) << "one Euler step from empty";
  EXPECT_EQ(y[1], 0.0);
  link.write_inputs({0.5});
  link.read_measurements(y);
  EXPECT_GT(y[1], 0.0);
  link.close();
  EXPECT_EQ(server.stop(SIGTERM), 0) << "SIGTERM ends it with status 0";
  const auto rows = read_steps(steps);
  ASSERT_EQ(rows.size(), 2u) << "one step per input written";
  EXPECT_EQ(rows[0][0], 0);
  EXPECT_EQ(rows[1][0], 1);
  EXPECT_NEAR(rows[0][3], 0.5, 1e-12);
  std::filesystem::remove(steps);
}

TEST(ModbusLinkTest, Float32LowWordFirstIsReadAsWritten) {
  TanksServer server({"--type", "float32", "--word-order", "low"});
  ASSERT_GT(server.port(), 0);
  ModbusLink link(tanks_config(server.port(), Type::float32, false), 1.0);
  link.connect();
  std::vector<double> y;
  link.write_inputs({0.25});
  link.read_measurements(y);
  EXPECT_EQ(y[0], static_cast<double>(static_cast<float>(0.1 * (1.75 * 0.25))));
  EXPECT_THROW(link.write_inputs({std::nan("")}), std::invalid_argument);
  EXPECT_THROW(link.write_inputs({0.1, 0.2}), std::invalid_argument);
}

TEST(ModbusLinkTest, TheSimulatedTanksAreTheEnginesTrueTanksBitForBit) {
  const std::string steps = temp_path("modbus-engine");
  {
    TanksServer server({"--type", "float32", "--steps-file", steps});
    ModbusLink link(tanks_config(server.port(), Type::float32), 1.0);
    link.connect();
    for (int i = 0; i < 300; ++i) link.write_inputs({(i % 7) / 6.0 * (i < 150 ? 1.0 : 0.3)});
  }
  const auto* model = tubeguard::api::find_model("coupled_tanks");
  ASSERT_NE(model, nullptr);
  const double params[2] = {1.75, 0.1544};
  const auto plant = tubeguard::engine::make_plant(model->compiled, params, 0.1);
  const auto rows = read_steps(steps);
  ASSERT_EQ(rows.size(), 300u);
  double x[2] = {0.0, 0.0};
  for (const auto& row : rows) {
    ASSERT_EQ(row[1], x[0]) << "h1 at step " << row[0];
    ASSERT_EQ(row[2], x[1]) << "h2 at step " << row[0];
    double next[2];
    plant->true_step(x, &row[3], next);
    x[0] = next[0];
    x[1] = next[1];
  }
  EXPECT_GT(x[1], 0.1) << "the tanks filled";
  std::filesystem::remove(steps);
}

// The measurements of five steps at u = 0.5 from a server with sensor noise seeded `seed`.
std::vector<double> noisy_run(const std::string& seed) {
  TanksServer server({"--noise", "0.001", "--seed", seed});
  ModbusLink link(tanks_config(server.port()), 1.0);
  link.connect();
  std::vector<double> all, y;
  for (int i = 0; i < 5; ++i) {
    link.write_inputs({0.5});
    link.read_measurements(y);
    all.insert(all.end(), y.begin(), y.end());
  }
  return all;
}

TEST(ModbusLinkTest, TheSensorNoiseIsTheSeeds) {
  const std::vector<double> a = noisy_run("7");
  EXPECT_EQ(a, noisy_run("7")) << "the same seed, the same registers";
  EXPECT_NE(a, noisy_run("8"));
  EXPECT_NE(a[0], 0.1 * 1.75 * 0.5) << "noise on h1";
}

TEST(ModbusLinkTest, ARefusedConnectionSaysWhy) {
  int port = 0;
  {
    TanksServer server({});
    port = server.port();
  }  // stopped: nothing listens there now
  ModbusLink link(tanks_config(port), 1.0);
  try {
    link.connect();
    FAIL() << "connected to a closed port";
  } catch (const ModbusError& e) {
    EXPECT_NE(std::string(e.what()).find("Connection refused"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(link.connected());
  std::vector<double> y;
  EXPECT_THROW(link.read_measurements(y), ModbusError);
}

// ---- The driver -----------------------------------------------------------------------------

// u = 0.05 + 2 (0.5 - h1) within [0.05, 1] (never 0, which the safe input below is): the tanks
// settle near h1 = 0.5.
struct Proportional {
  std::mutex m;
  std::vector<long> ks;
  std::vector<double> last_y;
  void operator()(long k, const std::vector<double>& y, ModbusDone done) {
    {
      std::lock_guard lock(m);
      ks.push_back(k);
      last_y = y;
    }
    done(ModbusAnswer{{std::clamp(0.05 + 2.0 * (0.5 - y[0]), 0.05, 1.0)}, {}});
  }
};

TEST(ModbusDriverTest, AProportionalLoopFillsTheTanksOneStepPerPoll) {
  const std::string steps = temp_path("modbus-driver");
  TanksServer server({"--steps-file", steps});
  ASSERT_GT(server.port(), 0);
  Proportional p;
  ModbusDriver driver(
      tanks_config(server.port()), 0.01, std::nullopt,
      {[&p](long k, const std::vector<double>& y, ModbusDone d) { p(k, y, std::move(d)); },
       {},
       {}});
  driver.start();
  ASSERT_TRUE(wait_for([&] { return driver.status().writes >= 150; }))
      << driver.status().last_error;
  EXPECT_TRUE(driver.status().connected);
  driver.stop();
  const auto s = driver.status();
  EXPECT_FALSE(s.connected) << "stopped: closed";
  EXPECT_EQ(s.failures, 0);
  EXPECT_EQ(s.reconnects, 0);
  EXPECT_TRUE(s.writes == s.reads || s.writes == s.reads - 1) << s.reads << " " << s.writes;
  std::lock_guard lock(p.m);
  ASSERT_EQ(static_cast<long>(p.ks.size()), s.reads);
  for (std::size_t i = 0; i < p.ks.size(); ++i) ASSERT_EQ(p.ks[i], static_cast<long>(i));
  EXPECT_NEAR(p.last_y[0], 0.5, 0.02) << "h1 settles near its level";
  EXPECT_GT(p.last_y[1], 0.05) << "tank 2 fills from tank 1";
  EXPECT_EQ(server.stop(SIGTERM), 0);
  EXPECT_EQ(static_cast<long>(read_steps(steps).size()), s.writes) << "one plant step per write";
  std::filesystem::remove(steps);
}

TEST(ModbusDriverTest, AKilledServerIsRetriedAndTheSafeInputWrittenOnReconnection) {
  const std::string steps = temp_path("modbus-restart");
  auto server = std::make_unique<TanksServer>(std::vector<std::string>{"--steps-file", steps});
  const int port = server->port();
  ASSERT_GT(port, 0);
  Proportional p;
  std::atomic<long> k_expected{100};
  std::atomic<int> missed_asked{0};
  ModbusDriver::Hooks hooks{[&p, &k_expected](long k, const std::vector<double>& y, ModbusDone d) {
                              ++k_expected;
                              p(k, y, std::move(d));
                            },
                            [&k_expected] { return k_expected.load(); },
                            [&missed_asked] {
                              ++missed_asked;
                              return true;
                            }};
  ModbusDriver driver(tanks_config(port), 0.01, std::vector<double>{0.0}, std::move(hooks), "s1");
  driver.start();
  ASSERT_TRUE(wait_for([&] { return driver.status().writes >= 30; }));
  server->stop(SIGKILL);
  auto hold = std::make_unique<PortHold>(port);
  ASSERT_TRUE(hold->held()) << "the port was taken as the server died";
  ASSERT_TRUE(wait_for([&] { return driver.status().failures >= 2; })) << "retried while down";
  EXPECT_FALSE(driver.status().connected);
  const long writes_down = driver.status().writes;
  const std::size_t rows_before = read_steps(steps).size();
  server = std::make_unique<TanksServer>(
      std::vector<std::string>{"--port", std::to_string(port), "--steps-file", steps, "--resume"});
  ASSERT_EQ(server->port(), port);
  hold.reset();
  ASSERT_TRUE(wait_for([&] { return driver.status().writes >= writes_down + 30; }));
  driver.stop();
  const auto s = driver.status();
  // At times twice: a dying process's sockets close in no set order, so its listener can take
  // the driver's first reconnection just before it goes too. Every reconnection after a loss
  // asks whether a deadline was missed.
  EXPECT_GE(s.reconnects, 1);
  EXPECT_GE(s.failures, 2);
  EXPECT_FALSE(s.last_error.empty());
  EXPECT_EQ(missed_asked.load(), s.reconnects) << "asked on each reconnection";
  server->stop(SIGTERM);
  const auto rows = read_steps(steps);
  ASSERT_GT(rows.size(), rows_before + 1);
  EXPECT_EQ(rows[rows_before][0], static_cast<double>(rows_before)) << "the plant resumed";
  EXPECT_EQ(rows[rows_before][3], 0.0) << "the safe input first";
  EXPECT_TRUE(std::any_of(rows.begin() + static_cast<std::ptrdiff_t>(rows_before) + 1, rows.end(),
                          [](const std::vector<double>& r) { return r[3] > 0.0; }))
      << "then the controller's";
  std::lock_guard lock(p.m);
  for (std::size_t i = 0; i < p.ks.size(); ++i)
    ASSERT_EQ(p.ks[i], 100 + static_cast<long>(i)) << "k from expected_k()";
  std::filesystem::remove(steps);
}

TEST(ModbusDriverTest, NoServerCountsFailuresAndStops) {
  int port = 0;
  {
    TanksServer server({});
    port = server.port();
  }
  std::atomic<int> exchanges{0};
  ModbusDriver driver(tanks_config(port), 0.01, std::nullopt,
                      {[&](long, const std::vector<double>&, ModbusDone) { ++exchanges; }, {}, {}});
  driver.start();
  ASSERT_TRUE(wait_for([&] { return driver.status().failures >= 3; }));
  driver.stop();
  const auto s = driver.status();
  EXPECT_FALSE(s.connected);
  EXPECT_EQ(s.reads, 0);
  EXPECT_EQ(exchanges.load(), 0);
  EXPECT_NE(s.last_error.find("Connection refused"), std::string::npos) << s.last_error;
  EXPECT_EQ(nlohmann::json(s)["failures"], s.failures);
}

TEST(ModbusDriverTest, AnUnansweredExchangeWritesNothing) {
  TanksServer server({});
  ASSERT_GT(server.port(), 0);
  std::mutex m;
  std::vector<ModbusDone> kept;  // answered only after the driver gave up on them
  ModbusDriver driver(tanks_config(server.port()), 0.01, std::nullopt,
                      {[&](long, const std::vector<double>&, ModbusDone d) {
                         std::lock_guard lock(m);
                         kept.push_back(std::move(d));
                       },
                       {},
                       {}});
  driver.start();
  ASSERT_TRUE(wait_for([&] { return driver.status().reads >= 3; }));
  {
    std::lock_guard lock(m);
    // All but the newest were given up on (the driver may still wait for the newest).
    for (std::size_t i = 0; i + 1 < kept.size(); ++i) kept[i](ModbusAnswer{{0.5}, {}});
  }
  driver.stop();
  {
    std::lock_guard lock(m);
    for (ModbusDone& d : kept) d(ModbusAnswer{{0.5}, {}});  // after stop: still safe
  }
  EXPECT_EQ(driver.status().writes, 0);
  EXPECT_NE(driver.status().last_error.find("no answer"), std::string::npos);
}

// The adapter to the exchange every transport calls: the request it sends, the answers it reads.
struct ScriptedExchange : ExternalExchange {
  std::vector<std::string> ids, bodies;
  int status = 200;
  std::string answer;
  void exchange(const std::string& id, std::string body, ExchangeDone done) override {
    ids.push_back(id);
    bodies.push_back(std::move(body));
    done(status, answer);
  }
};

TEST(ModbusDriverTest, TheSessionsExchangeIsAskedWithKAndYAndAnswersU) {
  ScriptedExchange ex;
  const ModbusDriver::Exchange f = modbus_exchange(ex, "abc");
  std::vector<ModbusAnswer> got;
  const auto keep = [&got](ModbusAnswer a) { got.push_back(std::move(a)); };
  ex.answer = R"({"k": 17, "u": [0.25, 1], "alarm": false})";
  f(17, {0.5, 0.75}, keep);
  ex.status = 409;
  ex.answer = R"({"error": {"code": "conflict", "message": "expected k 18", "expected_k": 18}})";
  f(17, {0.5, 0.75}, keep);
  ex.status = 200;
  ex.answer = R"({"u": ["x"]})";
  f(18, {0.5, 0.75}, keep);
  ex.status = 503;
  ex.answer = "not json";
  f(18, {0.5, 0.75}, keep);
  ASSERT_EQ(ex.bodies.size(), 4u);
  EXPECT_EQ(ex.ids[0], "abc");
  EXPECT_EQ(nlohmann::json::parse(ex.bodies[0]),
            nlohmann::json::parse(R"({"k": 17, "y": [0.5, 0.75]})"));
  ASSERT_EQ(got.size(), 4u);
  EXPECT_EQ(got[0].u, (std::vector<double>{0.25, 1.0}));
  EXPECT_EQ(got[0].error, "");
  EXPECT_EQ(got[1].error, "status 409: expected k 18");
  EXPECT_TRUE(got[1].u.empty());
  EXPECT_EQ(got[2].error, "an answer's u is not numbers");
  EXPECT_EQ(got[3].error, "status 503");
}

}  // namespace
