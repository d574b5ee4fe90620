// Options of `tubeguard serve`, from the command line and an optional configuration file.
//
// The file (--config FILE) holds `key = value` lines; the keys are the long option names
// (listen, token-file, state-dir, no-state, checkpoint-steps, max-sessions, max-samples,
// max-model-memory, max-connections, request-timeout, max-horizon, max-run-work, solve-time-limit,
// solve-iteration-limit, max-campaigns, max-campaign-runs, max-campaign-steps, campaign-nice,
// max-campaign-output, threads, steppers, demo, modbus-allow, log-format, log-level), '#' starts
// a comment, and a relative token-file or state-dir is taken relative to the file's directory.
// Options on the command line win over the file whatever their order; the file's values are
// checked all the same, so that a broken file shows up before the override is dropped.
#pragma once

#include <boost/asio/ip/address.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "server/http.hpp"
#include "server/log.hpp"
#include "server/service_options.hpp"

namespace tubeguard::app {

namespace log = server::log;

struct ServeConfig {
  std::string listen = "127.0.0.1:8080";
  boost::asio::ip::address address = boost::asio::ip::make_address("127.0.0.1");  // of listen
  unsigned short port = 8080;                                                     // of listen
  long threads = 2;                                                               // HTTP threads
  // What one client can make the server hold or do (README "Limits"), and the token (read from
  // token_file): the options set their owners' fields, whose defaults are written there only.
  server::ServiceOptions service;
  server::HttpLimits http;
  std::string token_file;
  bool demo = false;
  // Where sessions are kept across restarts; empty: $STATE_DIRECTORY (systemd's StateDirectory=)
  // if set, else nowhere. no_state: nowhere, whatever the rest says.
  std::string state_dir;
  bool no_state = false;
  log::Format log_format = log::Format::text;
  log::Level log_level = log::Level::info;
  std::string config_file;
};

// One row of the option table: the long option (and file key) and its default as the help text
// says it ("" when the help words it otherwise: "one per core", a flag, a file).
struct ServeOptionInfo {
  std::string name;
  bool flag = false;  // --NAME / --no-NAME, no value
  std::string default_text;
};
std::vector<ServeOptionInfo> serve_options();

// A bad option, file or value. what() names where: "--max-sessions: ...", or for the file
// "FILE:LINE: KEY: ..." (or "FILE: ..." when it cannot be read).
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Parses `tubeguard serve` arguments (argv[0] is "serve"), reads --config and the token file.
ServeConfig parse_serve_config(int argc, const char* const* argv);

}  // namespace tubeguard::app
