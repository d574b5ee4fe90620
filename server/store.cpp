// The service's side of the state database (state.hpp): what it stores as sessions change, and
// how it brings them back at start.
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
#include "server/service_parts.hpp"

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

// What keep_progress stores of one session, read under its lock.
struct Service::Progress {
  Entry* e = nullptr;
  std::string id;
  long k = 0;
  long samples_k0 = 0, history_k0 = 0;  // the first step of the rows below
  std::vector<double> samples, history;
  long sample_width = 1, history_width = 1;
  std::vector<unsigned char> checkpoint;  // empty: none this time
  StoredCheckpoint taken;
};

std::optional<Service::Progress> Service::progress_of(Entry& e, bool final) {
  const api::LiveSession& live = *e.live;
  Progress p;
  p.e = &e;
  p.id = live.id();
  p.k = live.k();
  if (!e.run) {  // a run is not taken back after a restart
    p.sample_width = live.sample_width();
    p.history_width = live.history_width();
    p.samples_k0 = live.sample_rows(e.rows_kept, p.samples);
    p.history_k0 = live.history_rows(e.history_kept, p.history);
    if (p.k > e.newest.k && (final || p.k - std::max(e.newest.k, 0L) >= options_.checkpoint_steps))
      p.checkpoint = live.checkpoint();
  }
  if (p.checkpoint.size() > options_.max_checkpoint_bytes) {
    if (!e.checkpoint_refused)
      log::warning(
          "checkpoint too large to store: a restart replays this session from an older "
          "one or from the start",
          {{"session", p.id}, {"bytes", p.checkpoint.size()}, {"k", p.k}});
    e.checkpoint_refused = true;
    p.checkpoint.clear();
  }
  if (!p.checkpoint.empty()) {
    const auto info = api::LiveSession::checkpoint_info(p.checkpoint);
    p.taken = {info.k, info.commands, info.history_from};
  }
  if (p.k == e.kept_k && p.samples.empty() && p.history.empty() && p.checkpoint.empty())
    return std::nullopt;
  return p;
}

// In the open transaction. With a new checkpoint, what only checkpoints older than the one
// before it needed goes: the two newest are kept (if the newest cannot be read back, the other
// is used), with the samples of the window before the older and the history it starts from.
void Service::store_progress(const Progress& p) {
  store_->set_progress(p.id, p.k);
  if (!p.samples.empty())
    store_->append_rows(p.id, RowKind::samples, p.samples_k0,
                        static_cast<long>(p.samples.size()) / p.sample_width, p.samples);
  if (!p.history.empty())
    store_->append_rows(p.id, RowKind::history, p.history_k0,
                        static_cast<long>(p.history.size()) / p.history_width, p.history);
  if (p.checkpoint.empty()) return;
  store_->put_checkpoint(p.id, p.taken, p.checkpoint);
  const StoredCheckpoint& keep = p.e->newest.k >= 0 ? p.e->newest : p.taken;
  store_->prune(p.id, keep.k, keep.k - static_cast<long>(options_.max_samples), keep.history_from);
}

void Service::kept_progress(const Progress& p) {
  Entry& e = *p.e;
  e.kept_k = p.k;
  if (!p.samples.empty())
    e.rows_kept = p.samples_k0 + static_cast<long>(p.samples.size()) / p.sample_width;
  if (!p.history.empty())
    e.history_kept = p.history_k0 + static_cast<long>(p.history.size()) / p.history_width;
  if (p.checkpoint.empty()) return;
  e.previous = e.newest;
  e.newest = p.taken;
}

void Service::keep_progress(const std::vector<std::shared_ptr<Entry>>& entries, bool final) {
  if (!store_) return;
  std::vector<Progress> moved;
  for (const auto& e : entries) {
    if (!e->kept || e->end_kept || !e->live || e->recovering) continue;
    std::lock_guard lock(e->m);
    if (auto p = progress_of(*e, final)) moved.push_back(std::move(*p));
  }
  if (moved.empty()) return;
  std::lock_guard l(store_m_);
  try {
    store_->begin();  // one transaction, one disk sync, for every session
    for (const Progress& p : moved) store_progress(p);
    store_->commit();
  } catch (const StoreError& ex) {
    store_->rollback();
    log::error("cannot store the steps reached", {{"error", ex.what()}});
    return;  // the same rows are tried again next time
  }
  for (const Progress& p : moved) kept_progress(p);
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
    if (e->live) e->stepper = pick_stepper(*e->live);
    sessions_[s.id] = e;
    if (e->run) runs_.push_back(s.id);
    if (rec) steppers_[e->stepper]->recovering.emplace_back(e, rec);
  }
  if (r.pending == 0) log_recovered();
}

void Service::log_recovered() {
  const Recovery& r = *recovery_;
  log::info("sessions recovered", {{"state_db", store_->path().string()},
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

// Replays the commands of `p` from `from` on (those before it are the checkpoint's); a command
// the session refuses stops it there.
void replay_plan(api::LiveSession& live, const StoredSession& s, Plan& p, std::size_t from,
                 const std::function<void(long)>& progress) {
  try {
    const std::vector<api::LoggedCommand> after(p.commands.begin() + static_cast<long>(from),
                                                p.commands.end());
    api::replay(live, after, p.target, progress);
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

std::shared_ptr<Service::Entry> Service::recover_running(const StoredSession& s, Recovery& r,
                                                         std::shared_ptr<Recovering>& rec) {
  auto e = make_entry(s.id, json::parse(s.document), false);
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

void Service::recover_next(Stepper& st) {
  auto [e, rec] = std::move(st.recovering.front());
  st.recovering.pop_front();
  ++stepping_;  // campaign runners give way, as to a step
  try {
    bring_back(*e, *rec);
  } catch (const engine::Interrupted&) {
    --stepping_;
    return;  // shutting down: left as stored, to be brought back at the next start
  }
  --stepping_;
  recovered(e, *rec);
}

void Service::bring_back(Entry& e, Recovering& rec) {
  const StoredSession& s = rec.s;
  Plan& p = rec.p;
  const std::size_t from = restore_newest(e, rec);
  long samples_end = 0, history_end = 0;  // what is stored: the rows after are written next
  {
    std::lock_guard l(store_m_);  // never under an entry's lock
    samples_end = store_->rows_end(s.id, RowKind::samples);
    history_end = store_->rows_end(s.id, RowKind::history);
  }
  std::lock_guard lock(e.m);
  api::LiveSession& live = *e.live;
  const long k0 = live.k();
  Recovery& r = *recovery_;
  replay_plan(live, s, p, from, [&](long k) {
    std::lock_guard l(r.m);
    if (!options_.on_recovering || now_s() - r.told < 5.0) return;
    r.told = now_s();
    options_.on_recovering("replaying session " + s.id + ": step " + std::to_string(k) + " of " +
                           std::to_string(p.target));
  });
  for (std::size_t i = 0; i < live.commands().size() && i < s.commands.size(); ++i)
    e.remember(s.commands[i].key, s.commands[i].seq, options_.max_idempotency_keys);
  conclude(e, rec, from, k0);
  e.rows_kept = std::max(samples_end, k0);
  e.history_kept = std::max(history_end, k0);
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
    e.live = make_live(rec.s.id, json::parse(rec.s.document), false);  // as it was made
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
  {
    std::lock_guard l(store_m_);
    bytes = store_->read_checkpoint(s.id, c.k);
    samples = store_->read_rows(s.id, RowKind::samples, c.k - window, c.k,
                                static_cast<std::size_t>(live.sample_width()), samples_from);
    history = store_->read_rows(s.id, RowKind::history, c.history_from, c.k,
                                static_cast<std::size_t>(live.history_width()), history_from);
  }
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
void Service::recovered(const std::shared_ptr<Entry>& e, Recovering&) {
  Recovery& r = *recovery_;
  settle(e, r);
  e->recovering = false;
  std::lock_guard l(r.m);
  if (--r.pending == 0) log_recovered();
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
  e->live->set_recovery({{"replayed_steps", 0},
                         {"commands_replayed", 0},
                         {"checkpoint_k", nullptr},
                         {"lost", p.lost}});
  log::error("session not recovered as stored",
             {{"session", s.id}, {"error", p.failure}, {"lost", p.lost}});
  e->live->fail("cannot be recovered after a restart: " + p.failure);
  {
    std::lock_guard l(store_m_);
    store_->put_session(s.id, s.name, s.document, s.pace, s.created, s.run);
  }
  {
    std::lock_guard l(r.m);
    ++r.damaged;
  }
  return settle(e, r);
}

// Publishes a recovered session's events from now on and, if it has ended, stores its end.
std::shared_ptr<Service::Entry> Service::settle(const std::shared_ptr<Entry>& e, Recovery& r) {
  std::optional<EndRecord> end;
  bool ended = false;
  {
    std::lock_guard lock(e->m);
    watch(*e);
    const auto st = e->live->state();
    ended = st == api::State::finished || st == api::State::failed;
    e->kept = true;
    if (ended) end = end_record(*e);
  }
  if (end) keep_end(*end);  // the store's lock is never taken under an entry's
  std::lock_guard l(r.m);
  ++(ended ? r.ended : r.running);
  return e;
}

}  // namespace tubeguard::server
