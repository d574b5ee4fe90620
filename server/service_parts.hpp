// The service's private types, shared by the files that implement it: service.cpp (the
// registry), stepper.cpp, store.cpp (the state database), routes.cpp (the table and dispatch),
// session_routes.cpp, output_routes.cpp, streams.cpp and metrics.cpp. Not an interface.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <initializer_list>
#include <iterator>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

#include "api/json_text.hpp"
#include "api/live.hpp"
#include "server/errors.hpp"
#include "server/service.hpp"

namespace tubeguard::report {
struct ReportOptions;
}

namespace tubeguard::server {

inline double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

inline double now_ms() { return now_s() * 1000.0; }

// Every body the service writes goes through here: text that is not UTF-8 becomes U+FFFD
// instead of an exception, so no client input can make serialising a reply fail.
inline std::string text(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

// Client text quoted back in a message: UTF-8 without control characters, and bounded.
inline std::string echo(std::string_view s, std::size_t max = 1024) {
  return api::safe_excerpt(s, max);
}

// Upper bounds of the solve-time histogram, in seconds.
inline constexpr double kSolveBuckets[] = {0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.5};

struct Service::Metrics {
  std::atomic<long> steps{0}, alarms{0}, missed{0};
  std::mutex m;
  long solve_count = 0;
  double solve_sum = 0.0;
  long buckets[std::size(kSolveBuckets)] = {};
  // Keyed by route pattern (from the table, or "unknown") and status: a bounded set.
  std::map<std::pair<std::string, int>, long> requests;

  void solve(double seconds);
  void request(const std::string& route, int status);
};

struct Service::Stepper {
  int index = 0;
  std::mutex m;  // guards tasks
  std::condition_variable cv;
  std::deque<Task> tasks;
  // This stepper's round only; it alone touches these.
  std::vector<Uncommitted> uncommitted;
  double progress_kept = 0.0;  // when the steps reached were last stored
  // The sessions pinned to it still to bring back after a start, one a round (only it touches
  // this once it runs).
  std::deque<std::pair<std::shared_ptr<Entry>, std::shared_ptr<Recovering>>> recovering;
  std::thread thread;
};

struct Service::Entry {
  std::string id;
  int stepper = 0;  // the one that runs it, for its whole life
  std::mutex m;     // guards live
  std::unique_ptr<api::LiveSession> live;
  double next_due = 0.0;
  std::mutex snap_m;     // guards snapshot and state
  std::string snapshot;  // describe(), refreshed after every step, read without waiting on m
  api::State state = api::State::running;  // the snapshot's, so that no one parses it for it
  std::mutex subs_m;
  std::vector<std::pair<std::shared_ptr<EventStream>, long>> subs;  // stream, every
  std::optional<Reply> run_reply;   // POST /v1/runs waits for the run to finish
  std::optional<Reply> step_reply;  // a step command waits for its steps
  bool run = false;                 // made by POST /v1/runs
  bool alarm_logged = false;        // since the last ack_alarm: alarms come in bursts
  bool kept = false;                // in the state database
  bool end_kept = false;            // its end too
  long kept_k = 0;                  // the step reached, as last stored
  // Being brought back after a start (Service::recover_next): not stepped or stored, and only
  // its description is served (state "recovering").
  std::atomic<bool> recovering{false};
  // What the state database holds of it (the stepper's alone): samples and history rows up to
  // these steps, and its last two checkpoints (k -1: none).
  long rows_kept = 0, history_kept = 0;
  StoredCheckpoint newest{-1, 0, 0}, previous{-1, 0, 0};
  bool checkpoint_refused = false;  // one was too large: said once
  // Idempotency-Key -> the seq of the command it applied, the newest `bound` of them (under m).
  std::map<std::string, long> keys;
  std::deque<std::string> key_order;
  void remember(const std::string& key, long seq, std::size_t bound) {
    if (key.empty() || !keys.emplace(key, seq).second) return;
    key_order.push_back(key);
    while (key_order.size() > bound) {
      keys.erase(key_order.front());
      key_order.pop_front();
    }
  }
  // A session that had ended before the server restarted comes back as it was shown then,
  // without being run again: `live` is null, `snapshot` is its description, and its samples
  // are not kept.
  struct Ended {
    nlohmann::json result, log;
  };
  std::unique_ptr<Ended> ended;

  void refresh() {
    if (!live) return;
    std::string s = text(live->describe());
    const api::State st = live->state();
    std::lock_guard lock(snap_m);
    snapshot = std::move(s);
    state = st;
  }
  std::string current_snapshot() {
    std::lock_guard lock(snap_m);
    return snapshot;
  }
  api::State current_state() {
    std::lock_guard lock(snap_m);
    return state;
  }
  bool finished() { return current_state() == api::State::finished; }
  void publish(const api::LiveEvent& event);  // streams.cpp
  void close_streams();
};

struct Service::Call {
  Request& req;
  Reply reply;
  std::vector<std::string> parts{};
  std::map<std::string, std::string> query{};
  std::string label = "unknown";   // the route's pattern once matched: the metric label
  std::shared_ptr<Entry> entry{};  // for /v1/sessions/{id}/...
  std::string session{};           // the id named in the path, for the log
  bool head = false;               // answered as GET without a body (the connection drops it)
};

struct Service::Routes {
  using Handler = void (*)(Service&, Call&);
  struct Row {
    const char* method;
    const char* pattern;  // segments; {id} is a session's (or a campaign's) id
    Handler handler;
    bool open;                                // answered without the token (health checks)
    std::initializer_list<const char*> keys;  // query parameters taken
    bool any_keys;                            // the handler checks the query itself
  };

  // One row per operation of api/openapi.yaml (routes.cpp).
  static const Row* table(std::size_t& n);
  static bool matches(const char* pattern, const std::vector<std::string>& parts);
  // The row for the request's method, or null; `allow` gets the methods of every row whose
  // pattern matches (empty: no such path).
  static const Row* match(Call& c, const std::string& method, std::string& allow);
  static void check_token(const Service& s, Call& c, const Row* row);
  static void take_query(Call& c, const Row& row);

  // routes.cpp
  static void health(Service& s, Call& c);
  static void openapi(Service& s, Call& c);
  // metrics.cpp
  static void metrics(Service& s, Call& c);
  // session_routes.cpp
  static void create_run(Service& s, Call& c);
  static void list_sessions(Service& s, Call& c);
  static void create_session(Service& s, Call& c);
  static void get_session(Service& s, Call& c);
  static void delete_session(Service& s, Call& c);
  static void list_commands(Service& s, Call& c);
  static void command(Service& s, Call& c);
  static void result(Service& s, Call& c);
  static void alarms(Service& s, Call& c);
  // output_routes.cpp
  static void samples(Service& s, Call& c);
  static void plot(Service& s, Call& c);
  static RenderWorker::Job plot_job(Service& s, api::Trace trace,
                                    const report::ReportOptions& options, const Reply& reply,
                                    const std::string& label);
  // streams.cpp
  static void stream(Service& s, Call& c);
  // campaign_routes.cpp
  static void list_campaigns(Service& s, Call& c);
  static void create_campaign(Service& s, Call& c);
  static void get_campaign(Service& s, Call& c);
  static void delete_campaign(Service& s, Call& c);
  static void campaign_runs_csv(Service& s, Call& c);
  static void campaign_summary_csv(Service& s, Call& c);
  static void campaign_summary_json(Service& s, Call& c);
  static void campaign_figure(Service& s, Call& c);

  // A command on the stepper (session_routes.cpp).
  // `key`: its Idempotency-Key, or empty.
  static void run_command(Service& s, const std::shared_ptr<Entry>& e, const nlohmann::json& cmd,
                          const std::string& key, Reply reply, const std::string& label);
  static void apply_command(Service& s, const std::shared_ptr<Entry>& e,
                            std::unique_lock<std::mutex>& lock, const nlohmann::json& cmd,
                            const std::string& key, Reply& reply, const std::string& label);
  static bool keep_command(Service& s, Entry& e, std::unique_lock<std::mutex>& lock,
                           const nlohmann::json& answer, long k, const nlohmann::json& cmd,
                           const std::string& key, const Reply& reply, const std::string& label);
  // Answers a command whose key applied one before with that one's answer, once committed;
  // false if the key is not known. Under e->m.
  static bool repeat(Service& s, const std::shared_ptr<Entry>& e, const nlohmann::json& cmd,
                     const std::string& key, const Reply& reply, const std::string& label);
  static Uncommitted answer_on_commit(Service& s, const std::shared_ptr<Entry>& e,
                                      const Reply& reply, const nlohmann::json& answer,
                                      const std::string& label, bool step);
};

// The request's Idempotency-Key: empty, or 1 to 255 visible ASCII characters (400 otherwise).
std::string idempotency_key(const Request& req);
// The request body as JSON: application/json and not empty (HttpError otherwise); a syntax
// error is 400, a duplicate key 422 at its path (routes.cpp).
nlohmann::json parse_body(const Request& req);
// An integer query parameter from lo to hi, or `fallback` when absent (422 otherwise).
long query_long(const std::map<std::string, std::string>& q, const char* key, long fallback,
                long lo, long hi);
// The samples of a session that ended before a restart.
HttpError not_kept();

}  // namespace tubeguard::server
