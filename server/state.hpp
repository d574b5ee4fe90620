// The service's durable state: one SQLite database in the state folder that holds, per session,
// its scenario document, pace and command log (with the step at which each command took effect)
// and, once it ends, its result. A session comes back after a restart by replaying its document
// and log (api/replay.hpp); so that it need not replay from the start, a running session also
// has checkpoints (api::LiveSession::checkpoint, the newest two) and its retained samples and
// the engine's clean history in blocks of rows, from which the one replay starts is restored.
//
// Not thread-safe: the service reaches it only through SessionStore (session_store.hpp), under
// that one mutex, from the I/O threads (a session made or deleted), the steppers (rounds of
// commands, progress, ends, recovery) and the main thread (start-up recovery, a clean stop).
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "api/live.hpp"
#include "server/wal.hpp"

struct sqlite3;
struct sqlite3_stmt;

namespace tubeguard::server {

// A database that cannot be opened or written; what() names the file and SQLite's reason.
class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The file is there but is not a tubeguard state database (another program's, a newer
// schema) or is damaged: the caller may move it aside (StateStore::move_aside) and start over.
class UnusableStore : public StoreError {
 public:
  using StoreError::StoreError;
};

struct StoredCommand {
  long seq = 0;
  long k = 0;           // the step at which it took effect (the session's k when applied)
  std::string command;  // the command object as JSON text
  std::string key;      // the Idempotency-Key it came with, or empty
};

// A checkpoint's row, without its bytes (StateStore::read_checkpoint).
struct StoredCheckpoint {
  long k = 0;             // the step it was taken at
  long commands = 0;      // the commands applied by then
  long history_from = 0;  // the first step of the engine's clean history it needs
};

// The kinds of rows kept in blocks: a session's retained samples (api::SampleStore's rows) and
// the engine's clean channel history (engine::Session::history_rows).
// An external plant's exchanges (api::LiveSession::exchange_rows) are rows too, never pruned: they
// are its record, and what a restart replays it from.
enum class RowKind { samples = 0, history = 1, exchanges = 2 };

struct StoredSession {
  std::string id;
  std::string name;
  std::string document;  // the scenario document as JSON text
  std::string pace;      // the pace at creation as JSON text
  double created = 0.0;  // Unix time, seconds
  bool run = false;      // made by POST /v1/runs
  long progress = 0;     // the last step known to have been reached
  std::string state;     // "running" (also paused), "finished" or "failed"
  // The state column typed: running (paused too: replaying the log says which) until it has
  // ended; a word this version does not know reads as failed.
  api::State stored_state() const;
  // Once it ended, as JSON text (empty before): what the API showed of it then, so that an
  // ended session comes back without being run again.
  std::string result;
  std::string description;
  std::string log;                            // the command log with answers
  std::vector<StoredCommand> commands;        // by seq
  std::vector<StoredCheckpoint> checkpoints;  // newest first
  // What a damaged WAL took (StateStore::wal_damage()): its commands committed after the
  // damaged frame, by seq, which SQLite dropped; a later step reached stored there (-1: none);
  // `vanished`: the session itself was stored only there (its fields come from the dropped
  // frames; `document` is empty where it spilled beyond them).
  std::vector<StoredCommand> lost_commands;
  long lost_progress = -1;
  bool vanished = false;
};

class StateStore {
 public:
  static constexpr const char* kFileName = "tubeguard.db";
  // PRAGMA application_id: "TGRD", so that another program's SQLite file is recognised.
  static constexpr int kApplicationId = 0x54475244;
  static constexpr int kSchemaVersion = 1;
  // Every row of a block is this many values at most, and a block this many rows: a larger one
  // is refused as damaged.
  static constexpr std::size_t kMaxRowWidth = 1024;
  static constexpr long kMaxBlockRows = 4096;

  // Opens DIR/tubeguard.db, creating the folder and an empty database if need be. Throws
  // UnusableStore for a file that is corrupt or not ours, StoreError for anything else (no
  // such folder and cannot make it, no permission, ...).
  static std::unique_ptr<StateStore> open(const std::filesystem::path& dir);
  // Renames DIR/tubeguard.db (and its -wal, -shm) to tubeguard.db.unusable-YYYYMMDDTHHMMSS
  // and returns the new name of the database file.
  static std::filesystem::path move_aside(const std::filesystem::path& dir);

  ~StateStore();
  StateStore(const StateStore&) = delete;
  StateStore& operator=(const StateStore&) = delete;

  const std::filesystem::path& path() const { return path_; }

  // Each call is its own transaction, durable when it returns (WAL, synchronous=FULL), unless
  // made between begin() and commit().
  void put_session(const std::string& id, const std::string& name, const std::string& document,
                   const std::string& pace, double created, bool is_run = false);
  // `key`: the command's Idempotency-Key (empty: none).
  void append_command(const std::string& id, long seq, long k, const std::string& command,
                      const std::string& key = "");
  void set_progress(const std::string& id, long k);
  // state: "finished" or "failed"; k: the step it ended at; the rest as StoredSession's.
  void put_result(const std::string& id, const std::string& state, long k,
                  const std::string& result, const std::string& description,
                  const std::string& log);
  // The rows of steps [k0, k0 + n) of one kind, values.size() / n values each, in blocks of at
  // most kMaxBlockRows rows.
  void append_rows(const std::string& id, RowKind kind, long k0, long n,
                   std::span<const double> values);
  void put_checkpoint(const std::string& id, const StoredCheckpoint& c,
                      std::span<const unsigned char> bytes);
  // Deletes the checkpoints before step `checkpoints_before`, and the rows of steps before
  // `samples_before` and `history_before` of each kind.
  void prune(const std::string& id, long checkpoints_before, long samples_before,
             long history_before);
  std::vector<unsigned char> read_checkpoint(const std::string& id, long k);
  // The step after the last row kept of one kind (0: none).
  long rows_end(const std::string& id, RowKind kind);
  // The rows of steps [from, to) of one kind, `width` values each, as far back from `to` as
  // they are kept without a gap: the first step read in `first` (to when none is).
  std::vector<double> read_rows(const std::string& id, RowKind kind, long from, long to,
                                std::size_t width, long& first);
  void delete_session(const std::string& id);
  // Every session, oldest first, each with its commands by seq; after them, those that a
  // damaged WAL took whole (`vanished`).
  std::vector<StoredSession> load();
  // Found before SQLite opened the file: transactions committed in the WAL after a damaged
  // frame, which SQLite drops without a word (it stops reading at the first bad checksum). The
  // WAL as it was is copied to wal_copy() (empty if it could not be).
  const std::optional<wal::Damage>& wal_damage() const { return wal_damage_; }
  const std::filesystem::path& wal_copy() const { return wal_copy_; }

  // Groups the calls until commit() into one transaction (one disk sync), e.g. the progress of
  // every session. A StateStore destroyed with a transaction open rolls it back.
  void begin();
  void commit();
  void rollback();
  bool in_transaction() const { return in_transaction_; }

 private:
  StateStore() = default;
  sqlite3_stmt* prepare(const char* sql);
  void exec(const char* sql, const char* what = nullptr);
  [[noreturn]] void fail(const std::string& what, int rc) const;
  void run(sqlite3_stmt* st, const char* what);
  // The first column of the only row of `sql` (fails with a message naming the query, or `what`).
  long query_int(const char* sql);
  std::string query_text(const char* sql, const char* what);
  // Steps of open(): the schema made or checked (in the open transaction), WAL, the statements.
  void check_schema();
  void add_key_column();
  void add_checkpoint_tables();
  // Its checkpoints and blocks (but an external plant's exchanges, with keep_exchanges).
  void delete_kept(const std::string& id, bool keep_exchanges = false);
  void load_checkpoints(std::vector<StoredSession>& out,
                        const std::map<std::string, std::size_t>& index);
  void use_wal();
  void prepare_statements();
  void inspect_wal(std::size_t page, int reserved);
  // Marks in `out` what the damaged WAL's dropped frames held that the database does not.
  void add_wal_losses(std::vector<StoredSession>& out) const;

  std::filesystem::path path_;
  std::optional<wal::Damage> wal_damage_;
  std::filesystem::path wal_copy_;
  sqlite3* db_ = nullptr;
  bool in_transaction_ = false;
  sqlite3_stmt* put_session_ = nullptr;
  sqlite3_stmt* append_command_ = nullptr;
  sqlite3_stmt* set_progress_ = nullptr;
  sqlite3_stmt* put_result_ = nullptr;
  sqlite3_stmt* delete_commands_ = nullptr;
  sqlite3_stmt* delete_session_ = nullptr;
  sqlite3_stmt* append_rows_ = nullptr;
  sqlite3_stmt* put_checkpoint_ = nullptr;
  sqlite3_stmt* read_checkpoint_ = nullptr;
  sqlite3_stmt* read_rows_ = nullptr;
  sqlite3_stmt* rows_end_ = nullptr;
  sqlite3_stmt* prune_checkpoints_ = nullptr;
  sqlite3_stmt* prune_rows_ = nullptr;
  sqlite3_stmt* delete_checkpoints_ = nullptr;
  sqlite3_stmt* delete_rows_ = nullptr;
  sqlite3_stmt* begin_ = nullptr;
  sqlite3_stmt* commit_ = nullptr;
  sqlite3_stmt* rollback_ = nullptr;
};

}  // namespace tubeguard::server
