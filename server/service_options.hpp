// The service's bounds and settings, each default written here once (the serve options set them).
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "api/live.hpp"
#include "server/campaign_queue.hpp"

namespace tubeguard::server {

// What one client can make the service hold or do; each bound is in the README's "Limits".
struct ServiceOptions {
  std::size_t max_sessions = 256;
  // Bytes of model memory (compiled models and their plants' work arrays, api::run_model_bytes)
  // held for every session, run, model check and campaign run at once: 1 GiB, 29 sessions of the
  // largest dynamics (34 MiB each) or max_sessions of the built-in models (3 KiB each).
  std::size_t max_model_memory = std::size_t{1} << 30;
  std::size_t max_samples = api::LiveOptions{}.max_samples;  // per session
  std::size_t max_run_samples = 200'000;  // per run (POST /v1/runs): the last ones are kept
  std::size_t max_streams = 64;           // open SSE streams per session
  std::size_t max_streams_total = 256;    // open SSE streams in all
  std::size_t stream_buffer = 256 << 10;  // bytes queued for one slow SSE client
  // Open WebSockets in all (GET /v1/sessions/{id}/ws): one per session at the default
  // max_sessions, the rest of --max-connections left to HTTP (a WebSocket is never idle).
  std::size_t max_websockets = 256;
  int max_horizon = 100;             // controller.horizon
  double max_run_work = 4e6;         // horizon x steps of one run
  double solve_time_limit = 5.0;     // seconds per solve, whatever the document asks
  int solve_iteration_limit = 1000;  // Ipopt iterations per solve, likewise
  int steppers = 0;                  // stepper threads; 0: one per core
  // Idempotency-Key values remembered per session, the newest (each with its command).
  std::size_t max_idempotency_keys = 1000;
  std::string token;  // empty: no authentication
  // Where sessions are kept across restarts (a SQLite database in it); empty: nowhere.
  std::string state_dir;
  // Campaigns (POST /v1/campaigns): their bounds, and their folders' parent (empty: campaigns/
  // in state_dir, or a temporary folder removed at exit without one). jobs 0: one per stepper;
  // the solve bounds are the sessions' (solve_time_limit, solve_iteration_limit).
  CampaignLimits campaigns{.jobs = 0};
  std::string campaign_dir;
  // Told every few seconds while the kept sessions are replayed after a start.
  std::function<void(const std::string& status)> on_recovering;
  // A running session's checkpoint is stored with the progress once it has gone this many
  // steps past its last one (and at a clean stop): a restart replays at most this many steps
  // and the second it had not stored. One larger than max_checkpoint_bytes is not stored.
  long checkpoint_steps = 200;
  std::size_t max_checkpoint_bytes = 16u << 20;
  // External plants (api/external.hpp): the bytes of one session's record in memory (it finishes
  // when full), and the HOST:PORT patterns ('*' globs) its Modbus client may connect to.
  std::size_t max_record_bytes = api::LiveOptions{}.max_record_bytes;
  std::vector<std::string> modbus_allow = {"127.*:*"};
};

}  // namespace tubeguard::server
