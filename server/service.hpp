// The detection service: a registry of live sessions, a pool of stepper threads that run every
// engine solve, and the /v1 routes. Each session is pinned to one stepper for its life, so its
// steps and commands run in one order on one thread, as in a solo run; the I/O threads only
// parse, look up and serialize.
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <string>
#include <thread>

#include "api/live.hpp"
#include "server/campaigns.hpp"
#include "server/errors.hpp"
#include "server/http.hpp"
#include "server/render_worker.hpp"
#include "server/state.hpp"

namespace tubeguard::server {

// What one client can make the service hold or do; each bound is in the README's "Limits".
struct ServiceOptions {
  std::size_t max_sessions = 256;
  std::size_t max_samples = api::LiveOptions{}.max_samples;  // per session
  std::size_t max_run_samples = 200'000;  // per run (POST /v1/runs): the last ones are kept
  std::size_t max_streams = 64;           // open SSE streams per session
  std::size_t max_streams_total = 256;    // open SSE streams in all
  std::size_t stream_buffer = 256 << 10;  // bytes queued for one slow SSE client
  int max_horizon = 100;                  // controller.horizon
  double max_run_work = 4e6;              // horizon x steps of one run
  double solve_time_limit = 5.0;          // seconds per solve, whatever the document asks
  int solve_iteration_limit = 1000;       // Ipopt iterations per solve, likewise
  int steppers = 0;                       // stepper threads; 0: one per core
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
};

class Service {
 public:
  // With a state_dir, opens its database and brings back the sessions kept there: ended ones
  // before it returns, running ones on their steppers from then on (each restored from its
  // newest checkpoint and replayed to the step it had reached; state "recovering" until then).
  // A damaged or foreign database is moved aside with an error line; a folder that cannot be
  // used throws StoreError.
  explicit Service(ServiceOptions options);
  ~Service();

  void handle(Request req, Reply reply);
  // Creates a session from a scenario document (as POST /v1/sessions) and returns its id; with
  // `run_reply`, a run to completion at full speed (POST /v1/runs) answered through it. With
  // `keep` false it is not stored (the demo: every start makes its own).
  std::string create(const nlohmann::json& doc, std::optional<Reply> run_reply = std::nullopt,
                     bool keep = true);
  // Finishes the current steps, closes every stream and stops the steppers.
  void shutdown();
  int steppers() const { return static_cast<int>(steppers_.size()); }

 private:
  struct Entry;
  struct Metrics;
  struct Call;        // one request on its way through the route table
  struct Routes;      // the table and its handlers, one per row (service_parts.hpp)
  struct Recovery;    // what recover() brought back
  struct Recovering;  // a running session still to bring back, with its stored rows
  struct Progress;    // what keep_progress stores of one session
  struct Stepper;     // one thread of the pool and its queue (service_parts.hpp)
  using Task = std::function<void()>;

  // Runs on the stepper that `e` is pinned to.
  void post(const Entry& e, Task task);
  Stepper& stepper_of(const Entry& e);
  // The stepper a new session goes to: the one with the fewest live sessions. MUMPS (Ipopt's
  // interface to it) is not thread-safe, so every session that asks for it goes to the first.
  int pick_stepper(const api::LiveSession& live);
  // Logs the session events worth a line (not samples); called on the stepper thread.
  static void log_event(Entry& e, const char* event, const nlohmann::json& data);
  static void log_command(Entry& e, const nlohmann::json& data);
  void stepper(Stepper& st);
  void stop_steppers();
  // One round's tasks, their commands stored in one transaction and answered once committed.
  void run_tasks(Stepper& st, std::deque<Task>& tasks);
  bool stopping() const { return stopping_; }
  // Steps every session that is due; false when a solve was interrupted (shutting down).
  bool step_sessions(const std::vector<std::shared_ptr<Entry>>& entries, double now, double& wake);
  // Whether `e` steps in this round; moves `wake` to when it is next due.
  bool due(Entry& e, double now, double& wake);
  bool step_one(Entry& e);  // false when interrupted
  // `lock` holds e.m; it is let go while a session's end is stored.
  void after_step(Entry& e, std::unique_lock<std::mutex>& lock);
  void step_entry(Entry& e);
  std::shared_ptr<Entry> find(const std::string& id);
  void route(Call& call);
  void reply_json(const Reply& reply, int status, const nlohmann::json& body,
                  const std::string& route);
  void reply_error(const Reply& reply, int status, const char* code, const std::string& message,
                   const std::string& path, const std::string& route,
                   const std::string& session = "");
  void reply_error(const Reply& reply, const HttpError& error, const std::string& route,
                   const std::string& session = "");
  // Sends the result of a finished run to its waiting client.
  void answer_run(Entry& e);
  std::shared_ptr<Entry> make_entry(const std::string& id, const nlohmann::json& doc, bool run);
  std::unique_ptr<api::LiveSession> make_live(const std::string& id, const nlohmann::json& doc,
                                              bool run);
  static void watch(Entry& e);  // publishes and logs its events from now on
  void make_room();             // under registry_m_: finished runs give their place, oldest first

  // The state database (state.hpp), used under store_m_. It is taken before an entry's lock,
  // never under one: the stepper holds it across a round's commands, which lock their entry.
  // Every stored row is checked against the run's bounds before it is replayed: a session whose
  // rows do not fit, or that a damaged WAL took commands from, comes back failed, with why
  // (its description's "recovery"), and an error line.
  void recover();
  void log_wal_damage(const std::vector<StoredSession>& stored);
  std::shared_ptr<Entry> recover_ended(const StoredSession& s);
  // A running session is made (state "recovering") on the main thread, and brought back on its
  // stepper: restored from its newest checkpoint that fits, then replayed.
  std::shared_ptr<Entry> recover_running(const StoredSession& s, Recovery& r,
                                         std::shared_ptr<Recovering>& rec);
  void recover_next(Stepper& st);  // the stepper's next session to bring back
  void bring_back(Entry& e, Recovering& rec);
  void conclude(Entry& e, Recovering& rec, std::size_t from, long k0);
  // The number of commands of the checkpoint restored into e.live (0: none, from the start).
  std::size_t restore_newest(Entry& e, Recovering& rec);
  bool restore_from(Entry& e, const StoredSession& s, const StoredCheckpoint& c, std::string& why);
  void recovered(const std::shared_ptr<Entry>& e, Recovering& rec);
  void log_recovered();
  std::shared_ptr<Entry> recover_vanished(const StoredSession& s, Recovery& r);
  std::shared_ptr<Entry> settle(const std::shared_ptr<Entry>& e, Recovery& r);
  void store_session(Entry& e, const nlohmann::json& doc, bool run);
  void keep_command(Entry& e, long seq, long k, const nlohmann::json& cmd, const std::string& key);
  // A session's end, read under its entry's lock and stored after that lock is released.
  struct EndRecord {
    std::string id, state, result, description, commands;
    long k = 0;
  };
  static std::optional<EndRecord> end_record(Entry& e);  // once, when it has finished or failed
  void keep_end(const EndRecord& r);
  // The steps reached, the rows of samples and history not yet stored and, when due (or at a
  // clean stop, `final`), a checkpoint, of every session in one transaction.
  void keep_progress(const std::vector<std::shared_ptr<Entry>>& entries, bool final = false);
  std::optional<Progress> progress_of(Entry& e, bool final);
  void store_progress(const Progress& p);
  void kept_progress(const Progress& p);
  // Sessions a stepper owns (all of them with null), as of now.
  std::vector<std::shared_ptr<Entry>> entries_of(const Stepper* st);
  bool forget(const std::string& id);  // false (and logged) if it could not be deleted

  ServiceOptions options_;
  std::unique_ptr<Metrics> metrics_;
  std::shared_mutex registry_m_;
  std::map<std::string, std::shared_ptr<Entry>> sessions_;
  std::deque<std::string> runs_;  // ids made by POST /v1/runs, oldest first: evicted when full
  std::vector<std::unique_ptr<Stepper>> steppers_;
  std::atomic<bool> stopping_{false};
  std::once_flag shut_down_;
  // Set by shutdown(): the solve under way stops at its next iteration.
  std::atomic<bool> interrupt_{false};
  // Open streams; shared with each stream's close callback, which may run after the service
  // is gone (a connection outliving it at exit).
  std::shared_ptr<std::atomic<std::size_t>> streams_ =
      std::make_shared<std::atomic<std::size_t>>(0);
  // Recursive: the stepper holds it over a round of commands (one transaction, one disk sync
  // for all of them) and the commands' own calls take it again.
  std::recursive_mutex store_m_;
  std::unique_ptr<StateStore> store_;
  std::shared_ptr<Recovery> recovery_;  // since the start; its totals logged once all are back
  // A command applied in a round and stored, answered once the round's transaction commits
  // (answer) or refused if it does not (refuse).
  struct Uncommitted {
    std::function<void()> answer;
    std::function<void(const std::string& why)> refuse;
  };
  RenderWorker renderer_;
  // Steppers stepping a session right now: campaign threads wait while any is.
  std::atomic<int> stepping_{0};
  std::filesystem::path temp_campaign_dir_;  // removed at exit
  std::unique_ptr<Campaigns> campaigns_;
};

}  // namespace tubeguard::server
