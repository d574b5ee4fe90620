// The service's side of the state database (state.hpp): what it stores as sessions change, and
// how it brings them back at start.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "api/replay.hpp"
#include "server/log.hpp"
#include "server/service.hpp"
#include "server/service_parts.hpp"

namespace tubeguard::server {

using nlohmann::json;

struct Service::Recovery {
  double t0 = now_s();
  double told = t0;  // when on_recovering was last called
  long running = 0, ended = 0, dropped = 0, lost = 0, damaged = 0, steps = 0, commands = 0;
};

void Service::store_session(Entry& e, const json& doc, bool run) {
  // Stored before anyone can see it: its commands are stored after it, and its creation is
  // answered only once it would come back after a crash.
  const double created =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  try {
    std::lock_guard l(store_m_);
    store_->put_session(e.id, e.live->scenario().name, text(doc),
                        text(api::pace_json(e.live->pace())), created, run);
  } catch (const StoreError& ex) {
    log::error("cannot store a session", {{"session", e.id}, {"error", ex.what()}});
    throw HttpError{503, "unavailable", "the session could not be stored", ""};
  }
  e.kept = true;
}

void Service::keep_command(Entry& e, long seq, long k, const json& cmd, const std::string& key) {
  std::lock_guard l(store_m_);
  store_->append_command(e.live->id(), seq, k, text(cmd), key);
}

std::optional<Service::EndRecord> Service::end_record(Entry& e) {
  if (!e.kept || e.end_kept || !e.live) return std::nullopt;
  e.end_kept = true;
  const api::LiveSession& live = *e.live;
  return EndRecord{live.id(),
                   api::state_name(live.state()),
                   text(live.result()),
                   text(live.describe()),
                   text(live.commands()),
                   live.k()};
}

void Service::keep_end(const EndRecord& r) {
  try {
    std::lock_guard l(store_m_);
    store_->put_result(r.id, r.state, r.k, r.result, r.description, r.commands);
  } catch (const StoreError& ex) {
    // It is still replayed after a restart, from its document and commands, to the same end.
    log::error("cannot store the end of a session", {{"session", r.id}, {"error", ex.what()}});
  }
}

void Service::keep_progress(const std::vector<std::shared_ptr<Entry>>& entries) {
  if (!store_) return;
  std::vector<std::pair<std::string, long>> moved;
  for (const auto& e : entries) {
    if (!e->kept || e->end_kept || !e->live) continue;
    std::lock_guard lock(e->m);
    if (e->live->k() == e->kept_k) continue;
    e->kept_k = e->live->k();
    moved.emplace_back(e->live->id(), e->kept_k);
  }
  if (moved.empty()) return;
  std::lock_guard l(store_m_);
  try {
    store_->begin();  // one transaction, one disk sync, for every session
    for (const auto& [id, k] : moved) store_->set_progress(id, k);
    store_->commit();
  } catch (const StoreError& ex) {
    store_->rollback();
    log::error("cannot store the steps reached", {{"error", ex.what()}});
  }
}

bool Service::forget(const std::string& id) {
  try {
    std::lock_guard l(store_m_);
    store_->delete_session(id);
    return true;
  } catch (const StoreError& ex) {
    log::error("cannot delete a stored session", {{"session", id}, {"error", ex.what()}});
    return false;
  }
}

// ---- Recovery ---------------------------------------------------------------------------------

namespace {

// The furthest a stored session can have gone: its document's steps or, open-ended, what
// --max-run-work allows a run at its horizon; `said` names it for a message.
struct Limit {
  long steps = 0;
  std::string said;
};

Limit step_limit(const api::Scenario& sc, double max_work) {
  if (sc.steps > 0) return {sc.steps, "the run's " + std::to_string(sc.steps) + " steps"};
  if (max_work <= 0.0) return {std::numeric_limits<long>::max(), "any bound"};  // none set
  const int horizon = std::max(1, sc.run.controller.horizon);
  const long steps = static_cast<long>(max_work / horizon);
  return {steps, "the " + std::to_string(steps) +
                     " steps that --max-run-work allows an open-ended session at horizon " +
                     std::to_string(horizon)};
}

// What of a stored session is replayed: the commands that fit, from the first, to `target`;
// what is not, as the entries of its "recovery"'s "lost" and, if it cannot go on, why.
struct Plan {
  std::vector<api::LoggedCommand> commands;
  long target = 0;
  bool rows_sound = true;         // progress and commands as stored: replayed to the progress
  bool commands_complete = true;  // none lost: the pending steps of the last are known
  json lost = json::array();
  std::string failure;  // empty: it goes on

  void lose(json entry, bool fatal = true) {
    if (fatal) failure += (failure.empty() ? "" : "; ") + entry.value("reason", std::string());
    lost.push_back(std::move(entry));
  }
};

json seqs(const std::vector<StoredCommand>& commands, std::size_t from = 0) {
  json out = json::array();
  for (std::size_t i = from; i < commands.size(); ++i) out.push_back(commands[i].seq);
  return out;
}

// Why stored command i cannot be replayed after those before it (empty if it can); its
// command object in `parsed`.
std::string misfit(const StoredCommand& c, std::size_t i, long previous_k, const Limit& limit,
                   json& parsed) {
  const std::string at =
      "command " + std::to_string(c.seq) + " is stored at k = " + std::to_string(c.k);
  if (c.seq != static_cast<long>(i))
    return "command " + std::to_string(i) + " is missing (the next stored is seq " +
           std::to_string(c.seq) + ")";
  if (c.k < 0) return at + ", before the start";
  if (c.k < previous_k)
    return at + ", before the k = " + std::to_string(previous_k) + " of the one before it";
  if (c.k > limit.steps) return at + ", beyond " + limit.said;
  parsed = json::parse(c.command, nullptr, false);
  if (parsed.is_discarded()) return "command " + std::to_string(c.seq) + " is not JSON text";
  return "";
}

void take_commands(const StoredSession& s, const Limit& limit, Plan& p) {
  long previous_k = 0;
  for (std::size_t i = 0; i < s.commands.size(); ++i) {
    const StoredCommand& c = s.commands[i];
    json cmd;
    const std::string why = misfit(c, i, previous_k, limit, cmd);
    if (!why.empty()) {
      const std::size_t after = s.commands.size() - i - 1;
      p.lose({{"what", "commands"},
              {"seq", seqs(s.commands, i)},
              {"reason",
               why + (after ? "; it and the " + std::to_string(after) + " after it are not replayed"
                            : "; it is not replayed")}});
      p.rows_sound = p.commands_complete = false;
      return;
    }
    p.commands.push_back({c.seq, c.k, std::move(cmd)});
    previous_k = c.k;
  }
}

void check_progress(const StoredSession& s, const Limit& limit, Plan& p) {
  const std::string n = std::to_string(s.progress);
  std::string why;
  if (s.progress < 0) why = "the stored step reached, " + n + ", is negative";
  if (s.progress > limit.steps) why = "the stored step reached, " + n + ", is beyond " + limit.said;
  if (why.empty()) return;
  p.lose({{"what", "progress"}, {"k", s.progress}, {"reason", why}});
  p.rows_sound = false;
}

constexpr const char* kAfterDamage = "stored after a damaged frame of the state database's WAL";

void wal_losses(const StoredSession& s, Plan& p) {
  if (!s.lost_commands.empty()) {
    p.lose({{"what", "commands"},
            {"seq", seqs(s.lost_commands)},
            {"reason", std::to_string(s.lost_commands.size()) +
                           (s.lost_commands.size() == 1 ? " acknowledged command was "
                                                        : " acknowledged commands were ") +
                           kAfterDamage + ", which SQLite drops: lost"}});
    p.commands_complete = false;
  }
  if (s.lost_progress >= 0 && s.lost_progress > s.progress)
    p.lose(
        {{"what", "progress"},
         {"k", s.lost_progress},
         {"reason", "the step reached, " + std::to_string(s.lost_progress) + ", was " +
                        kAfterDamage + "; replayed to " + std::to_string(s.progress) + " instead"}},
        false);  // the same steps, from where the database says
}

// Checks every stored row of a session against the run's bounds before anything is replayed:
// a stored progress or command beyond them would have the replay run without end.
Plan plan(const StoredSession& s, const Limit& limit) {
  Plan p;
  take_commands(s, limit, p);
  check_progress(s, limit, p);
  wal_losses(s, p);
  // Unsound rows: only as far as the commands that fit say it had gone.
  p.target = p.rows_sound ? s.progress : (p.commands.empty() ? 0 : p.commands.back().k);
  return p;
}

}  // namespace

void Service::recover() {
  Recovery r;
  const std::vector<StoredSession> stored = store_->load();
  log_wal_damage(stored);
  for (const StoredSession& s : stored) {
    if (s.run && s.stored_state() == api::State::running) {
      // Its client's request ended with the old process: no one waits for this result.
      if (forget(s.id)) log::info("unfinished run dropped", {{"session", s.id}});
      ++r.dropped;
      continue;
    }
    std::shared_ptr<Entry> e;
    try {
      if (s.vanished) {
        e = recover_vanished(s, r);
      } else if (s.stored_state() != api::State::running) {
        e = recover_ended(s);
        ++r.ended;
      } else {
        e = recover_running(s, r);
      }
      e->kept = true;
    } catch (const std::exception& ex) {
      // Left in the database: a later version may read it again.
      log::error("session not recovered", {{"session", s.id}, {"error", ex.what()}});
      ++r.lost;
      continue;
    }
    if (e->live) e->stepper = pick_stepper(*e->live);
    sessions_[s.id] = e;
    if (e->run) runs_.push_back(s.id);
  }
  log::info("sessions recovered", {{"state_db", store_->path().string()},
                                   {"sessions", r.running + r.ended},
                                   {"running", r.running},
                                   {"ended", r.ended},
                                   {"damaged", r.damaged},
                                   {"runs_dropped", r.dropped},
                                   {"not_recovered", r.lost},
                                   {"replayed_steps", r.steps},
                                   {"replayed_commands", r.commands},
                                   {"replay_ms", std::round((now_s() - r.t0) * 1000.0)}});
}

void Service::log_wal_damage(const std::vector<StoredSession>& stored) {
  const auto& d = store_->wal_damage();
  if (!d) return;
  json sessions = json::array();
  for (const StoredSession& s : stored)
    if (s.vanished || !s.lost_commands.empty() ||
        (s.lost_progress >= 0 && s.lost_progress > s.progress))
      sessions.push_back(s.id);
  log::error("state database WAL damaged: what was committed after its first bad frame is lost",
             {{"wal_frames", d->frames},
              {"first_bad_frame", d->first_bad_frame},
              {"kept_commits", d->kept_commits},
              {"lost_commits", d->lost_commits},
              {"unreadable_frames", d->unreadable},
              {"sessions", sessions},
              {"wal_copy", store_->wal_copy().string()}});
}

std::shared_ptr<Service::Entry> Service::recover_ended(const StoredSession& s) {
  auto e = std::make_shared<Entry>();
  e->id = s.id;
  e->run = s.run;
  e->ended =
      std::make_unique<Entry::Ended>(Entry::Ended{json::parse(s.result), json::parse(s.log)});
  json d = json::parse(s.description);
  if (d.contains("samples") && d["samples"].is_object()) {
    d["samples"]["dropped"] =
        d["samples"].value("dropped", 0L) + d["samples"].value("retained", 0L);  // not kept
    d["samples"]["retained"] = 0;
  }
  e->snapshot = text(d);
  e->state = s.stored_state();
  e->end_kept = true;
  for (const StoredCommand& c : s.commands)
    e->remember(c.key, c.seq, options_.max_idempotency_keys);
  return e;
}

namespace {

// Replays what `p` keeps of a stored session; a command the session refuses stops it there.
void replay_plan(api::LiveSession& live, const StoredSession& s, Plan& p,
                 const std::function<void(const std::string&)>& on_recovering, double& told) {
  try {
    api::replay(live, p.commands, p.target, [&](long k) {
      if (!on_recovering || now_s() - told < 5.0) return;
      told = now_s();
      on_recovering("replaying session " + s.id + ": step " + std::to_string(k) + " of " +
                    std::to_string(p.target));
    });
    // A step command answered before the crash said where its steps ended, and the progress
    // stored may lag it: its steps, all determined unless a command was lost, are run now.
    if (p.commands_complete)
      while (live.pending_steps() > 0 && live.run_pending_step()) {
      }
  } catch (const api::ReplayError& ex) {
    p.lose({{"what", "commands"},
            {"seq", seqs(s.commands, live.commands().size())},
            {"reason", std::string(ex.what())}});
  }
}

}  // namespace

std::shared_ptr<Service::Entry> Service::recover_running(const StoredSession& s, Recovery& r) {
  auto e = make_entry(s.id, json::parse(s.document), false);
  api::LiveSession& live = *e->live;
  Plan p = plan(s, step_limit(live.scenario(), options_.max_run_work));
  replay_plan(live, s, p, options_.on_recovering, r.told);
  const std::size_t replayed = live.commands().size();
  for (std::size_t i = 0; i < replayed && i < s.commands.size(); ++i)
    e->remember(s.commands[i].key, s.commands[i].seq, options_.max_idempotency_keys);
  r.steps += live.k();
  r.commands += static_cast<long>(replayed);
  live.set_recovery(
      {{"replayed_steps", live.k()}, {"commands_replayed", replayed}, {"lost", p.lost}});
  if (!p.failure.empty()) {
    // Shown as failed where it stopped, so that it can be looked at and deleted.
    ++r.damaged;
    log::error("session not recovered as stored",
               {{"session", s.id}, {"error", p.failure}, {"lost", p.lost}});
    live.fail("cannot be recovered after a restart: " + p.failure);
  } else if (!p.lost.empty()) {
    log::warning("session recovered with losses", {{"session", s.id}, {"lost", p.lost}});
  }
  e->kept_k = s.progress;
  return settle(e, r);
}

// One that a damaged WAL took whole, its document read back from the dropped frames: shown
// failed, with what was lost, and stored again.
std::shared_ptr<Service::Entry> Service::recover_vanished(const StoredSession& s, Recovery& r) {
  if (json::parse(s.document, nullptr, false).is_discarded())
    throw std::runtime_error(std::string("it was ") + kAfterDamage +
                             ", and its document cannot be read back from there");
  auto e = make_entry(s.id, json::parse(s.document), s.run);
  Plan p;
  p.lose({{"what", "session"},
          {"reason", std::string("the session was ") + kAfterDamage +
                         ", which SQLite drops; its document was read back from there"}});
  wal_losses(s, p);
  e->live->set_recovery({{"replayed_steps", 0}, {"commands_replayed", 0}, {"lost", p.lost}});
  ++r.damaged;
  log::error("session not recovered as stored",
             {{"session", s.id}, {"error", p.failure}, {"lost", p.lost}});
  e->live->fail("cannot be recovered after a restart: " + p.failure);
  {
    std::lock_guard l(store_m_);
    store_->put_session(s.id, s.name, s.document, s.pace, s.created, s.run);
  }
  return settle(e, r);
}

// Publishes a recovered session's events from now on and, if it has ended, stores its end.
std::shared_ptr<Service::Entry> Service::settle(const std::shared_ptr<Entry>& e, Recovery& r) {
  watch(*e);
  const auto st = e->live->state();
  if (st == api::State::finished || st == api::State::failed) {
    e->kept = true;
    if (auto end = end_record(*e)) keep_end(*end);
    ++r.ended;
  } else {
    ++r.running;
  }
  return e;
}

}  // namespace tubeguard::server
