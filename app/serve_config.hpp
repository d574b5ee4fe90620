// Options of `tubeguard serve`, from the command line and an optional configuration file.
//
// The file (--config FILE) holds `key = value` lines; the keys are the long option names
// (listen, token-file, state-dir, no-state, checkpoint-steps, max-sessions, max-samples,
// max-connections,
// request-timeout, max-horizon, max-run-work, solve-time-limit, solve-iteration-limit, threads,
// steppers, demo, log-format, log-level), '#' starts a comment, and a relative token-file or
// state-dir is taken relative to the file's directory. Options on the command line win over the
// file whatever their order; the file's values are checked all the same, so that a broken file
// shows up before the override is dropped.
#pragma once

#include <boost/asio/ip/address.hpp>
#include <stdexcept>
#include <string>

#include "server/log.hpp"

namespace tubeguard::app {

namespace log = server::log;

struct ServeConfig {
  std::string listen = "127.0.0.1:8080";
  boost::asio::ip::address address = boost::asio::ip::make_address("127.0.0.1");  // of listen
  unsigned short port = 8080;                                                     // of listen
  long max_sessions = 256;
  long max_samples = 36'000;
  long checkpoint_steps = 200;  // steps between a running session's stored checkpoints
  long threads = 2;
  long steppers = 0;  // stepper threads; 0: one per core
  // What one client can make the server hold or do (README "Limits").
  long max_connections = 1024;          // open HTTP connections; past it the oldest idle one goes
  long request_timeout = 10;            // seconds to send one request, from its first byte
  long max_horizon = 100;               // controller.horizon of a session or run
  long max_run_work = 4'000'000;        // horizon x steps of one run (N = 20: 200,000 steps)
  double solve_time_limit = 5.0;        // seconds per NMPC solve, whatever the document asks
  long solve_iteration_limit = 1000;    // Ipopt iterations per solve, likewise
  long max_campaigns = 8;               // campaigns held, finished or not
  long max_campaign_runs = 2000;        // runs of one campaign
  long max_campaign_steps = 5'000'000;  // steps of one campaign, over all its runs
  long campaign_nice = 19;              // of the campaign threads (0: the sessions' own)
  long max_campaign_output = 64;        // MB a campaign's outputs may take
  std::string token_file;
  std::string token;  // the content of token_file, trailing newline removed
  bool demo = false;
  // Where sessions are kept across restarts; empty: $STATE_DIRECTORY (systemd's StateDirectory=)
  // if set, else nowhere. no_state: nowhere, whatever the rest says.
  std::string state_dir;
  bool no_state = false;
  log::Format log_format = log::Format::text;
  log::Level log_level = log::Level::info;
  std::string config_file;
};

// A bad option, file or value. what() names where: "--max-sessions: ...", or for the file
// "FILE:LINE: KEY: ..." (or "FILE: ..." when it cannot be read).
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Parses `tubeguard serve` arguments (argv[0] is "serve"), reads --config and the token file.
ServeConfig parse_serve_config(int argc, const char* const* argv);

}  // namespace tubeguard::app
