// modbus_tanks_server: a Modbus/TCP server on loopback (libmodbus' server API) that simulates
// the paper's coupled tanks (engine/models/coupled_tanks.json: alpha1 = 1.75, alpha2 = 0.1544,
// dt = 0.1, forward Euler, the true plant's clamp at empty), for the tests of the server's Modbus
// client.
//
// Paced by its client, not by wall time: the plant advances one step each time a request writes
// the input register, so a run is deterministic whatever the machine's load. Step k applies the
// u just written to the state of step k; the measurement registers then hold the state of step
// k + 1 (plus the sensor noise, if any).
//
// Holding registers (0-based, all one type): h1 at 0, h2 at 1, u at 10 for uint16; h1 at 0-1, h2
// at 2-3, u at 10-11 for float32. A register holds value / scale (uint16: rounded, clamped to
// 0..65535; the default scale 2e-5 spans 0..1.31 m, above an overflowing tank's peak).
//
//   modbus_tanks_server [--port P] [--type uint16|float32] [--scale S] [--word-order high|low]
//                       [--noise SIGMA --seed S] [--steps-file F [--resume]]
//
// --port 0 (the default) takes a free port; the port is printed first on standard output as
// `port N`. --noise adds Gaussian noise of standard deviation SIGMA to each measurement register
// at each step, from a generator seeded with S (the same run, the same bytes). --steps-file
// appends a line `k,h1,h2,u` per step (the state of step k and the input applied to it, %.17g);
// with --resume the plant starts where that file's last line leaves it (a PLC restarted, the
// tanks not emptied). Clients are served one request at a time, any number connected; SIGTERM or
// SIGINT ends it with status 0.
#include <arpa/inet.h>
#include <modbus.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "server/modbus_link.hpp"

namespace {

using tubeguard::api::ModbusRegister;
using tubeguard::server::modbus_decode;
using tubeguard::server::modbus_encode;

constexpr double kAlpha1 = 1.75, kAlpha2 = 0.1544, kDt = 0.1;
constexpr int kInputAddress = 10, kRegisters = 16;

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

struct Options {
  int port = 0;
  ModbusRegister::Type type = ModbusRegister::Type::uint16;
  double scale = 0.0;  // 0: the type's default
  bool high_word_first = true;
  double noise = 0.0;
  unsigned long long seed = 1;
  std::string steps_file;
  bool resume = false;
};

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr,
               "modbus_tanks_server: %s\nusage: modbus_tanks_server [--port P] [--type "
               "uint16|float32] [--scale S] [--word-order high|low] [--noise SIGMA --seed S] "
               "[--steps-file F [--resume]]\n",
               why);
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--resume") {
      o.resume = true;
      continue;
    }
    if (i + 1 >= argc) usage(("no value after " + a).c_str());
    const std::string v = argv[++i];
    if (a == "--port")
      o.port = std::stoi(v);
    else if (a == "--type" && v == "uint16")
      o.type = ModbusRegister::Type::uint16;
    else if (a == "--type" && v == "float32")
      o.type = ModbusRegister::Type::float32;
    else if (a == "--scale")
      o.scale = std::stod(v);
    else if (a == "--word-order" && (v == "high" || v == "low"))
      o.high_word_first = v == "high";
    else if (a == "--noise")
      o.noise = std::stod(v);
    else if (a == "--seed")
      o.seed = std::stoull(v);
    else if (a == "--steps-file")
      o.steps_file = v;
    else
      usage(("unknown option or value: " + a + " " + v).c_str());
  }
  if (o.resume && o.steps_file.empty()) usage("--resume needs --steps-file");
  return o;
}

// One of the paper's tanks' true steps, in the model document's order of operations.
void step(double& h1, double& h2, double u) {
  const double n1 = h1 + kDt * (kAlpha1 * u - kAlpha2 * std::sqrt(h1));
  const double n2 = h2 + kDt * kAlpha2 * (std::sqrt(h1) - std::sqrt(h2));
  h1 = 0.0 < n1 ? n1 : 0.0;  // an empty tank holds +0, as the engine's clamp
  h2 = 0.0 < n2 ? n2 : 0.0;
}

// Box-Muller on the 53-bit uniforms of a fixed generator: the same numbers on every library.
double gaussian(std::mt19937_64& gen) {
  constexpr double kTwoPi = 6.283185307179586;
  const double u1 = (static_cast<double>(gen() >> 11) + 1.0) * 0x1p-53;  // (0, 1]
  const double u2 = static_cast<double>(gen() >> 11) * 0x1p-53;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(kTwoPi * u2);
}

struct Tanks {
  Options o;
  std::vector<ModbusRegister> regs;  // h1, h2, u
  long k = 0;
  double h1 = 0.0, h2 = 0.0;
  std::mt19937_64 gen;
  std::FILE* steps = nullptr;

  explicit Tanks(const Options& opt) : o(opt), gen(opt.seed) {
    const bool wide = o.type == ModbusRegister::Type::float32;
    const double scale = o.scale > 0 ? o.scale : (wide ? 1.0 : 2e-5);
    for (const int address : {0, wide ? 2 : 1, kInputAddress})
      regs.push_back({address, o.type, scale, 0.0, o.high_word_first});
    if (o.resume) resume();
    if (!o.steps_file.empty()) {
      steps = std::fopen(o.steps_file.c_str(), "a");
      if (!steps) usage(("cannot open " + o.steps_file + ": " + std::strerror(errno)).c_str());
    }
  }

  void resume() {
    std::ifstream in(o.steps_file);
    std::string line, last;
    while (std::getline(in, line))
      if (!line.empty()) last = line;
    if (last.empty()) return;
    double u = 0.0;
    if (std::sscanf(last.c_str(), "%ld,%lf,%lf,%lf", &k, &h1, &h2, &u) != 4)
      usage(("not a step: " + last).c_str());
    step(h1, h2, u);
    ++k;
  }

  void publish(std::uint16_t* tab) {
    const double h[2] = {h1, h2};
    for (int i = 0; i < 2; ++i) {
      const double noise = o.noise > 0 ? o.noise * gaussian(gen) : 0.0;
      modbus_encode(regs[static_cast<std::size_t>(i)], h[i] + noise, tab + regs[i].address);
    }
  }

  void advance(std::uint16_t* tab) {
    const double u = modbus_decode(regs[2], tab + kInputAddress);
    if (steps) {
      std::fprintf(steps, "%ld,%.17g,%.17g,%.17g\n", k, h1, h2, u);
      std::fflush(steps);  // a test reads it while the server runs, or after a SIGKILL
    }
    step(h1, h2, u);
    ++k;
    publish(tab);
  }
};

// Whether the request in `q` writes a register of [first, first + n).
bool writes_input(const std::uint8_t* q, int header, int first, int n) {
  const int function = q[header];
  const int address = (q[header + 1] << 8) | q[header + 2];
  int count = 0;
  if (function == MODBUS_FC_WRITE_SINGLE_REGISTER)
    count = 1;
  else if (function == MODBUS_FC_WRITE_MULTIPLE_REGISTERS)
    count = (q[header + 3] << 8) | q[header + 4];
  return count > 0 && address < first + n && first < address + count;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  Tanks tanks(o);

  // The signals wait blocked, delivered only inside ppoll(): libmodbus' reads retry on EINTR.
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  sigset_t blocked, waiting;
  sigemptyset(&blocked);
  sigaddset(&blocked, SIGTERM);
  sigaddset(&blocked, SIGINT);
  sigprocmask(SIG_BLOCK, &blocked, &waiting);
  sigdelset(&waiting, SIGTERM);
  sigdelset(&waiting, SIGINT);

  modbus_t* ctx = modbus_new_tcp("127.0.0.1", o.port);
  modbus_mapping_t* map = ctx ? modbus_mapping_new(0, 0, kRegisters, 0) : nullptr;
  const int listener = map ? modbus_tcp_listen(ctx, 8) : -1;
  if (listener < 0) {
    std::fprintf(stderr, "modbus_tanks_server: listen on port %d: %s\n", o.port,
                 modbus_strerror(errno));
    return 1;
  }
  sockaddr_in addr{};
  socklen_t len = sizeof addr;
  getsockname(listener, reinterpret_cast<sockaddr*>(&addr), &len);
  std::printf("port %d\n", ntohs(addr.sin_port));
  std::fflush(stdout);
  tanks.publish(map->tab_registers);

  const int header = modbus_get_header_length(ctx);
  const int input_registers = tanks.regs[2].type == ModbusRegister::Type::float32 ? 2 : 1;
  std::vector<int> clients;
  std::uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
  while (!g_stop) {
    std::vector<pollfd> fds{{listener, POLLIN, 0}};
    for (const int c : clients) fds.push_back({c, POLLIN, 0});
    if (ppoll(fds.data(), fds.size(), nullptr, &waiting) < 0) {
      if (errno == EINTR) continue;
      std::perror("modbus_tanks_server: ppoll");
      return 1;
    }
    if (fds[0].revents & POLLIN) {
      const int c = accept(listener, nullptr, nullptr);
      if (c >= 0) clients.push_back(c);
    }
    for (std::size_t i = 1; i < fds.size(); ++i) {
      if (!fds[i].revents) continue;
      const int c = fds[i].fd;
      modbus_set_socket(ctx, c);
      const int n = modbus_receive(ctx, query);
      if (n > 0) {
        modbus_reply(ctx, query, n, map);
        if (writes_input(query, header, kInputAddress, input_registers))
          tanks.advance(map->tab_registers);
      } else if (n < 0) {  // closed by the client, or not Modbus: forget it
        close(c);
        std::erase(clients, c);
      }
    }
  }
  for (const int c : clients) close(c);
  close(listener);
  modbus_mapping_free(map);
  modbus_free(ctx);
  if (tanks.steps) std::fclose(tanks.steps);
  return 0;
}
