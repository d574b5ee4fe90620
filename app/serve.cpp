// `tubeguard serve`: the long-running detection service.
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <boost/asio/signal_set.hpp>
#include <cerrno>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>
#include <thread>

#include "api/version.hpp"
#include "app/cli.hpp"
#include "app/serve_config.hpp"
#include "server/http.hpp"
#include "server/log.hpp"
#include "server/service.hpp"

namespace tubeguard::app {

// serve is the one subcommand built on the service library.
using namespace tubeguard::server;  // NOLINT(google-build-using-namespace)

namespace {

std::atomic<bool> stopped_cleanly{false};

void exit_guard() {
  if (stopped_cleanly.load()) return;
  static const char msg[] =
      "tubeguard: the process was ended from inside (a library's exit), not "
      "by a shutdown: exit status 70\n";
  [[maybe_unused]] const auto n = ::write(STDERR_FILENO, msg, sizeof msg - 1);
  std::_Exit(70);  // EX_SOFTWARE
}

// Tells systemd (Type=notify) the service state, by the sd_notify datagram protocol; a no-op
// when not started by systemd. Written out rather than linking libsystemd for one message.
void notify_systemd(const std::string& state) {
  const char* path = std::getenv("NOTIFY_SOCKET");
  if (!path || (path[0] != '/' && path[0] != '@')) return;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  const std::size_t len = std::strlen(path);
  if (len >= sizeof addr.sun_path) return;
  std::memcpy(addr.sun_path, path, len);
  if (path[0] == '@') addr.sun_path[0] = '\0';  // an abstract socket
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return;
  const auto size = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + len);
  if (::sendto(fd, state.data(), state.size(), MSG_NOSIGNAL, reinterpret_cast<sockaddr*>(&addr),
               size) < 0)
    log::warning("cannot notify systemd", {{"error", std::strerror(errno)}});
  ::close(fd);
}

// The paper's demo: the sensor ramp on tank 1, tube MPC + CUSUM, with noise, in real time.
const char* kDemo = R"({
  "name": "demo-paper-sensor-attack",
  "description": "The paper's sensor attack on tank 1 from t = 50 s, tube MPC + CUSUM, sensor noise 0.002, real time.",
  "noise": {"sensor_std": [0.002, 0.002], "seed": 7},
  "attacks": [{"channel": "sensor", "index": 0, "start": 50.0,
               "profile": {"type": "ramp", "slope": -0.02, "limit": -0.8}}],
  "pace": 1
})";

// Raises the soft descriptor limit to the hard one and keeps the connection cap below it, with
// room for the state, the log, the renderer and a few descriptors in flight: connections alone
// can then never exhaust descriptors.
std::size_t connection_limit(long wanted) {
  constexpr rlim_t kReserve = 64;
  rlimit rl{};
  if (::getrlimit(RLIMIT_NOFILE, &rl) != 0) return static_cast<std::size_t>(wanted);
  if (rl.rlim_cur < rl.rlim_max) {
    rlimit raised = rl;
    raised.rlim_cur = rl.rlim_max;
    if (::setrlimit(RLIMIT_NOFILE, &raised) == 0) rl = raised;
  }
  if (rl.rlim_cur == RLIM_INFINITY) return static_cast<std::size_t>(wanted);
  const rlim_t room = rl.rlim_cur > 2 * kReserve ? rl.rlim_cur - kReserve : rl.rlim_cur / 2;
  if (static_cast<rlim_t>(wanted) <= room) return static_cast<std::size_t>(wanted);
  log::warning("fewer connections than asked: the descriptor limit is low",
               {{"max_connections", wanted},
                {"limit", static_cast<long>(room)},
                {"nofile", static_cast<long>(rl.rlim_cur)}});
  return static_cast<std::size_t>(room);
}

}  // namespace

// NOLINTNEXTLINE(readability-function-size): over 60 lines until the service limits are a table.
int cli_serve(int argc, char** argv) {
  ServeConfig config;
  try {
    config = parse_serve_config(argc, argv);
  } catch (const ConfigError& e) {
    // Before the log is set up (the log format may be what is wrong): plain text.
    std::fprintf(stderr,
                 "tubeguard serve: %s\n"
                 "usage: tubeguard serve [--config FILE] [--listen HOST:PORT] [OPTIONS...] "
                 "(see tubeguard --help)\n",
                 e.what());
    return 2;
  }
  log::configure(config.log_format, config.log_level);
  const std::string host =
      config.address.is_v6() ? "[" + config.address.to_string() + "]" : config.address.to_string();

  ServiceOptions options = config.service;
  if (!config.no_state) {
    options.state_dir = config.state_dir;
    // systemd's StateDirectory= (a ':'-separated list): the first.
    const char* sd = std::getenv("STATE_DIRECTORY");
    if (options.state_dir.empty() && sd && *sd)
      options.state_dir = std::string(sd).substr(0, std::string(sd).find(':'));
  }
  // The kept sessions are brought back after the server listens: their progress is the status.
  options.on_recovering = [](const std::string& status) { notify_systemd("STATUS=" + status); };
  HttpLimits limits = config.http;
  limits.max_connections = connection_limit(static_cast<long>(config.http.max_connections));

  // Declared first, destroyed last: replies held by the service own connections whose
  // sockets belong to this io_context.
  boost::asio::io_context ioc(static_cast<int>(config.threads));
  std::optional<Service> service_slot;
  try {
    if (!options.state_dir.empty())
      notify_systemd("STATUS=recovering the sessions kept in " + options.state_dir);
    service_slot.emplace(options);  // reads the kept sessions; the steppers bring them back
  } catch (const StoreError& e) {
    log::error("cannot use the state folder",
               {{"state_dir", options.state_dir}, {"error", e.what()}});
    return 2;
  }
  Service& service = *service_slot;
  std::unique_ptr<HttpServer> http;
  try {
    http = std::make_unique<HttpServer>(
        ioc, boost::asio::ip::tcp::endpoint(config.address, config.port),
        [&service](Request r, Reply reply) { service.handle(std::move(r), std::move(reply)); },
        limits);
  } catch (const std::exception& e) {
    log::error("cannot listen", {{"listen", config.listen}, {"error", e.what()}});
    return 1;
  }
  // From here on only a finished shutdown exits 0: a library that ends the process from inside a
  // solve (MUMPS' error stop calls exit(0)) must not look like a clean stop to systemd's
  // Restart=on-failure.
  std::atexit(exit_guard);
  // Handled from here on, before the port is announced: a prompt SIGTERM still exits cleanly.
  boost::asio::signal_set signals(ioc, SIGINT, SIGTERM);
  signals.async_wait([&](const boost::system::error_code&, int sig) {
    log::info("shutting down", {{"signal", sig == SIGTERM ? "SIGTERM" : "SIGINT"}});
    notify_systemd("STOPPING=1");
    http->stop();
    service.shutdown();  // finishes the current step, closes the streams
    ioc.stop();
  });
  if (config.demo) service.create(nlohmann::json::parse(kDemo), std::nullopt, false);
  http->start();
  const std::string url = "http://" + host + ":" + std::to_string(http->port());
  // Tests and scripts wait for this line ("listening on URL") to learn the port.
  log::info("listening on " + url,
            {{"version", TUBEGUARD_VERSION},
             {"threads", config.threads},
             {"steppers", service.steppers()},
             {"demo", config.demo},
             {"state_dir", options.state_dir.empty() ? nlohmann::json(nullptr)
                                                     : nlohmann::json(options.state_dir)},
             {"auth", !options.token.empty()}});
  notify_systemd("READY=1\nSTATUS=listening on " + url);

  std::vector<std::thread> pool;
  for (long i = 1; i < config.threads; ++i) pool.emplace_back([&ioc] { ioc.run(); });
  ioc.run();
  for (auto& t : pool) t.join();
  log::info("stopped");
  stopped_cleanly = true;
  return 0;
}

}  // namespace tubeguard::app
