// The stepper threads: every engine solve of the sessions pinned to each, and the commands
// between them.
#include <algorithm>
#include <chrono>

#include "api/paths.hpp"
#include "server/log.hpp"
#include "server/stepper_pool.hpp"

namespace tubeguard::server {

using nlohmann::json;

StepperPool::StepperPool(int count, SessionRegistry& registry, SessionStore& store,
                         Metrics& metrics)
    : registry_(registry), store_(store), metrics_(metrics) {
  for (int i = 0; i < count; ++i) {
    steppers_.push_back(std::make_unique<Stepper>());
    steppers_.back()->index = i;
  }
}

void StepperPool::start() {
  for (auto& st : steppers_) st->thread = std::thread([this, s = st.get()] { loop(*s); });
}

void StepperPool::stop() {
  std::call_once(stopped_, [this] {
    for (auto& st : steppers_) {
      // Under the stepper's lock, so that one about to wait cannot miss it.
      std::lock_guard lock(st->m);
      stopping_ = true;
    }
    interrupt_ = true;
    for (auto& st : steppers_) {
      st->cv.notify_all();
      if (st->thread.joinable()) st->thread.join();
    }
  });
}

void StepperPool::post(int stepper, Task task) {
  Stepper& st = *steppers_[static_cast<std::size_t>(stepper)];
  {
    std::lock_guard lock(st.m);
    st.tasks.push_back(std::move(task));
  }
  st.cv.notify_one();
}

void StepperPool::later(int stepper, std::function<void()> work) {
  steppers_[static_cast<std::size_t>(stepper)]->later.push_back(std::move(work));
}

int StepperPool::pick(const api::Scenario& scenario, std::vector<long> load) const {
  if (scenario.run.controller.solver.process_exclusive()) return 0;
  for (std::size_t i = 0; i < load.size(); ++i) load[i] += steppers_[i]->making.load();
  return static_cast<int>(std::min_element(load.begin(), load.end()) - load.begin());
}

void StepperPool::loop(Stepper& st) {
  std::vector<std::shared_ptr<Entry>> entries;
  for (;;) {
    // One session brought back a round, so that those already back keep their pace.
    if (!st.later.empty() && !stopping()) {
      auto work = std::move(st.later.front());
      st.later.pop_front();
      work();
    }
    std::deque<Task> tasks;
    {
      std::lock_guard lock(st.m);
      tasks.swap(st.tasks);
      if (tasks.empty() && stopping_) break;
    }
    run_tasks(tasks);
    if (stopping()) break;
    const double now = now_s();
    double wake = now + 0.25;
    entries = registry_.entries(st.index);
    if (!step_sessions(entries, now, wake)) break;
    // The steps reached, once a second: a restart replays to there (and any command fixes
    // its own step), so this only spares a session re-running its last second.
    if (store_ && now_s() - st.progress_kept >= 1.0) {
      store_.keep_progress(entries);
      st.progress_kept = now_s();
    }
    entries.clear();  // a deleted session's engine is freed now, not a round later
    std::unique_lock lock(st.m);
    if (!st.tasks.empty() || stopping_ || !st.later.empty()) continue;
    const double delay = wake - now_s();
    if (delay > 0)
      st.cv.wait_for(lock, std::chrono::duration<double>(delay),
                     [this, &st] { return !st.tasks.empty() || stopping_; });
  }
}

void StepperPool::run_tasks(std::deque<Task>& tasks) {
  SessionStore::Round round(store_, !tasks.empty());
  for (auto& t : tasks) {
    // A task answers its own client; whatever escapes it must not end the stepper, which
    // every session shares.
    try {
      t(round);
    } catch (const std::exception& ex) {
      log::error("stepper task failed", {{"error", ex.what()}});
    } catch (...) {
      log::error("stepper task failed", {{"error", "unknown exception"}});
    }
  }
  round.finish();
}

bool StepperPool::step_sessions(const std::vector<std::shared_ptr<Entry>>& entries, double now,
                                double& wake) {
  for (const auto& ep : entries) {
    if (stopping()) break;
    Entry& e = *ep;
    if (!e.live || e.recovering) continue;  // ended before a restart, or not yet back
    std::unique_lock lock(e.m);
    if (!due(e, now, wake)) continue;
    bool stepped = false;
    {
      const Stepping busy(*this);
      stepped = step_one(e);
    }
    if (!stepped) return false;
    after_step(e, lock);
    now = now_s();
  }
  return true;
}

bool StepperPool::due(Entry& e, double now, double& wake) {
  const api::LiveSession& live = *e.live;
  if (live.external()) return missed(e, now, wake);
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
  if (e.next_due > 0.0 && now - e.next_due > period) metrics_.missed();
  e.next_due = (e.next_due == 0.0 || now - e.next_due > 1.0) ? now + period : e.next_due + period;
  wake = std::min(wake, e.next_due);
  return true;
}

// An external plant paces its session; the stepper only records the steps whose measurement did
// not come by the deadline, one every dt after it, until the session waits (stalled).
bool StepperPool::missed(Entry& e, double now, double& wake) {
  const api::LiveSession& live = *e.live;
  if (live.state() != api::State::running || live.k() == 0 || live.stalled() || e.next_due == 0.0)
    return false;
  if (e.next_due > now) {
    wake = std::min(wake, e.next_due);
    return false;
  }
  e.next_due += live.dt();
  wake = std::min(wake, e.next_due);
  return true;
}

bool StepperPool::step_one(Entry& e) {
  api::LiveSession& live = *e.live;
  try {
    if (live.external()) {
      if (live.miss()) metrics_.external_missed();
    } else if (live.pending_steps() > 0) {
      live.run_pending_step();
      metrics_.step();
    } else {
      const engine::Sample& s = live.step();
      metrics_.step();
      if (s.alarm) metrics_.alarm();
      metrics_.solve(s.solve_ms / 1000.0);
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

void StepperPool::after_step(Entry& e, std::unique_lock<std::mutex>& lock) {
  api::LiveSession& live = *e.live;
  try {
    e.refresh();
    if (e.step_reply && live.pending_steps() == 0) {
      Response r;
      r.body = text(live.step_answer());
      e.step_reply->send(std::move(r));
      e.step_reply.reset();
    }
    if (live.state() == api::State::finished || live.state() == api::State::failed) {
      // Kept before a run's answer (a result given out is a result kept), with the entry
      // unlocked: the store's lock is never taken under an entry's.
      if (auto end = SessionStore::end_record(e)) {
        lock.unlock();
        store_.put_end(*end);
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

void StepperPool::answer_run(Entry& e) {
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
  Responder(*e.run_reply, metrics_, api::paths::runs).send(std::move(r));
  e.run_reply.reset();
}

}  // namespace tubeguard::server
