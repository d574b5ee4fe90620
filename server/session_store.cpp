// What the service stores of its sessions as they change, and the round transaction.
#include "server/session_store.hpp"

#include <algorithm>
#include <chrono>

#include "server/log.hpp"
#include "server/service_options.hpp"

namespace tubeguard::server {

using nlohmann::json;

SessionStore::SessionStore(const ServiceOptions& options) : options_(options) {
  if (options_.state_dir.empty()) return;
  try {
    db_ = StateStore::open(options_.state_dir);
  } catch (const UnusableStore& e) {
    // Started afresh rather than refused: a detector that stays down until someone looks is
    // worse than one that lost its sessions, and nothing is lost, only set aside.
    const auto aside = StateStore::move_aside(options_.state_dir);
    log::error("state database unusable, moved aside; starting with no sessions",
               {{"error", e.what()}, {"moved_to", aside.string()}});
    db_ = StateStore::open(options_.state_dir);
  }
}

void SessionStore::put_session(Entry& e, const json& doc, bool run) {
  std::lock_guard l(m_);
  put_session_locked(e, doc, run);
}

void SessionStore::put_session_locked(Entry& e, const json& doc, bool run) {
  // Stored before anyone can see it: its commands are stored after it, and its creation is
  // answered only once it would come back after a crash.
  const double created =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  try {
    db_->put_session(e.id, e.live->scenario().name, text(doc), text(api::pace_json(e.live->pace())),
                     created, run);
  } catch (const StoreError& ex) {
    log::error("cannot store a session", {{"session", e.id}, {"error", ex.what()}});
    throw HttpError{503, "unavailable", "the session could not be stored", ""};
  }
  e.kept = true;
}

std::optional<SessionStore::EndRecord> SessionStore::end_record(Entry& e) {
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

void SessionStore::put_end_locked(const EndRecord& r) {
  try {
    db_->put_result(r.id, r.state, r.k, r.result, r.description, r.commands);
  } catch (const StoreError& ex) {
    // It is still replayed after a restart, from its document and commands, to the same end.
    log::error("cannot store the end of a session", {{"session", r.id}, {"error", ex.what()}});
  }
}

void SessionStore::put_end(const EndRecord& r) {
  std::lock_guard l(m_);
  put_end_locked(r);
}

bool SessionStore::forget(const std::string& id) {
  std::lock_guard l(m_);
  return forget_locked(id);
}

bool SessionStore::forget_locked(const std::string& id) {
  try {
    db_->delete_session(id);
    return true;
  } catch (const StoreError& ex) {
    log::error("cannot delete a stored session", {{"session", id}, {"error", ex.what()}});
    return false;
  }
}

// ---- The round ---------------------------------------------------------------------------------

SessionStore::Round::Round(SessionStore& store, bool open) : store_(store) {
  if (!store_ || !open) return;
  lock_ = std::unique_lock(store_.m_);
  open_ = true;
  try {
    store_.db_->begin();
  } catch (const StoreError& ex) {
    log::error("cannot begin storing commands", {{"error", ex.what()}});
  }
}

void SessionStore::Round::append_command(Entry& e, long seq, long k, const json& cmd,
                                         const std::string& key) {
  append_exchanges(e);
  store_.db_->append_command(e.live->id(), seq, k, text(cmd), key);
}

void SessionStore::Round::append_exchanges(Entry& e) {
  if (!open_ || !e.kept || e.end_kept || !e.live || !e.live->external()) return;
  std::vector<double> rows;
  const long k0 = e.live->exchange_rows(e.exchanges_kept, rows);
  if (rows.empty()) return;
  const long n = static_cast<long>(rows.size()) / e.live->exchange_width();
  store_.db_->append_rows(e.id, RowKind::exchanges, k0, n, rows);
  // The stepper's keep_progress (the same thread) goes on from here.
  e.exchanges_kept = k0 + n;
}

void SessionStore::Round::put_end(const EndRecord& r) {
  if (open_) return store_.put_end_locked(r);
  store_.put_end(r);
}

void SessionStore::Round::put_session(Entry& e, const json& doc, bool run) {
  if (open_) return store_.put_session_locked(e, doc, run);
  store_.put_session(e, doc, run);
}

bool SessionStore::Round::forget(const std::string& id) {
  return open_ ? store_.forget_locked(id) : store_.forget(id);
}

void SessionStore::Round::on_commit(std::function<void()> answer,
                                    std::function<void(const std::string&)> refuse) {
  uncommitted_.push_back({std::move(answer), std::move(refuse)});
}

void SessionStore::Round::finish() {
  if (!open_) return;
  open_ = false;
  std::string failure;
  try {
    if (store_.db_->in_transaction()) store_.db_->commit();
  } catch (const StoreError& ex) {
    failure = ex.what();
  }
  lock_.unlock();
  for (auto& u : uncommitted_) {
    try {
      failure.empty() ? u.answer() : u.refuse(failure);
    } catch (const std::exception& ex) {
      log::error("cannot answer a command", {{"error", ex.what()}});
    }
  }
  uncommitted_.clear();
}

// ---- Progress ----------------------------------------------------------------------------------

// What keep_progress stores of one session, read under its lock.
struct SessionStore::Progress {
  Entry* e = nullptr;
  std::string id;
  long k = 0;
  long samples_k0 = 0, history_k0 = 0;  // the first step of the rows below
  std::vector<double> samples, history;
  long sample_width = 1, history_width = 1;
  long exchanges_k0 = 0, exchange_width = 1;  // an external plant's
  std::vector<double> exchanges;
  bool external = false;
  std::vector<unsigned char> checkpoint;  // empty: none this time
  StoredCheckpoint taken;
};

std::optional<SessionStore::Progress> SessionStore::progress_of(Entry& e, bool final) {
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
    if (live.external()) {
      p.external = true;
      p.exchange_width = live.exchange_width();
      p.exchanges_k0 = live.exchange_rows(e.exchanges_kept, p.exchanges);
    }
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
  if (p.k == e.kept_k && p.samples.empty() && p.history.empty() && p.checkpoint.empty() &&
      p.exchanges.empty())
    return std::nullopt;
  return p;
}

// In the open transaction. With a new checkpoint, what only checkpoints older than the one
// before it needed goes: the two newest are kept (if the newest cannot be read back, the other
// is used), with the samples of the window before the older and the history it starts from.
void SessionStore::store_progress(const Progress& p) {
  db_->set_progress(p.id, p.k);
  if (!p.samples.empty())
    db_->append_rows(p.id, RowKind::samples, p.samples_k0,
                     static_cast<long>(p.samples.size()) / p.sample_width, p.samples);
  if (!p.history.empty())
    db_->append_rows(p.id, RowKind::history, p.history_k0,
                     static_cast<long>(p.history.size()) / p.history_width, p.history);
  if (!p.exchanges.empty())
    db_->append_rows(p.id, RowKind::exchanges, p.exchanges_k0,
                     static_cast<long>(p.exchanges.size()) / p.exchange_width, p.exchanges);
  // An external plant's session comes back from its exchanges alone: of its samples the store
  // keeps what a simulated one's window would, of its history nothing.
  if (p.external) db_->prune(p.id, 0, p.k - static_cast<long>(options_.max_samples), p.k);
  if (p.checkpoint.empty()) return;
  db_->put_checkpoint(p.id, p.taken, p.checkpoint);
  const StoredCheckpoint& keep = p.e->newest.k >= 0 ? p.e->newest : p.taken;
  db_->prune(p.id, keep.k, keep.k - static_cast<long>(options_.max_samples), keep.history_from);
}

void SessionStore::kept_progress(const Progress& p) {
  Entry& e = *p.e;
  e.kept_k = p.k;
  if (!p.samples.empty())
    e.rows_kept = p.samples_k0 + static_cast<long>(p.samples.size()) / p.sample_width;
  if (!p.history.empty())
    e.history_kept = p.history_k0 + static_cast<long>(p.history.size()) / p.history_width;
  if (!p.exchanges.empty())
    e.exchanges_kept = p.exchanges_k0 + static_cast<long>(p.exchanges.size()) / p.exchange_width;
  if (p.checkpoint.empty()) return;
  e.previous = e.newest;
  e.newest = p.taken;
}

void SessionStore::keep_progress(const std::vector<std::shared_ptr<Entry>>& entries, bool final) {
  if (!db_) return;
  std::vector<Progress> moved;
  for (const auto& e : entries) {
    if (!e->kept || e->end_kept || !e->live || e->recovering) continue;
    std::lock_guard lock(e->m);
    if (auto p = progress_of(*e, final)) moved.push_back(std::move(*p));
  }
  if (moved.empty()) return;
  std::lock_guard l(m_);
  try {
    db_->begin();  // one transaction, one disk sync, for every session
    for (const Progress& p : moved) store_progress(p);
    db_->commit();
  } catch (const StoreError& ex) {
    db_->rollback();
    log::error("cannot store the steps reached", {{"error", ex.what()}});
    return;  // the same rows are tried again next time
  }
  for (const Progress& p : moved) kept_progress(p);
}

}  // namespace tubeguard::server
