// `tubeguard serve`: the long-running detection service.
#include <boost/asio/ip/address.hpp>
#include <boost/asio/signal_set.hpp>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>

#include "server/cli.hpp"
#include "server/http.hpp"
#include "server/service.hpp"

namespace tubeguard::server {
namespace {

int usage(const std::string& message) {
  std::fprintf(stderr,
               "tubeguard serve: %s\n"
               "usage: tubeguard serve [--listen HOST:PORT] [--max-sessions N] [--token-file F] "
               "[--max-samples N] [--demo] [--threads N]\n",
               message.c_str());
  return 2;
}

bool parse_count(const char* s, long lo, long hi, long& out) {
  char* end = nullptr;
  const long v = std::strtol(s, &end, 10);
  if (!*s || *end || v < lo || v > hi) return false;
  out = v;
  return true;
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

}  // namespace

int cli_serve(int argc, char** argv) {
  std::string listen = "127.0.0.1:8080", token_file;
  long max_sessions = 256, threads = 2, max_samples = 36'000;
  bool demo = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    if (a == "--listen") {
      const char* v = value();
      if (!v) return usage("--listen needs HOST:PORT");
      listen = v;
    } else if (a == "--max-sessions") {
      const char* v = value();
      if (!v || !parse_count(v, 1, 100000, max_sessions))
        return usage("--max-sessions needs a number from 1 to 100000");
    } else if (a == "--max-samples") {
      const char* v = value();
      if (!v || !parse_count(v, 1, 10'000'000, max_samples))
        return usage("--max-samples needs a number from 1 to 10000000");
    } else if (a == "--threads") {
      const char* v = value();
      if (!v || !parse_count(v, 1, 64, threads)) return usage("--threads needs 1..64");
    } else if (a == "--token-file") {
      const char* v = value();
      if (!v) return usage("--token-file needs a file");
      token_file = v;
    } else if (a == "--demo") {
      demo = true;
    } else {
      return usage("unknown option " + a);
    }
  }
  const auto colon = listen.rfind(':');
  long port = 0;
  if (colon == std::string::npos || !parse_count(listen.c_str() + colon + 1, 0, 65535, port))
    return usage("--listen must be HOST:PORT");
  std::string host = listen.substr(0, colon);
  if (host.size() > 1 && host.front() == '[' && host.back() == ']')
    host = host.substr(1, host.size() - 2);
  boost::system::error_code ec;
  const auto address = boost::asio::ip::make_address(host, ec);
  if (ec) return usage("cannot parse address '" + host + "'");

  ServiceOptions options;
  options.max_sessions = static_cast<std::size_t>(max_sessions);
  options.max_samples = static_cast<std::size_t>(max_samples);
  if (!token_file.empty()) {
    std::ifstream in(token_file);
    if (!in) return usage("cannot read " + token_file);
    std::string t((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ')) t.pop_back();
    if (t.size() < 16)
      return usage("the token in " + token_file + " must be at least 16 characters");
    options.token = t;
  }
  if (!address.is_loopback() && options.token.empty())
    return usage("refusing to listen on " + host + " without --token-file (only loopback is open)");

  // Declared first, destroyed last: replies held by the service own connections whose
  // sockets belong to this io_context.
  boost::asio::io_context ioc(static_cast<int>(threads));
  Service service(options);
  std::unique_ptr<HttpServer> http;
  try {
    http = std::make_unique<HttpServer>(
        ioc, boost::asio::ip::tcp::endpoint(address, static_cast<unsigned short>(port)),
        [&service](Request r, Reply reply) { service.handle(std::move(r), std::move(reply)); });
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tubeguard serve: cannot listen on %s: %s\n", listen.c_str(), e.what());
    return 1;
  }
  if (demo) service.create(nlohmann::json::parse(kDemo));
  http->start();
  std::fprintf(stderr, "tubeguard: listening on http://%s:%u%s\n", host.c_str(), http->port(),
               demo ? " (demo session running)" : "");
  std::fflush(stderr);

  boost::asio::signal_set signals(ioc, SIGINT, SIGTERM);
  signals.async_wait([&](const boost::system::error_code&, int sig) {
    std::fprintf(stderr, "tubeguard: signal %d, shutting down\n", sig);
    http->stop();
    service.shutdown();  // finishes the current step, closes the streams
    ioc.stop();
  });
  std::vector<std::thread> pool;
  for (long i = 1; i < threads; ++i) pool.emplace_back([&ioc] { ioc.run(); });
  ioc.run();
  for (auto& t : pool) t.join();
  return 0;
}

}  // namespace tubeguard::server
