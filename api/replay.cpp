#include "api/replay.hpp"

#include <algorithm>
#include <string>

namespace tubeguard::api {

namespace {

bool ended(const LiveSession& live) {
  return live.state() == State::finished || live.state() == State::failed;
}

// An external plant's step k as it happened; false when the exchanges end before it.
bool exchange(LiveSession& live, const std::vector<Exchange>& exchanges) {
  const auto k = static_cast<std::size_t>(live.k());
  if (k >= exchanges.size()) return false;
  const Exchange& e = exchanges[k];
  if (e.missed) return live.miss();
  nlohmann::json msg = {{"k", e.k}, {"y", e.y}};
  if (!e.x_true.empty()) msg["x_true"] = e.x_true;
  live.measure(msg);
  return true;
}

// Steps to k, or until the run ends.
void advance(LiveSession& live, long k, ReplayStats& stats,
             const std::function<void(long)>& progress, const std::vector<Exchange>* exchanges) {
  while (live.k() < k && !ended(live)) {
    try {
      if (live.external()) {
        if (!exchanges || !exchange(live, *exchanges)) return;
      } else if (live.pending_steps() > 0) {
        live.run_pending_step();
      } else {
        live.step();
      }
    } catch (const engine::Interrupted&) {
      throw;  // shutting down: the replay is abandoned, not the session failed
    } catch (const std::exception& e) {
      live.fail(e.what());
      return;
    }
    ++stats.steps;
    if (progress && stats.steps % 1000 == 0) progress(live.k());
  }
}

}  // namespace

std::vector<LoggedCommand> logged_commands(const nlohmann::json& log, const std::string& path) {
  if (!log.is_array()) throw ScenarioError(path, "must be an array of command log entries");
  std::vector<LoggedCommand> out;
  for (std::size_t i = 0; i < log.size(); ++i) {
    const nlohmann::json& c = log[i];
    if (!c.is_object() || !c.contains("command") || !c["command"].is_object() || !c.contains("k") ||
        !c["k"].is_number_integer() || c["k"].get<long>() < 0)
      throw ScenarioError(path + "[" + std::to_string(i) + "]",
                          "must be a command log entry {seq, k, command, answer}");
    out.push_back({static_cast<long>(i), c["k"].get<long>(), c["command"]});
  }
  for (std::size_t i = out.size(); i-- > 1;) out[i - 1].k = std::min(out[i - 1].k, out[i].k);
  return out;
}

ReplayStats replay(LiveSession& live, const std::vector<LoggedCommand>& log, long target,
                   const std::function<void(long k)>& progress,
                   const std::vector<Exchange>* exchanges) {
  ReplayStats stats;
  const long start = live.k();
  const long seq0 = static_cast<long>(live.commands().size());
  for (std::size_t i = 0; i < log.size(); ++i) {
    const LoggedCommand& c = log[i];
    const std::string where = "command " + std::to_string(c.seq) + " at k = " + std::to_string(c.k);
    if (c.seq != seq0 + static_cast<long>(i))
      throw ReplayError(where + ": expected seq " + std::to_string(seq0 + static_cast<long>(i)));
    if (c.k < live.k())
      throw ReplayError(where + ": the session is already at k = " + std::to_string(live.k()));
    advance(live, c.k, stats, progress, exchanges);
    if (live.k() != c.k || ended(live))
      throw ReplayError(
          where + ": the session " +
          (ended(live) ? std::string("is ") + state_name(live.state()) : std::string("stopped")) +
          " at k = " + std::to_string(live.k()));
    try {
      live.command(c.command);
    } catch (const ScenarioError& e) {
      throw ReplayError(where + ": refused: " + e.what());
    } catch (const StateError& e) {
      throw ReplayError(where + ": refused: " + e.what());
    } catch (const LimitError& e) {
      throw ReplayError(where + ": refused: " + e.what());
    }
    ++stats.commands;
  }
  advance(live, std::max(target, start), stats, progress, exchanges);
  return stats;
}

}  // namespace tubeguard::api
