// One session as the service holds it: its LiveSession (touched only under `m`, and stepped only
// by the stepper it is pinned to), the snapshot the I/O threads serve without waiting on a step,
// its streams, the replies that wait on it and what the state database holds of it.
#pragma once

#include <atomic>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "api/live.hpp"
#include "server/http.hpp"
#include "server/id.hpp"
#include "server/modbus_driver.hpp"
#include "server/model_memory.hpp"
#include "server/reply.hpp"
#include "server/state.hpp"

namespace tubeguard::server {

struct ServiceOptions;

struct Entry {
  std::string id;
  int stepper = 0;  // the one that runs it, for its whole life
  // Its share of the model memory (api::run_model_bytes), given back when it leaves the
  // registry (SessionRegistry) or, if it never entered it, when it goes.
  ModelMemory::Lease model_memory;
  std::mutex m;  // guards live
  std::unique_ptr<api::LiveSession> live;
  double next_due = 0.0;
  std::mutex snap_m;     // guards snapshot and state
  std::string snapshot;  // describe(), refreshed after every step, read without waiting on m
  api::State state = api::State::running;  // the snapshot's, so that no one parses it for it
  std::mutex subs_m;
  std::vector<std::pair<std::shared_ptr<EventStream>, long>> subs;  // stream, every
  std::optional<Reply> run_reply;       // POST /v1/runs waits for the run to finish
  std::optional<Responder> step_reply;  // a step command waits for its steps
  bool run = false;                     // made by POST /v1/runs
  bool alarm_logged = false;            // since the last ack_alarm: alarms come in bursts
  bool kept = false;                    // in the state database
  bool end_kept = false;                // its end too
  long kept_k = 0;                      // the step reached, as last stored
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
  void remember(const std::string& key, long seq, std::size_t bound);
  // A session that had ended before the server restarted comes back as it was shown then,
  // without being run again: `live` is null, `snapshot` is its description, and its samples
  // are not kept.
  struct Ended {
    nlohmann::json result, log;
  };
  std::unique_ptr<Ended> ended;

  // An external plant's (api/external.hpp): the document as sent (its record's), its exchanges
  // stored so far (the stepper's), and the earliest its next measurement may come (rate_m).
  nlohmann::json document;
  // Its Modbus client, when plant.external.modbus says so: stopped (joined) before the entry
  // leaves the registry or the service stops, so that its thread never holds the last reference.
  std::unique_ptr<ModbusDriver> modbus;
  // Joined outside e.m, which its thread's hooks take.
  friend void stop_modbus(Entry& e) {
    std::unique_ptr<ModbusDriver> driver;
    {
      std::lock_guard lock(e.m);
      driver = std::move(e.modbus);
    }
    if (driver) driver->stop();
  }
  double max_rate = 0.0;  // external.max_rate, 0 for a simulated plant; set before it is shared
  long exchanges_kept = 0;
  std::mutex rate_m;
  double rate_next = 0.0;

  void refresh();
  std::string current_snapshot();
  api::State current_state();
  bool finished() { return current_state() == api::State::finished; }
  // Neither ended before a restart nor finished or failed: it holds its stepper.
  bool unfinished();
  void publish(const api::LiveEvent& event);  // to its streams
  void close_streams();
  // Publishes and logs its events from now on.
  void watch();
};

// Makes sessions from scenario documents within the service's bounds: the document is checked on
// the I/O thread that received it, the session made on its stepper (on the main thread and the
// steppers for recovery).
class SessionFactory {
 public:
  SessionFactory(const ServiceOptions& options, const std::atomic<bool>& interrupt)
      : options_(options), interrupt_(interrupt) {}
  // The document checked (api::ScenarioError naming its field), on the thread that received it.
  api::Scenario scenario(const nlohmann::json& doc, bool run) const;
  // The session itself, with its controller's Ipopt objects: on a stepper (or, at start, the
  // main thread), never on an I/O thread.
  std::unique_ptr<api::LiveSession> make_live(const std::string& id, api::Scenario scenario,
                                              bool run) const;
  std::unique_ptr<api::LiveSession> make_live(const std::string& id, const nlohmann::json& doc,
                                              bool run) const {
    return make_live(id, scenario(doc, run), run);
  }
  std::shared_ptr<Entry> make_entry(const std::string& id, const nlohmann::json& doc,
                                    bool run) const;
  // A Modbus target outside the server's allow list (ServiceOptions::modbus_allow) is refused,
  // naming plant.external.modbus.host.
  void check_modbus_allowed(const api::ModbusConfig& m) const;

 private:
  const ServiceOptions& options_;
  const std::atomic<bool>& interrupt_;
};

}  // namespace tubeguard::server
