// The live sessions by id, under one shared mutex (the outermost lock): the I/O threads look
// sessions up under a shared lock; creating and deleting take it alone. Each session's share of
// the model memory (its Entry's lease) is given back as it leaves.
#pragma once

#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <shared_mutex>
#include <string>
#include <vector>

#include "server/entry.hpp"
#include "server/errors.hpp"
#include "server/model_memory.hpp"

namespace tubeguard::server {

class SessionRegistry {
 public:
  SessionRegistry(std::size_t max_sessions, ModelMemory& memory)
      : max_sessions_(max_sessions), memory_(memory) {}

  std::shared_ptr<Entry> find(const std::string& id) const;
  // Adds `e` unless full (429): finished runs give their place first, oldest first, each once
  // `forget` has taken it out of the state database (false: it would come back, so it stays);
  // and their model memory, while the held bytes (e's lease among them) are over the limit.
  // `admit` runs under the lock before anyone can see it, with the stepper loads (unfinished
  // sessions per stepper), and returns the stepper it goes to.
  using Admit = std::function<int(const std::vector<long>& load)>;
  void add(const std::shared_ptr<Entry>& e, int steppers,
           const std::function<bool(const std::string&)>& forget, const Admit& admit);
  // Whether `pending` sessions being made and one more would find a place: a free one, or a
  // finished run's. Checked before a session is built, so that a full server refuses a flood
  // of documents at once instead of building each one's controller first.
  bool has_room(long pending) const;
  HttpError full() const;  // the 429 of a full server
  // The model memory of the finished runs, which add() may evict: what a new session's lease
  // may take past the limit until then.
  std::size_t spare_memory() const;
  ModelMemory& memory() const { return memory_; }
  // Taken back at start: no bound, no eviction (its lease taken without the bound).
  void restore(const std::shared_ptr<Entry>& e);
  void erase(const std::string& id);
  // Every session (those pinned to `stepper`, all with -1), as of now.
  std::vector<std::shared_ptr<Entry>> entries(int stepper = -1) const;
  // Calls f(entry) for each under the shared lock, in id order.
  void each(const std::function<void(Entry&)>& f) const;
  // Unfinished sessions per stepper, under the lock already held.
  std::vector<long> load(int steppers) const;

 private:
  std::vector<long> load_locked(int steppers) const;
  void make_room(const std::function<bool(const std::string&)>& forget);

  std::size_t max_sessions_;
  ModelMemory& memory_;
  mutable std::shared_mutex m_;
  std::map<std::string, std::shared_ptr<Entry>> sessions_;
  std::deque<std::string> runs_;  // ids made by POST /v1/runs, oldest first: evicted when full
};

}  // namespace tubeguard::server
