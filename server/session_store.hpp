// The service's side of the state database (state.hpp): one StateStore under a plain mutex,
// what the service stores as sessions change, and the round transaction a stepper holds over
// one round of its tasks. Locks: this one is the outermost (a round makes sessions, which takes
// the registry's, and applies commands, which take their entries'); it is never taken under the
// registry's or an entry's (a session's end is read under its lock and stored after).
#pragma once

#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "server/entry.hpp"
#include "server/state.hpp"

namespace tubeguard::server {

struct ServiceOptions;

class SessionStore {
 public:
  // With options.state_dir, opens its database (a damaged or foreign one is moved aside with an
  // error line, and a fresh one made); without, stores nothing. Throws StoreError when the
  // folder cannot be used.
  explicit SessionStore(const ServiceOptions& options);
  explicit operator bool() const { return db_ != nullptr; }

  // Runs f(StateStore&) under the store's mutex.
  template <class F>
  decltype(auto) with(F&& f) {
    std::lock_guard lock(m_);
    return f(*db_);
  }

  // Before anyone can see it: HttpError 503 if it cannot be stored.
  void put_session(Entry& e, const nlohmann::json& doc, bool run);
  // A session's end, read under its entry's lock and stored after that lock is released.
  struct EndRecord {
    std::string id, state, result, description, commands;
    long k = 0;
  };
  static std::optional<EndRecord> end_record(Entry& e);  // once, when it has finished or failed
  void put_end(const EndRecord& r);                      // a failure is logged
  bool forget(const std::string& id);  // false (and logged) if it could not be deleted
  // The steps reached, the rows of samples and history not yet stored and, when due (or at a
  // clean stop, `final`), a checkpoint, of every session in one transaction.
  void keep_progress(const std::vector<std::shared_ptr<Entry>>& entries, bool final = false);

  // One stepper round's commands, stored in one transaction (one disk sync for all of them):
  // holds the store's mutex from its making to finish(), and answers each command once its
  // transaction has committed, or refuses it if it has not. Without a database, or for an empty
  // round, it holds nothing.
  class Round {
   public:
    Round(SessionStore& store, bool open);
    ~Round() { finish(); }
    Round(const Round&) = delete;
    Round& operator=(const Round&) = delete;

    bool storing() const { return static_cast<bool>(store_); }
    // Under the round's transaction; throws StoreError.
    // An external plant's exchanges not stored yet go first: a command or a measurement is
    // answered only once a restart would replay it from the steps it followed.
    void append_command(Entry& e, long seq, long k, const nlohmann::json& cmd,
                        const std::string& key);
    // Under e.m: the exchanges of an external plant's session not stored yet.
    void append_exchanges(Entry& e);
    void put_end(const EndRecord& r);
    void put_session(Entry& e, const nlohmann::json& doc, bool run);  // as SessionStore's
    bool forget(const std::string& id);
    void on_commit(std::function<void()> answer, std::function<void(const std::string&)> refuse);
    // Commits, lets the store go, then answers (or refuses) what waited on the commit.
    void finish();

   private:
    struct Uncommitted {
      std::function<void()> answer;
      std::function<void(const std::string& why)> refuse;
    };
    SessionStore& store_;
    std::unique_lock<std::mutex> lock_;
    bool open_ = false;
    std::vector<Uncommitted> uncommitted_;
  };

 private:
  struct Progress;
  std::optional<Progress> progress_of(Entry& e, bool final);
  void store_progress(const Progress& p);
  static void kept_progress(const Progress& p);
  void put_end_locked(const EndRecord& r);
  void put_session_locked(Entry& e, const nlohmann::json& doc, bool run);
  bool forget_locked(const std::string& id);

  const ServiceOptions& options_;
  std::mutex m_;
  std::unique_ptr<StateStore> db_;
};

}  // namespace tubeguard::server
