// A live session: one closed-loop run that a server steps over time and that takes commands
// (attacks, parameter changes, pause, step, pace) at definite steps, so that a run with live
// commands can be replayed exactly. Transport-free and single-threaded: the server decides
// who steps it and when, and guards it with a lock.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <span>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "api/error.hpp"
#include "api/result.hpp"
#include "api/scenario.hpp"
#include "api/trace.hpp"
#include "engine/session.hpp"

namespace tubeguard::api {

// A command that the session's state does not allow (HTTP 409).
class StateError : public Error {
 public:
  explicit StateError(const std::string& message) : Error(ErrorKind::state, "", message, message) {}
};

// A measurement of an external plant for another step than the one expected (HTTP 409, with
// expected_k in its body).
class StepError : public StateError {
 public:
  StepError(const std::string& message, long expected) : StateError(message), expected_(expected) {}
  long expected_k() const { return expected_; }

 private:
  long expected_;
};

// A bound of LiveOptions that a command (or the document) would exceed (HTTP 409 "limit").
// what() is the message alone; path() names the field, e.g. "profile.values", or is "".
class LimitError : public Error {
 public:
  LimitError(std::string path, const std::string& message)
      : Error(ErrorKind::limit, std::move(path), message, message) {}
};

// The last `capacity` samples, packed as doubles (about 230 bytes a step for the tanks), so that
// an hour at 10 Hz of hundreds of sessions fits in memory.
class SampleStore {
 public:
  // detectors: the run's watching detectors, three values each.
  SampleStore(const engine::Dims& dims, std::size_t capacity, int detectors = 0);
  void push(const engine::Sample& s);
  std::size_t size() const { return size_; }
  long dropped() const { return dropped_; }
  // The i-th retained sample, oldest first.
  engine::Sample at(std::size_t i) const;
  // Index of the first retained sample with k >= k0.
  std::size_t lower_bound(long k0) const;
  // Values a row holds (engine::sample_fields in order, k first, then three per detector).
  int width() const { return width_; }
  // The retained rows with k >= from, oldest first, appended to out (width() values each);
  // returns the first one's k (from when there is none).
  long rows(long from, std::vector<double>& out) const;
  // Holds `rows` (whole rows of consecutive steps, at most the capacity) and no other, after
  // `dropped` that are not kept.
  void restore(std::span<const double> rows, long dropped);

 private:
  engine::Dims dims_;
  int detectors_, width_;
  std::size_t capacity_, head_ = 0, size_ = 0;
  long dropped_ = 0;
  std::vector<double> data_;
};

// One sample as the samples endpoint and the stream show it: the JSON fields of
// engine::sample_fields, keyed by name, and "detectors": {NAME: {statistic, level, alarm}} when
// the run has watching detectors (`detectors` names them, in order).
nlohmann::json sample_json(const engine::Sample& s, const std::vector<std::string>& detectors = {});

enum class State { running, paused, finished, failed };
const char* state_name(State s);

// What a live dashboard is told, one type per event of the stream (named by event_name, its
// data event_data). The references are the session's, valid during the call that tells them.
struct SampleEvent {  // "sample": a step's sample_json
  const engine::Sample& sample;
  const engine::RunConfig& run;  // its watching detectors name the readings
};
struct AlarmEvent {  // "alarm": the detector raised one at this step
  long k;
  double t;
  double statistic;
};
struct CommandEvent {  // "command": the entry the command log took, {seq, k, t, command, answer}
  const nlohmann::json& entry;
};
struct StateEvent {  // "state": the state the session went to, at this step
  State state;
  long k;
  double t;
};
using LiveEvent = std::variant<SampleEvent, AlarmEvent, CommandEvent, StateEvent>;
const char* event_name(const LiveEvent& event);
nlohmann::json event_data(const LiveEvent& event);

struct LiveOptions {
  std::size_t max_samples = 36'000;  // one hour at 10 Hz
  // What one session may hold, so that commands cannot grow it without end (LimitError):
  std::size_t max_commands = 10'000;        // entries of the command log
  std::size_t max_attacks = 64;             // the document's attacks plus those of commands
  std::size_t max_series_values = 100'000;  // values of all series profiles together
  // Ceilings on every solve, whatever the document asks: the session solves with the smaller of
  // these and controller.solver's max_cpu_time and max_iter. A solve stopped by this time limit
  // (when the document asked for more) fails the session.
  double solver_max_seconds = 1.0;
  int solver_max_iter = 1000;
  // The bytes of an external session's record (its exchanges, packed): it finishes when full.
  std::size_t max_record_bytes = 16u << 20;
};

class LiveSession {
 public:
  LiveSession(std::string id, Scenario scenario, engine::Session::Clock clock,
              LiveOptions options = {});

  const std::string& id() const { return id_; }
  const Scenario& scenario() const { return scenario_; }
  State state() const { return state_; }
  const Pace& pace() const { return pace_; }
  long k() const { return session_.k(); }
  double t() const { return session_.t(); }
  double dt() const { return scenario_.run.plant.dt; }
  // Whether the server's pacer should step it (an external plant paces itself).
  bool paced() const {
    return state_ == State::running && pace_.kind != Pace::manual && !external();
  }

  // ---- A plant outside the process (api/external.hpp, live_external.cpp) ----
  bool external() const { return scenario_.external.has_value(); }
  // The step the plant's next measurement is for.
  long expected_k() const { return k(); }
  // One exchange, {"k", "y", "x_true"?}: runs step k on the measurement and answers with
  // {"k", "u", "alarm", "statistic", "response", "missed"}, u the input to apply. The last k
  // again answers the same (nothing is run); another k throws StepError; an invalid field
  // ScenarioError; a session that is not external or not running StateError. A step's failure
  // is the session's, as in step().
  nlohmann::json measure(const nlohmann::json& msg);
  // The plant's deadline passed: records step k as missed (the safe input, else the last input
  // held) and says whether it did: not before the first measurement, once the session waits
  // (max_missed misses in a row: stalled()) or once it is not running.
  bool miss();
  long missed() const { return missed_; }
  long consecutive_missed() const { return consecutive_missed_; }
  bool stalled() const {
    return external() && consecutive_missed_ >= scenario_.external->max_missed;
  }
  // The input the plant should apply now: the last answer's, or the one held by a miss.
  const std::vector<double>& current_input() const { return current_input_; }
  // The exchanges as rows of exchange_width() values (k, missed, y, x_true, u; NaN where a miss
  // has no y or the plant told no x_true), those with k >= from appended to out; returns the
  // first one's k (from when there is none).
  long exchange_rows(long from, std::vector<double>& out) const;
  int exchange_width() const;
  engine::Dims plant_dims() const { return session_.plant().dims(); }
  // The exchanges of rows written by exchange_rows, for a plant of `dims`.
  static std::vector<Exchange> exchanges_of_rows(std::span<const double> rows,
                                                 const engine::Dims& dims);
  // The exchanges so far, k = 0, 1, ... (empty for a simulated plant).
  const std::vector<Exchange>& exchanges() const { return exchanges_; }
  // The record of the experiment: `document`, the scenario as it was sent, the command log and
  // the exchanges (api::record_json writes it).
  Record record(const nlohmann::json& document) const;
  // describe()'s "external": the step expected, the misses, the input in force, the record.
  nlohmann::json external_json() const;

  // Runs one step (the pacer). Finishes the session at its duration. A step whose numbers
  // become non-finite fails the session and throws engine::NonFinite; an interrupted one throws
  // engine::Interrupted and records nothing (the session is not to be stepped again).
  const engine::Sample& step();
  // Steps asked for by a step command and not yet run; run_pending_step() runs one of them
  // and says whether it did.
  long pending_steps() const { return pending_steps_; }
  bool run_pending_step();
  // The answer of the last step command, complete once pending_steps() is 0.
  nlohmann::json step_answer() const;

  // Applies one command and answers with its effect; throws ScenarioError (invalid field,
  // HTTP 422), StateError or LimitError (HTTP 409). A command that throws has no effect.
  nlohmann::json command(const nlohmann::json& cmd);
  // Ends the session as failed: its result says why and is not ok; a step command that was
  // running ends where the session stopped.
  void fail(const std::string& why);
  // While *flag is true, a solve stops within one Ipopt iteration and the step throws
  // engine::Interrupted (a prompt shutdown). The flag must outlive the session; null: none.
  void set_interrupt(const std::atomic<bool>* flag) { session_.set_interrupt(flag); }

  // What a restart did to bring it back, shown as describe()'s "recovery": {"replayed_steps",
  // "commands_replayed", "lost": [...]} (the server's; null, the default: not shown).
  void set_recovery(nlohmann::json recovery) { recovery_ = std::move(recovery); }

  // ---- Checkpoints (kept by server/store.cpp) ----
  // The step, the engine's first history step and the commands applied, of a checkpoint.
  struct CheckpointInfo {
    long k = 0, history_from = 0, commands = 0;
  };
  // Everything the session's future depends on (engine::Session::save, the command log, the
  // state, pace and step command under way, the result so far) but its retained samples and
  // the engine's clean history, which sample_rows() and history_rows() give as rows to keep
  // beside it. Empty when there is nothing to carry on: a session that ended, or whose step
  // was interrupted.
  std::vector<unsigned char> checkpoint() const;
  // What checkpoint() wrote at its start; throws engine::CheckpointError if damaged.
  static CheckpointInfo checkpoint_info(std::span<const unsigned char> bytes);
  long sample_rows(long from, std::vector<double>& out) const { return samples_.rows(from, out); }
  long history_rows(long from, std::vector<double>& out) const {
    return session_.history_rows(from, out);
  }
  int sample_width() const { return samples_.width(); }
  int history_width() const { return session_.history_width(); }
  // Takes back a checkpoint of a session made from the same scenario and options, with the
  // retained sample rows that end at its step (the last min(k, max_samples), or fewer: the ones
  // before count as dropped) and the history rows of its steps [history_from, k): it then goes
  // on as the checkpointed one would have, its samples, commands and result the same (but for
  // the result's solve times, which count from here). For a session just made; throws
  // engine::CheckpointError on bytes that do not fit, after which it is not to be used.
  void restore(std::span<const unsigned char> bytes, std::span<const double> samples,
               std::span<const double> history);

  nlohmann::json describe() const;
  // The result so far; an external session's also says how many steps it measured and missed.
  nlohmann::json result() const;
  nlohmann::json alarms() const;
  nlohmann::json commands() const { return log_; }
  // Samples with from <= k < to, every `every`-th one.
  nlohmann::json samples_json(long from, long to, long every) const;
  // The same document as text, written row by row: its memory is that of the text, not of a
  // JSON tree of every sample (about 20x more).
  std::string samples_json_text(long from, long to, long every) const;
  std::string samples_csv(long from, long to, long every) const;
  // The retained samples with from <= t <= to as columns, plus one on either side (a plot's
  // lines run to the edges).
  Trace trace(double from, double to) const;

  // Notified of everything a live dashboard shows, as it happens.
  std::function<void(const LiveEvent& event)> on_event;

 private:
  // The commands, one handler each (the table is in command()): each checks its keys, acts, and
  // completes the answer; one that throws has changed nothing.
  void attack_command(const nlohmann::json& cmd, nlohmann::json& answer);
  void stop_attack_command(const nlohmann::json& cmd, nlohmann::json& answer);
  void set_command(const nlohmann::json& cmd, nlohmann::json& answer);
  void pause_command(const nlohmann::json& cmd, nlohmann::json& answer);
  void resume_command(const nlohmann::json& cmd, nlohmann::json& answer);
  void step_command(const nlohmann::json& cmd, nlohmann::json& answer);
  void pace_command(const nlohmann::json& cmd, nlohmann::json& answer);
  void ack_alarm_command(const nlohmann::json& cmd, nlohmann::json& answer);
  void response_command(const nlohmann::json& cmd, nlohmann::json& answer);
  // Refuses an attack the session has no room for, or one that replays values no longer kept.
  void admit(const engine::AttackConfig& attack) const;
  void set_state(State s);
  // What every step records, whatever ran it.
  void took(const engine::Sample& s);
  void record_exchange(const engine::Sample& s, const double* y_received, const double* x_true);
  void close_step_answer();
  void restore_state(engine::ByteReader& r);
  void restore_samples(std::span<const double> rows);
  template <typename F>
  void for_samples(long from, long to, long every, F&& f) const;

  std::string id_;
  LiveOptions options_;
  bool time_capped_ = false;  // the server's time limit is below the document's max_cpu_time
  Scenario scenario_;
  engine::Session session_;
  ResultBuilder result_;
  SampleStore samples_;
  State state_ = State::running;
  Pace pace_;
  std::string failure_;
  nlohmann::json log_ = nlohmann::json::array();
  long unacknowledged_ = 0;
  long pending_steps_ = 0;
  long step_k0_ = 0;
  std::size_t step_log_ = 0;
  bool step_open_ = false;  // a step command's answer is still to be completed
  std::size_t series_values_ = 0;
  nlohmann::json recovery_;
  bool interrupted_ = false;  // a step stopped midway: the engine's state is not to be saved
  // An external plant's: its exchanges, the last answer, the misses.
  std::vector<Exchange> exchanges_;
  std::size_t record_bytes_ = 0;
  nlohmann::json last_answer_;
  std::vector<double> current_input_;
  long missed_ = 0, consecutive_missed_ = 0;
  bool record_full_ = false;
};

}  // namespace tubeguard::api
