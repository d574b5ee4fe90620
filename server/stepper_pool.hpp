// The stepper threads: every engine solve of the sessions pinned to each, and the commands
// between them. Each session is pinned to one stepper for its life, so its steps and commands run
// in one order on one thread, as in a solo run.
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "server/entry.hpp"
#include "server/metrics.hpp"
#include "server/registry.hpp"
#include "server/session_store.hpp"

namespace tubeguard::server {

class StepperPool {
 public:
  // A task runs on its session's stepper between two steps, in the round's transaction.
  using Task = std::function<void(SessionStore::Round& round)>;

  StepperPool(int count, SessionRegistry& registry, SessionStore& store, Metrics& metrics);
  ~StepperPool() { stop(); }

  void start();
  // Finishes the current steps (a solve under way stops at its next iteration) and joins.
  void stop();
  int size() const { return static_cast<int>(steppers_.size()); }
  // Set by stop(): the flag every session's solves watch.
  const std::atomic<bool>& interrupt() const { return interrupt_; }
  bool stopping() const { return stopping_; }

  void post(const Entry& e, Task task) { post(e.stepper, std::move(task)); }
  void post(int stepper, Task task);
  // Work of one stepper's, one a round before its sessions' steps (bringing a session back
  // after a start), given before start().
  void later(int stepper, std::function<void()> work);
  // The stepper a new session goes to: the one with the fewest unfinished sessions (`load`, and
  // those being made there), ties to the first. MUMPS (Ipopt's interface to it) is not
  // thread-safe, so every session that asks for it goes to the first.
  int pick(const api::Scenario& scenario, std::vector<long> load) const;
  // A session posted to `stepper` to be made there counts toward its load until it is made.
  void making(int stepper, long n) { steppers_[static_cast<std::size_t>(stepper)]->making += n; }
  // Sessions posted to any stepper and not yet made.
  long making() const {
    long n = 0;
    for (const auto& st : steppers_) n += st->making.load();
    return n;
  }
  // Steppers stepping a session right now: campaign threads wait while any is.
  bool busy() const { return stepping_.load() > 0; }
  // After a step of e (`lock` holds e.m; it is let go while a session's end is stored): its
  // snapshot, a step command's answer, its end stored, a run's answer.
  void after_step(Entry& e, std::unique_lock<std::mutex>& lock);
  // Counts as stepping while it lives (a session being brought back, too).
  class Stepping {
   public:
    explicit Stepping(StepperPool& p) : p_(p) { ++p_.stepping_; }
    ~Stepping() { --p_.stepping_; }
    Stepping(const Stepping&) = delete;
    Stepping& operator=(const Stepping&) = delete;

   private:
    StepperPool& p_;
  };

 private:
  struct Stepper {
    int index = 0;
    std::mutex m;  // guards tasks
    std::condition_variable cv;
    std::deque<Task> tasks;
    double progress_kept = 0.0;               // when the steps reached were last stored (its own)
    std::deque<std::function<void()>> later;  // its own once it runs
    std::atomic<long> making{0};
    std::thread thread;
  };

  void loop(Stepper& st);
  void run_tasks(std::deque<Task>& tasks);
  // Steps every session that is due; false when a solve was interrupted (shutting down).
  bool step_sessions(const std::vector<std::shared_ptr<Entry>>& entries, double now, double& wake);
  // Whether `e` steps in this round; moves `wake` to when it is next due.
  bool due(Entry& e, double now, double& wake);
  bool missed(Entry& e, double now, double& wake);
  bool step_one(Entry& e);  // false when interrupted
  // Sends the result of a finished run to its waiting client.
  void answer_run(Entry& e);

  SessionRegistry& registry_;
  SessionStore& store_;
  Metrics& metrics_;
  std::vector<std::unique_ptr<Stepper>> steppers_;
  std::atomic<bool> stopping_{false};
  std::atomic<bool> interrupt_{false};
  std::atomic<int> stepping_{0};
  std::once_flag stopped_;
};

}  // namespace tubeguard::server
