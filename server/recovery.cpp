// Start-up recovery: the sessions of the state database brought back, ended ones on the main
// thread and running ones on their steppers.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <stdexcept>

#include "api/paths.hpp"
#include "api/replay.hpp"
#include "server/log.hpp"
#include "server/service.hpp"

namespace tubeguard::server {

using nlohmann::json;

// The totals of a start's recovery, added to by the steppers as they bring sessions back.
struct Service::Recovery {
  std::mutex m;
  double t0 = now_s();
  double told = t0;  // when on_recovering was last called
  long running = 0, ended = 0, dropped = 0, lost = 0, damaged = 0, steps = 0, commands = 0;
  long from_checkpoints = 0;  // restored from a checkpoint rather than replayed from the start
  long pending = 0;           // still to bring back
  // Read on the main thread: the totals are logged under m, which is taken under a session's
  // lock, so the store's may not be taken there (its rounds take sessions' locks under it).
  std::string state_db;
};

// ---- Recovery ---------------------------------------------------------------------------------

namespace {

// The furthest a stored session can have gone: its document's steps or, open-ended, the most
// steps a document may ask for (a live session is not held to --max-run-work, which bounds runs
// to completion); `said` names it for a message.
struct Limit {
  long steps = 0;
  std::string said;
};

Limit step_limit(const api::Scenario& sc) {
  if (sc.steps > 0) return {sc.steps, "the run's " + std::to_string(sc.steps) + " steps"};
  const long steps = api::ParseOptions{}.max_steps;
  return {steps, "the " + std::to_string(steps) + " steps an open-ended session may reach"};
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

// The rows of a running session kept for its stepper, which brings it back.
struct Service::Recovering {
  StoredSession s;
  Plan p;
};

void Service::recover() {
  recovery_ = std::make_shared<Recovery>();
  Recovery& r = *recovery_;
  const std::vector<StoredSession> stored = store_.with([&r](StateStore& db) {
    r.state_db = db.path().string();
    return db.load();
  });
  log_wal_damage(stored);
  for (const StoredSession& s : stored) {
    if (s.run && s.stored_state() == api::State::running) {
      // Its client's request ended with the old process: no one waits for this result.
      if (store_.forget(s.id)) log::info("unfinished run dropped", {{"session", s.id}});
      ++r.dropped;
      continue;
    }
    std::shared_ptr<Entry> e;
    std::shared_ptr<Recovering> rec;
    try {
      if (s.vanished) {
        e = recover_vanished(s, r);
      } else if (s.stored_state() != api::State::running) {
        e = recover_ended(s);
        ++r.ended;
      } else {
        e = recover_running(s, r, rec);
      }
      e->kept = true;
    } catch (const std::exception& ex) {
      // Left in the database: a later version may read it again.
      log::error("session not recovered", {{"session", s.id}, {"error", ex.what()}});
      ++r.lost;
      continue;
    }
    if (e->live) e->stepper = steppers_.pick(e->live->scenario(), registry_.load(steppers_.size()));
    registry_.restore(e);
    if (rec) steppers_.later(e->stepper, [this, e, rec] { recover_next(e, *rec); });
  }
  if (r.pending == 0) log_recovered();
}

void Service::log_recovered() {
  const Recovery& r = *recovery_;
  log::info("sessions recovered", {{"state_db", r.state_db},
                                   {"sessions", r.running + r.ended},
                                   {"running", r.running},
                                   {"ended", r.ended},
                                   {"damaged", r.damaged},
                                   {"runs_dropped", r.dropped},
                                   {"not_recovered", r.lost},
                                   {"from_checkpoints", r.from_checkpoints},
                                   {"replayed_steps", r.steps},
                                   {"replayed_commands", r.commands},
                                   {"replay_ms", std::round((now_s() - r.t0) * 1000.0)}});
}

void Service::log_wal_damage(const std::vector<StoredSession>& stored) {
  const auto [d, wal_copy] = store_.with(
      [](StateStore& db) { return std::make_pair(db.wal_damage(), db.wal_copy().string()); });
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
              {"wal_copy", wal_copy}});
}

std::shared_ptr<Entry> Service::recover_ended(const StoredSession& s) {
  auto e = std::make_shared<Entry>();
  e->id = s.id;
  e->run = s.run;
  e->ended =
      std::make_unique<Entry::Ended>(Entry::Ended{json::parse(s.result), json::parse(s.log)});
  // An external plant's: its record is read back from the database when asked for.
  if (json doc = json::parse(s.document, nullptr, false);
      doc.is_object() && doc.contains("plant") && doc["plant"].is_object() &&
      doc["plant"].contains("external"))
    e->document = std::move(doc);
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

// Replays the commands of `p` from `from` on (those before it are the checkpoint's); a command
// the session refuses stops it there.
void replay_plan(api::LiveSession& live, const StoredSession& s, Plan& p, std::size_t from,
                 const std::vector<api::Exchange>* exchanges,
                 const std::function<void(long)>& progress) {
  try {
    const std::vector<api::LoggedCommand> after(p.commands.begin() + static_cast<long>(from),
                                                p.commands.end());
    api::replay(live, after, p.target, progress, exchanges);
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

// Whether checkpoint c can start the replay of `p`: before its target, and taken between the
// commands that fit (the ones before it all replayable, the next at or after its step).
bool fits(const StoredCheckpoint& c, const Plan& p) {
  const auto n = static_cast<std::size_t>(c.commands);
  if (c.k < 0 || c.k > p.target || c.commands < 0 || n > p.commands.size()) return false;
  if (n > 0 && p.commands[n - 1].k > c.k) return false;
  return n == p.commands.size() || p.commands[n].k >= c.k;
}

json recovering_snapshot(const api::LiveSession& live, long target) {
  return {{"id", live.id()},
          {"name", live.scenario().name},
          {"state", "recovering"},
          {"pace", api::pace_json(live.pace())},
          {"k", target},
          {"t", engine::step_time(target, live.dt())},
          {"dt", live.dt()},
          {"steps", live.scenario().steps > 0 ? json(live.scenario().steps) : json(nullptr)},
          {"links", {{"self", api::paths::of(api::paths::session, live.id())}}}};
}

}  // namespace

std::shared_ptr<Entry> Service::recover_running(const StoredSession& s, Recovery& r,
                                                std::shared_ptr<Recovering>& rec) {
  auto e = factory_.make_entry(s.id, json::parse(s.document), false);
  if (const auto& x = e->live->scenario().external) {
    e->document = json::parse(s.document);
    e->max_rate = x->max_rate;
  }
  rec = std::make_shared<Recovering>(Recovering{s, plan(s, step_limit(e->live->scenario()))});
  e->recovering = true;
  {
    std::lock_guard lock(e->snap_m);
    e->snapshot = text(recovering_snapshot(*e->live, rec->p.target));
  }
  e->kept_k = s.progress;
  ++r.pending;
  return e;
}

void Service::recover_next(const std::shared_ptr<Entry>& e, Recovering& rec) {
  try {
    const StepperPool::Stepping busy(steppers_);  // campaign runners give way, as to a step
    bring_back(*e, rec);
  } catch (const engine::Interrupted&) {
    return;  // shutting down: left as stored, to be brought back at the next start
  }
  recovered(e);
}

void Service::bring_back(Entry& e, Recovering& rec) {
  const StoredSession& s = rec.s;
  Plan& p = rec.p;
  const std::size_t from = restore_newest(e, rec);
  long samples_end = 0, history_end = 0;  // what is stored: the rows after are written next
  std::vector<api::Exchange> exchanges;   // an external plant's, all of them
  const bool external = e.live->external();
  store_.with([&](StateStore& db) {  // never under an entry's lock
    samples_end = db.rows_end(s.id, RowKind::samples);
    history_end = db.rows_end(s.id, RowKind::history);
    if (!external) return;
    const long end = db.rows_end(s.id, RowKind::exchanges);
    long first = 0;
    const auto w = static_cast<std::size_t>(e.live->exchange_width());
    const auto rows = db.read_rows(s.id, RowKind::exchanges, 0, end, w, first);
    if (first == 0) exchanges = api::LiveSession::exchanges_of_rows(rows, e.live->plant_dims());
  });
  if (external) p.target = std::max(p.target, static_cast<long>(exchanges.size()));
  std::lock_guard lock(e.m);
  api::LiveSession& live = *e.live;
  const long k0 = live.k();
  Recovery& r = *recovery_;
  replay_plan(live, s, p, from, external ? &exchanges : nullptr, [&](long k) {
    std::lock_guard l(r.m);
    if (!options_.on_recovering || now_s() - r.told < 5.0) return;
    r.told = now_s();
    options_.on_recovering("replaying session " + s.id + ": step " + std::to_string(k) + " of " +
                           std::to_string(p.target));
  });
  if (external && live.k() < p.target && live.state() == api::State::running)
    p.lose({{"what", "exchanges"},
            {"reason", "its stored exchanges end at step " + std::to_string(live.k()) +
                           ", before step " + std::to_string(p.target)}});
  for (std::size_t i = 0; i < live.commands().size() && i < s.commands.size(); ++i)
    e.remember(s.commands[i].key, s.commands[i].seq, options_.max_idempotency_keys);
  conclude(e, rec, from, k0);
  e.rows_kept = std::max(samples_end, k0);
  e.history_kept = std::max(history_end, k0);
  e.exchanges_kept = static_cast<long>(exchanges.size());
}

// Under e.m, once replayed from step k0 and command `from`: its "recovery", the totals, and
// its failure if its rows did not fit.
void Service::conclude(Entry& e, Recovering& rec, std::size_t from, long k0) {
  api::LiveSession& live = *e.live;
  const Plan& p = rec.p;
  const std::size_t applied = live.commands().size() - from;
  live.set_recovery({{"replayed_steps", live.k() - k0},
                     {"commands_replayed", applied},
                     {"checkpoint_k", e.newest.k >= 0 ? json(e.newest.k) : json(nullptr)},
                     {"lost", p.lost}});
  {
    std::lock_guard l(recovery_->m);
    recovery_->steps += live.k() - k0;
    recovery_->commands += static_cast<long>(applied);
    recovery_->from_checkpoints += e.newest.k >= 0 ? 1 : 0;
    recovery_->damaged += p.failure.empty() ? 0 : 1;
  }
  if (!p.failure.empty()) {
    log::error("session not recovered as stored",
               {{"session", rec.s.id}, {"error", p.failure}, {"lost", p.lost}});
    live.fail("cannot be recovered after a restart: " + p.failure);
  } else if (!p.lost.empty()) {
    log::warning("session recovered with losses", {{"session", rec.s.id}, {"lost", p.lost}});
  }
}

std::size_t Service::restore_newest(Entry& e, Recovering& rec) {
  for (const StoredCheckpoint& c : rec.s.checkpoints) {  // newest first
    if (!fits(c, rec.p)) continue;
    std::string why;
    if (restore_from(e, rec.s, c, why)) {
      e.newest = c;
      return static_cast<std::size_t>(c.commands);
    }
    log::warning("checkpoint not used: the session is replayed from an older one or the start",
                 {{"session", rec.s.id}, {"k", c.k}, {"error", why}});
    std::lock_guard lock(e.m);
    e.live = factory_.make_live(rec.s.id, json::parse(rec.s.document), false);  // as it was made
  }
  return 0;
}

// Reads checkpoint c and the rows it needs, and restores e.live from them; false, and why, if
// they cannot be read back whole.
bool Service::restore_from(Entry& e, const StoredSession& s, const StoredCheckpoint& c,
                           std::string& why) {
  const api::LiveSession& live = *e.live;
  const long window = std::min(c.k, static_cast<long>(options_.max_samples));
  std::vector<unsigned char> bytes;
  std::vector<double> samples, history;
  long samples_from = 0, history_from = 0;
  store_.with([&](StateStore& db) {
    bytes = db.read_checkpoint(s.id, c.k);
    samples = db.read_rows(s.id, RowKind::samples, c.k - window, c.k,
                           static_cast<std::size_t>(live.sample_width()), samples_from);
    history = db.read_rows(s.id, RowKind::history, c.history_from, c.k,
                           static_cast<std::size_t>(live.history_width()), history_from);
  });
  if (history_from != c.history_from) {
    why = "the engine's history it needs is not kept whole (from step " +
          std::to_string(history_from) + ", not " + std::to_string(c.history_from) + ")";
    return false;
  }
  if (samples_from != c.k - window)
    log::warning("retained samples not kept whole: those before are counted as dropped",
                 {{"session", s.id}, {"from", samples_from}, {"expected", c.k - window}});
  try {
    const auto info = api::LiveSession::checkpoint_info(bytes);
    if (info.k != c.k || info.commands != c.commands || info.history_from != c.history_from)
      throw engine::CheckpointError("session checkpoint: not the one its row describes");
    std::lock_guard lock(e.m);
    e.live->restore(bytes, samples, history);
  } catch (const engine::CheckpointError& ex) {
    why = ex.what();
    return false;
  }
  return true;
}

// Publishes a session brought back and, if it has ended, stores its end; the last one back
// logs the totals.
void Service::recovered(const std::shared_ptr<Entry>& e) {
  Recovery& r = *recovery_;
  settle(e, r);
  e->recovering = false;
  if (external_h_) external_h_->drive(e);
  std::lock_guard l(r.m);
  if (--r.pending == 0) log_recovered();
}

// One that a damaged WAL took whole, its document read back from the dropped frames: shown
// failed, with what was lost, and stored again.
std::shared_ptr<Entry> Service::recover_vanished(const StoredSession& s, Recovery& r) {
  if (json::parse(s.document, nullptr, false).is_discarded())
    throw std::runtime_error(std::string("it was ") + kAfterDamage +
                             ", and its document cannot be read back from there");
  auto e = factory_.make_entry(s.id, json::parse(s.document), s.run);
  Plan p;
  p.lose({{"what", "session"},
          {"reason", std::string("the session was ") + kAfterDamage +
                         ", which SQLite drops; its document was read back from there"}});
  wal_losses(s, p);
  e->live->set_recovery({{"replayed_steps", 0},
                         {"commands_replayed", 0},
                         {"checkpoint_k", nullptr},
                         {"lost", p.lost}});
  log::error("session not recovered as stored",
             {{"session", s.id}, {"error", p.failure}, {"lost", p.lost}});
  e->live->fail("cannot be recovered after a restart: " + p.failure);
  store_.with(
      [&](StateStore& db) { db.put_session(s.id, s.name, s.document, s.pace, s.created, s.run); });
  {
    std::lock_guard l(r.m);
    ++r.damaged;
  }
  return settle(e, r);
}

// Publishes a recovered session's events from now on and, if it has ended, stores its end.
std::shared_ptr<Entry> Service::settle(const std::shared_ptr<Entry>& e, Recovery& r) {
  std::optional<SessionStore::EndRecord> end;
  bool ended = false;
  {
    std::lock_guard lock(e->m);
    e->watch();
    const auto st = e->live->state();
    ended = st == api::State::finished || st == api::State::failed;
    e->kept = true;
    if (ended) end = SessionStore::end_record(*e);
  }
  if (end) store_.put_end(*end);  // the store's lock is never taken under an entry's
  std::lock_guard l(r.m);
  ++(ended ? r.ended : r.running);
  return e;
}

}  // namespace tubeguard::server
