// The detection service: a registry of live sessions, one stepper thread that runs every
// engine solve, and the /v1 routes. Ipopt 3.11 with MUMPS is not thread-safe, so all engine
// work happens on the stepper; the I/O threads only parse, look up and serialize.
#pragma once

#include <atomic>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <string>
#include <thread>

#include "api/live.hpp"
#include "server/http.hpp"
#include "server/render_worker.hpp"

namespace tubeguard::server {

// What one client can make the service hold or do; each bound is in the README's "Limits".
struct ServiceOptions {
  std::size_t max_sessions = 256;
  std::size_t max_samples = 36'000;       // per session: one hour at 10 Hz
  std::size_t max_run_samples = 200'000;  // per run (POST /v1/runs): the last ones are kept
  std::size_t max_streams = 64;           // open SSE streams per session
  std::size_t max_streams_total = 256;    // open SSE streams in all
  std::size_t stream_buffer = 256 << 10;  // bytes queued for one slow SSE client
  int max_horizon = 100;                  // controller.horizon
  double max_run_work = 4e6;              // horizon x steps of one run
  double solve_time_limit = 2.0;          // seconds per solve, whatever the document asks
  int solve_iteration_limit = 1000;       // Ipopt iterations per solve, likewise
  std::string token;                      // empty: no authentication
};

class Service {
 public:
  explicit Service(ServiceOptions options);
  ~Service();

  void handle(Request req, Reply reply);
  // Creates a session from a scenario document (as POST /v1/sessions) and returns its id; with
  // `run_reply`, a run to completion at full speed (POST /v1/runs) answered through it.
  std::string create(const nlohmann::json& doc, std::optional<Reply> run_reply = std::nullopt);
  // Finishes the current steps, closes every stream and stops the stepper.
  void shutdown();

 private:
  struct Entry;
  struct Metrics;
  struct Call;    // one request on its way through the route table
  struct Routes;  // the handlers, one per row of the table
  using Task = std::function<void()>;

  void post(Task task);  // runs on the stepper thread
  // Logs the session events worth a line (not samples); called on the stepper thread.
  static void log_event(Entry& e, const char* event, const nlohmann::json& data);
  void stepper();
  void step_entry(Entry& e);
  std::shared_ptr<Entry> find(const std::string& id);
  void route(Call& call);
  void reply_json(const Reply& reply, int status, const nlohmann::json& body,
                  const std::string& route);
  void reply_error(const Reply& reply, int status, const char* code, const std::string& message,
                   const std::string& path, const std::string& route,
                   const std::string& session = "");
  // Sends the result of a finished run to its waiting client.
  void answer_run(Entry& e);

  ServiceOptions options_;
  std::unique_ptr<Metrics> metrics_;
  std::shared_mutex registry_m_;
  std::map<std::string, std::shared_ptr<Entry>> sessions_;
  std::deque<std::string> runs_;  // ids made by POST /v1/runs, oldest first: evicted when full
  std::mutex tasks_m_;
  std::condition_variable tasks_cv_;
  std::deque<Task> tasks_;
  bool stopping_ = false;
  // Set by shutdown(): the solve under way stops at its next iteration.
  std::atomic<bool> interrupt_{false};
  std::atomic<std::size_t> streams_{0};
  std::thread thread_;
  RenderWorker renderer_;
};

}  // namespace tubeguard::server
