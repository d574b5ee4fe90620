// Rebuilds a live session from its scenario and command log: a restarted service brings back
// every session this way, since stepping the same document with the same commands at the same
// steps gives the same samples, bit for bit.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "api/error.hpp"
#include "api/live.hpp"

namespace tubeguard::api {

// One command as it took effect: `k` is the session's step when it was applied (k() before
// command()), not the k of its answer, which for an attack is the step it starts at.
struct LoggedCommand {
  long seq = 0;
  long k = 0;
  nlohmann::json command;
};

// The commands of a command log's entries ({seq, k, t, command, answer}: LiveSession::commands(),
// a record's "commands"), in order, each at a step where it takes the effect it took; throws
// ScenarioError naming `path`[i] for an entry that is not one. An entry's k is its answer's,
// which for an attack starting later is its start step, not the step it was given at: each k
// is brought back to at most the next command's, so that the steps never go back (an attack
// given at any step up to its start is the same attack).
std::vector<LoggedCommand> logged_commands(const nlohmann::json& log, const std::string& path);

// The log does not fit the session: a gap in seq, a step that goes back or lies beyond the
// end of the run, or a command the session now refuses (a document or engine that changed).
class ReplayError : public Error {
 public:
  explicit ReplayError(const std::string& message)
      : Error(ErrorKind::mismatch, "", message, message) {}
};

struct ReplayStats {
  long steps = 0;     // steps run
  long commands = 0;  // commands applied
};

// Brings `live`, freshly made from its scenario (k = 0, no commands) or restored from a
// checkpoint, to step `target`: steps up to each command's k, applies it, and steps on to
// `target` (or to the end of the run, whichever comes first). Steps asked for by a step command are
// run as the server runs them (run_pending_step), so their answer in the log is the same; any left
// at `target` stay pending for the caller to run. A paused session is stepped too: the steps it had
// reached were explicit ones. What the commands leave (pace, pause, acknowledged alarms) is the
// session's state afterwards. A step that throws fails the session, as in the server, but for an
// interrupted solve (engine::Interrupted, a shutdown), which is thrown on. It starts from where
// `live` is: one restored from a checkpoint takes the commands after it. Uses only
// LiveSession's public interface; on_event, if set, sees every replayed event. `progress`, if
// given, is called with k every 1000 steps (a long replay can say that it is alive).
// An external plant's session steps on `exchanges` (k = 0, 1, ...: its measurements and misses,
// as measure() and miss() took them), and stops where they end.
ReplayStats replay(LiveSession& live, const std::vector<LoggedCommand>& log, long target,
                   const std::function<void(long k)>& progress = {},
                   const std::vector<Exchange>* exchanges = nullptr);

}  // namespace tubeguard::api
