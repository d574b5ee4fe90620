// The stepper threads: every engine solve of the sessions pinned to each, and the commands
// between them.
#include <algorithm>
#include <chrono>

#include "api/paths.hpp"
#include "server/log.hpp"
#include "server/service.hpp"
#include "server/service_parts.hpp"

namespace tubeguard::server {

using nlohmann::json;

std::vector<std::shared_ptr<Service::Entry>> Service::entries_of(const Stepper* st) {
  std::vector<std::shared_ptr<Entry>> entries;
  std::shared_lock lock(registry_m_);
  for (auto& [id, e] : sessions_)
    if (!st || e->stepper == st->index) entries.push_back(e);
  return entries;
}

void Service::stepper(Stepper& st) {
  std::vector<std::shared_ptr<Entry>> entries;
  for (;;) {
    // One session brought back a round, so that those already back keep their pace.
    if (!st.recovering.empty() && !stopping()) recover_next(st);
    std::deque<Task> tasks;
    {
      std::lock_guard lock(st.m);
      tasks.swap(st.tasks);
      if (tasks.empty() && stopping_) break;
    }
    run_tasks(st, tasks);
    if (stopping()) break;
    const double now = now_s();
    double wake = now + 0.25;
    entries = entries_of(&st);
    if (!step_sessions(entries, now, wake)) break;
    // The steps reached, once a second: a restart replays to there (and any command fixes
    // its own step), so this only spares a session re-running its last second.
    if (store_ && now_s() - st.progress_kept >= 1.0) {
      keep_progress(entries);
      st.progress_kept = now_s();
    }
    entries.clear();  // a deleted session's engine is freed now, not a round later
    std::unique_lock lock(st.m);
    if (!st.tasks.empty() || stopping_ || !st.recovering.empty()) continue;
    const double delay = wake - now_s();
    if (delay > 0)
      st.cv.wait_for(lock, std::chrono::duration<double>(delay),
                     [this, &st] { return !st.tasks.empty() || stopping_; });
  }
}

void Service::run_tasks(Stepper& st, std::deque<Task>& tasks) {
  // The round's commands go to the state database in one transaction: one disk sync for
  // all of them, and each is answered once it is committed.
  std::unique_lock<std::recursive_mutex> batch;
  if (store_ && !tasks.empty()) {
    batch = std::unique_lock(store_m_);
    try {
      store_->begin();
    } catch (const StoreError& ex) {
      log::error("cannot begin storing commands", {{"error", ex.what()}});
    }
  }
  for (auto& t : tasks) {
    // A task answers its own client; whatever escapes it must not end the stepper, which
    // every session shares.
    try {
      t();
    } catch (const std::exception& ex) {
      log::error("stepper task failed", {{"error", ex.what()}});
    } catch (...) {
      log::error("stepper task failed", {{"error", "unknown exception"}});
    }
  }
  if (!batch) return;
  std::string failure;
  try {
    if (store_->in_transaction()) store_->commit();
  } catch (const StoreError& ex) {
    failure = ex.what();
  }
  batch.unlock();
  for (auto& u : st.uncommitted) {
    try {
      failure.empty() ? u.answer() : u.refuse(failure);
    } catch (const std::exception& ex) {
      log::error("cannot answer a command", {{"error", ex.what()}});
    }
  }
  st.uncommitted.clear();
}

bool Service::step_sessions(const std::vector<std::shared_ptr<Entry>>& entries, double now,
                            double& wake) {
  for (const auto& ep : entries) {
    if (stopping()) break;
    Entry& e = *ep;
    if (!e.live || e.recovering) continue;  // ended before a restart, or not yet back
    std::unique_lock lock(e.m);
    if (!due(e, now, wake)) continue;
    ++stepping_;
    const bool stepped = step_one(e);
    --stepping_;
    if (!stepped) return false;
    after_step(e, lock);
    now = now_s();
  }
  return true;
}

bool Service::due(Entry& e, double now, double& wake) {
  const api::LiveSession& live = *e.live;
  if (live.pending_steps() > 0) {
    wake = now;  // explicit steps run one per round, like pace "max"
    return true;
  }
  if (!live.paced()) return false;
  if (live.pace().kind != api::Pace::realtime) {
    wake = now;  // "max": step again as soon as the others have had their turn
    return true;
  }
  const double period = live.dt() / live.pace().factor;
  if (e.next_due > now) {
    wake = std::min(wake, e.next_due);
    return false;
  }
  // A step that starts more than a period late missed its pace; far behind (a pause, an
  // overloaded machine), the schedule restarts from now instead of catching up.
  if (e.next_due > 0.0 && now - e.next_due > period) ++metrics_->missed;
  e.next_due = (e.next_due == 0.0 || now - e.next_due > 1.0) ? now + period : e.next_due + period;
  wake = std::min(wake, e.next_due);
  return true;
}

bool Service::step_one(Entry& e) {
  api::LiveSession& live = *e.live;
  try {
    if (live.pending_steps() > 0) {
      live.run_pending_step();
      ++metrics_->steps;
    } else {
      step_entry(e);
    }
  } catch (const engine::Interrupted&) {
    return false;  // shutting down: the step is abandoned, not failed
  } catch (const std::exception& ex) {
    live.fail(ex.what());
  } catch (...) {
    live.fail("unknown error while stepping");
  }
  return true;
}

void Service::step_entry(Entry& e) {
  const engine::Sample& s = e.live->step();
  ++metrics_->steps;
  if (s.alarm) ++metrics_->alarms;
  metrics_->solve(s.solve_ms / 1000.0);
}

void Service::after_step(Entry& e, std::unique_lock<std::mutex>& lock) {
  api::LiveSession& live = *e.live;
  try {
    e.refresh();
    if (e.step_reply && live.pending_steps() == 0) {
      Response r;
      r.body = text(live.step_answer());
      metrics_->request(api::paths::session_commands, 200);
      (*e.step_reply)(std::move(r));
      e.step_reply.reset();
    }
    if (live.state() == api::State::finished || live.state() == api::State::failed) {
      // Kept before a run's answer (a result given out is a result kept), with the entry
      // unlocked: the store's lock is never taken under an entry's.
      if (auto end = end_record(e)) {
        lock.unlock();
        keep_end(*end);
        lock.lock();
      }
      if (e.run_reply) answer_run(e);
      e.close_streams();  // the final state event went out: nothing more will come
    }
  } catch (const std::exception& ex) {
    log::error("cannot publish a step", {{"session", live.id()}, {"error", ex.what()}});
    live.fail(std::string("cannot publish a step: ") + ex.what());
  }
}

void Service::answer_run(Entry& e) {
  api::LiveSession& live = *e.live;
  Response r;
  json body = live.result();
  body["session"] = live.id();
  body["links"] = {
      {"session", api::paths::of(api::paths::session, live.id())},
      {"samples", api::paths::of(api::paths::session_samples, live.id()) + "?format=csv"}};
  if (live.state() == api::State::failed) body["failure"] = live.describe().value("failure", "");
  r.body = text(body);
  r.status = live.state() == api::State::finished ? 200 : 500;
  metrics_->request(api::paths::runs, r.status);
  (*e.run_reply)(std::move(r));
  e.run_reply.reset();
}

}  // namespace tubeguard::server
