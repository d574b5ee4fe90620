// The service's side of the state database (state.hpp): what it stores as sessions change, and
// how it brings them back at start.
#include <chrono>
#include <cmath>

#include "api/replay.hpp"
#include "server/log.hpp"
#include "server/service.hpp"
#include "server/service_parts.hpp"

namespace tubeguard::server {

using nlohmann::json;

struct Service::Recovery {
  double t0 = now_s();
  double told = t0;  // when on_recovering was last called
  long running = 0, ended = 0, dropped = 0, lost = 0, steps = 0, commands = 0;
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

void Service::keep_command(Entry& e, long seq, long k, const json& cmd) {
  std::lock_guard l(store_m_);
  store_->append_command(e.live->id(), seq, k, text(cmd));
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

void Service::recover() {
  Recovery r;
  for (const StoredSession& s : store_->load()) {
    if (s.run && s.stored_state() == api::State::running) {
      // Its client's request ended with the old process: no one waits for this result.
      if (forget(s.id)) log::info("unfinished run dropped", {{"session", s.id}});
      ++r.dropped;
      continue;
    }
    std::shared_ptr<Entry> e;
    try {
      if (s.stored_state() != api::State::running) {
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
                                   {"runs_dropped", r.dropped},
                                   {"not_recovered", r.lost},
                                   {"replayed_steps", r.steps},
                                   {"replayed_commands", r.commands},
                                   {"replay_ms", std::round((now_s() - r.t0) * 1000.0)}});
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
  return e;
}

std::shared_ptr<Service::Entry> Service::recover_running(const StoredSession& s, Recovery& r) {
  auto e = make_entry(s.id, json::parse(s.document), false);
  std::vector<api::LoggedCommand> logged;
  logged.reserve(s.commands.size());
  for (const StoredCommand& c : s.commands) logged.push_back({c.seq, c.k, json::parse(c.command)});
  try {
    const api::ReplayStats stats = api::replay(*e->live, logged, s.progress, [&](long k) {
      if (!options_.on_recovering || now_s() - r.told < 5.0) return;
      r.told = now_s();
      options_.on_recovering("replaying session " + s.id + ": step " + std::to_string(k) + " of " +
                             std::to_string(s.progress));
    });
    r.steps += stats.steps;
    r.commands += stats.commands;
    // A step command answered before the crash said where its steps ended, and the progress
    // stored may lag it: its steps, all determined, are run now.
    while (e->live->pending_steps() > 0 && e->live->run_pending_step()) ++r.steps;
  } catch (const api::ReplayError& ex) {
    // Shown as failed where it stopped, so that it can be looked at and deleted.
    log::error("session not replayed", {{"session", s.id}, {"error", ex.what()}});
    e->live->fail(std::string("cannot be recovered after a restart: ") + ex.what());
  }
  e->kept_k = s.progress;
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
