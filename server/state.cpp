#include "server/state.hpp"

#include <sqlite3.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <limits>
#include <map>
#include <system_error>

#include "server/state_sql.hpp"

namespace tubeguard::server {

using state_sql::Bound;
using state_sql::text;

namespace {

constexpr const char* kSchema = R"sql(
CREATE TABLE sessions (
  id TEXT PRIMARY KEY,
  name TEXT NOT NULL,
  document TEXT NOT NULL,
  pace TEXT NOT NULL,
  created REAL NOT NULL,
  run INTEGER NOT NULL DEFAULT 0,
  progress INTEGER NOT NULL DEFAULT 0,
  state TEXT NOT NULL DEFAULT 'running',
  result TEXT,
  description TEXT,
  log TEXT
);
CREATE TABLE commands (
  session TEXT NOT NULL,
  seq INTEGER NOT NULL,
  k INTEGER NOT NULL,
  command TEXT NOT NULL,
  idempotency_key TEXT,
  PRIMARY KEY (session, seq)
) WITHOUT ROWID;
)sql";

// Added to schema version 1 after its first files (add_checkpoint_tables): a version without
// them reads and writes such a file as before, and replays its sessions from the start.
constexpr const char* kCheckpointSchema = R"sql(
CREATE TABLE IF NOT EXISTS checkpoints (
  session TEXT NOT NULL,
  k INTEGER NOT NULL,
  commands INTEGER NOT NULL,
  history_from INTEGER NOT NULL,
  data BLOB NOT NULL,
  PRIMARY KEY (session, k)
);
CREATE TABLE IF NOT EXISTS blocks (
  session TEXT NOT NULL,
  kind INTEGER NOT NULL,
  k0 INTEGER NOT NULL,
  n INTEGER NOT NULL,
  data BLOB NOT NULL,
  PRIMARY KEY (session, kind, k0)
);
)sql";

bool unusable(int rc) {
  const int primary = rc & 0xff;
  return primary == SQLITE_CORRUPT || primary == SQLITE_NOTADB;
}

UnusableStore foreign(const std::filesystem::path& path, std::uint32_t app) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", static_cast<unsigned>(app));
  return UnusableStore("state database " + path.string() +
                       ": not a tubeguard state database (application_id " + buf + ")");
}

// Looks at the header before SQLite does: opening a file lets SQLite recover, and so rewrite,
// a -wal beside it, and a file that is not ours must be left exactly as it was. Gives the page
// size and the bytes reserved at the end of each page (0 when there is no file yet).
void check_header(const std::filesystem::path& path, std::size_t& page, int& reserved) {
  page = 0;
  reserved = 0;
  std::ifstream in(path, std::ios::binary);
  if (!in) return;  // none yet (or unreadable: sqlite3_open says why)
  char h[100];
  in.read(h, sizeof h);
  const std::streamsize n = in.gcount();
  if (n == 0) return;  // empty: SQLite makes it a database
  if (n < static_cast<std::streamsize>(sizeof h) || std::memcmp(h, "SQLite format 3", 16) != 0)
    throw UnusableStore("state database " + path.string() + ": not an SQLite database");
  const auto* u = reinterpret_cast<const unsigned char*>(h);
  const std::uint32_t app = (std::uint32_t{u[68]} << 24) | (std::uint32_t{u[69]} << 16) |
                            (std::uint32_t{u[70]} << 8) | u[71];
  if (app != 0 && app != static_cast<std::uint32_t>(StateStore::kApplicationId))
    throw foreign(path, app);
  page = (std::size_t{u[16]} << 8) | u[17];
  if (page == 1) page = 65536;
  reserved = u[20];
}

// Now in UTC, for file names: 20240131T235959Z.
std::string stamp() {
  char out[32];
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  std::strftime(out, sizeof out, "%Y%m%dT%H%M%SZ", &tm);
  return out;
}

bool is_text(const wal::Record& r, std::size_t i) {
  return i < r.size() && r[i].type == wal::Value::text;
}

bool is_int(const wal::Record& r, std::size_t i) {
  return i < r.size() && r[i].type == wal::Value::integer;
}

// A row of the sessions table, as far as it lies on its page (columns in kSchema's order).
std::optional<StoredSession> session_row(const wal::Record& r) {
  if (r.size() < 11 || !is_text(r, 0)) return std::nullopt;
  StoredSession s;
  s.id = r[0].bytes;
  if (is_text(r, 1)) s.name = r[1].bytes;
  if (is_text(r, 2)) s.document = r[2].bytes;
  if (is_text(r, 3)) s.pace = r[3].bytes;
  s.created =
      r[4].type == wal::Value::real ? r[4].real_value : static_cast<double>(r[4].integer_value);
  s.run = is_int(r, 5) && r[5].integer_value != 0;
  s.progress = is_int(r, 6) ? r[6].integer_value : -1;
  s.state = is_text(r, 7) ? r[7].bytes : "running";
  return s;
}

bool has_seq(const std::vector<StoredCommand>& commands, long seq) {
  return std::any_of(commands.begin(), commands.end(),
                     [seq](const StoredCommand& c) { return c.seq == seq; });
}

// A row of the commands table, if `r` is one, among the lost commands of its session.
void add_lost_command(const wal::Record& r, const std::map<std::string, std::size_t>& index,
                      std::vector<StoredSession>& out) {
  // (A blocks key, session, kind, k0 and rowid, is four columns too, its fourth not text.)
  if (r.size() < 4 || !is_text(r, 0) || !is_int(r, 1) || !is_int(r, 2) || !is_text(r, 3)) return;
  const auto it = index.find(r[0].bytes);
  if (it == index.end()) return;
  StoredSession& s = out[it->second];
  const long seq = r[1].integer_value;
  if (has_seq(s.commands, seq) || has_seq(s.lost_commands, seq)) return;
  s.lost_commands.push_back(
      {seq, r[2].integer_value, is_text(r, 3) ? r[3].bytes : "", is_text(r, 4) ? r[4].bytes : ""});
}

}  // namespace

void StateStore::fail(const std::string& what, int rc) const {
  std::string msg = "state database " + path_.string() + ": " + what + ": " +
                    (db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc));
  if (unusable(rc)) throw UnusableStore(msg);
  if ((rc & 0xff) == SQLITE_BUSY || (rc & 0xff) == SQLITE_LOCKED)
    msg += " (is another tubeguard serve using this state folder?)";
  throw StoreError(msg);
}

void StateStore::exec(const char* sql, const char* what) {
  char* err = nullptr;
  const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, &err);
  if (err) sqlite3_free(err);
  if (rc != SQLITE_OK) fail(what ? std::string(what) : std::string("cannot run ") + sql, rc);
}

sqlite3_stmt* StateStore::prepare(const char* sql) {
  sqlite3_stmt* st = nullptr;
  const int rc = sqlite3_prepare_v3(db_, sql, -1, SQLITE_PREPARE_PERSISTENT, &st, nullptr);
  if (rc != SQLITE_OK) fail(std::string("cannot prepare ") + sql, rc);
  return st;
}

void StateStore::run(sqlite3_stmt* st, const char* what) {
  const int rc = sqlite3_step(st);
  if (rc != SQLITE_DONE && rc != SQLITE_ROW) fail(what, rc);
}

std::unique_ptr<StateStore> StateStore::open(const std::filesystem::path& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw StoreError("state folder " + dir.string() + ": cannot create it: " + ec.message());
  std::unique_ptr<StateStore> s(new StateStore());
  s->path_ = dir / kFileName;
  std::size_t page = 0;
  int reserved = 0;
  check_header(s->path_, page, reserved);
  s->inspect_wal(page, reserved);
  const int rc =
      sqlite3_open_v2(s->path_.c_str(), &s->db_,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) s->fail("cannot open it", rc);
  sqlite3_extended_result_codes(s->db_, 1);
  // One server per state folder: the lock is taken by the first write below and held until
  // the process ends (a killed process loses it with its file descriptors). It also lets WAL
  // keep its index in memory rather than in a -shm file.
  s->exec("PRAGMA locking_mode = EXCLUSIVE");
  s->exec("BEGIN IMMEDIATE", "cannot read it");
  s->check_schema();
  s->exec("COMMIT");
  s->use_wal();
  s->prepare_statements();
  return s;
}

long StateStore::query_int(const char* sql) {
  sqlite3_stmt* st = nullptr;
  int r = sqlite3_prepare_v2(db_, sql, -1, &st, nullptr);
  if (r == SQLITE_OK) r = sqlite3_step(st);
  const long v = r == SQLITE_ROW ? sqlite3_column_int64(st, 0) : 0;
  sqlite3_finalize(st);
  if (r != SQLITE_ROW) fail(std::string("cannot read it (") + sql + ")", r);
  return v;
}

std::string StateStore::query_text(const char* sql, const char* what) {
  sqlite3_stmt* st = nullptr;
  int rc = sqlite3_prepare_v2(db_, sql, -1, &st, nullptr);
  std::string out;
  if (rc == SQLITE_OK && (rc = sqlite3_step(st)) == SQLITE_ROW) out = text(st, 0);
  sqlite3_finalize(st);
  if (rc != SQLITE_ROW) fail(what, rc);
  return out;
}

void StateStore::check_schema() {
  const long app = query_int("PRAGMA application_id");
  const long version = query_int("PRAGMA user_version");
  const long objects = query_int("SELECT count(*) FROM sqlite_schema");
  if (app == 0 && objects == 0) {
    exec(kSchema);
    exec(("PRAGMA application_id = " + std::to_string(kApplicationId)).c_str());
    exec(("PRAGMA user_version = " + std::to_string(kSchemaVersion)).c_str());
  } else if (app != kApplicationId) {
    throw foreign(path_, static_cast<std::uint32_t>(app));
  } else if (version != kSchemaVersion) {
    throw UnusableStore("state database " + path_.string() + ": schema version " +
                        std::to_string(version) + ", this tubeguard reads version " +
                        std::to_string(kSchemaVersion));
  }
  add_key_column();
  add_checkpoint_tables();
  const std::string verdict = query_text("PRAGMA quick_check", "cannot check it");
  if (verdict != "ok")
    throw UnusableStore("state database " + path_.string() + ": damaged: " + verdict);
}

// commands.idempotency_key (a command's Idempotency-Key) came after the first files of schema
// version 1: it is added to those. A version without it reads and writes such a file as before
// (the key NULL).
void StateStore::add_key_column() {
  if (query_int(
          "SELECT count(*) FROM pragma_table_info('commands') WHERE name = 'idempotency_key'") == 0)
    exec("ALTER TABLE commands ADD COLUMN idempotency_key TEXT",
         "cannot add commands.idempotency_key");
}

void StateStore::add_checkpoint_tables() { exec(kCheckpointSchema, "cannot add the checkpoints"); }

void StateStore::use_wal() {
  const std::string mode = query_text("PRAGMA journal_mode = WAL", "cannot switch to WAL");
  if (mode != "wal")
    throw StoreError("state database " + path_.string() + ": journal mode is " + mode +
                     ", not wal");
  // FULL syncs the WAL at every commit: an acknowledged command survives a power cut as well
  // as a killed process (NORMAL would only survive the latter). Commands come at the pace of
  // people and scripts, and progress is written in batches, so the sync costs little.
  exec("PRAGMA synchronous = FULL");
}

void StateStore::prepare_statements() {
  put_session_ = prepare(
      "INSERT INTO sessions (id, name, document, pace, created, run) VALUES (?, ?, ?, ?, ?, ?)");
  append_command_ = prepare(
      "INSERT INTO commands (session, seq, k, command, idempotency_key) VALUES (?, ?, ?, ?, ?)");
  set_progress_ = prepare("UPDATE sessions SET progress = ? WHERE id = ?");
  put_result_ = prepare(
      "UPDATE sessions SET result = ?, description = ?, log = ?, state = ?, progress = ? "
      "WHERE id = ?");
  delete_commands_ = prepare("DELETE FROM commands WHERE session = ?");
  delete_session_ = prepare("DELETE FROM sessions WHERE id = ?");
  append_rows_ =
      prepare("INSERT OR REPLACE INTO blocks (session, kind, k0, n, data) VALUES (?, ?, ?, ?, ?)");
  put_checkpoint_ = prepare(
      "INSERT OR REPLACE INTO checkpoints (session, k, commands, history_from, data) "
      "VALUES (?, ?, ?, ?, ?)");
  read_checkpoint_ = prepare("SELECT data FROM checkpoints WHERE session = ? AND k = ?");
  read_rows_ = prepare(
      "SELECT k0, n, data FROM blocks WHERE session = ? AND kind = ? AND k0 < ? AND k0 + n > ? "
      "ORDER BY k0 DESC");
  // By the key: one row, not a scan of every block.
  rows_end_ =
      prepare("SELECT k0 + n FROM blocks WHERE session = ? AND kind = ? ORDER BY k0 DESC LIMIT 1");
  prune_checkpoints_ = prepare("DELETE FROM checkpoints WHERE session = ? AND k < ?");
  prune_rows_ = prepare("DELETE FROM blocks WHERE session = ? AND kind = ? AND k0 + n <= ?");
  delete_checkpoints_ = prepare("DELETE FROM checkpoints WHERE session = ?");
  delete_rows_ = prepare("DELETE FROM blocks WHERE session = ?");
  begin_ = prepare("BEGIN");
  commit_ = prepare("COMMIT");
  rollback_ = prepare("ROLLBACK");
}

StateStore::~StateStore() {
  if (in_transaction_) sqlite3_step(rollback_);
  for (sqlite3_stmt* st : {put_session_, append_command_, set_progress_, put_result_,
                           delete_commands_, delete_session_, append_rows_, put_checkpoint_,
                           read_checkpoint_, read_rows_, rows_end_, prune_checkpoints_, prune_rows_,
                           delete_checkpoints_, delete_rows_, begin_, commit_, rollback_})
    sqlite3_finalize(st);
  sqlite3_close_v2(db_);
}

void StateStore::inspect_wal(std::size_t page, int reserved) {
  const std::filesystem::path wal = path_.string() + "-wal";
  wal_damage_ = wal::inspect(wal, page, reserved);
  if (!wal_damage_) return;
  // Kept as it was: SQLite writes over the dropped frames.
  const std::filesystem::path copy = path_.string() + "-wal.damaged-" + stamp();
  std::error_code ec;
  if (std::filesystem::copy_file(wal, copy, std::filesystem::copy_options::overwrite_existing, ec))
    wal_copy_ = copy;
}

std::filesystem::path StateStore::move_aside(const std::filesystem::path& dir) {
  const std::filesystem::path db = dir / kFileName;
  std::filesystem::path aside = dir / (std::string(kFileName) + ".unusable-" + stamp());
  std::error_code ec;
  std::filesystem::rename(db, aside, ec);
  if (ec)
    throw StoreError("state database " + db.string() + ": cannot move it aside: " + ec.message());
  for (const char* suffix : {"-wal", "-shm"}) {
    const std::filesystem::path side = db.string() + suffix;
    if (std::filesystem::exists(side, ec))
      std::filesystem::rename(side, aside.string() + suffix, ec);
  }
  return aside;
}

void StateStore::put_session(const std::string& id, const std::string& name,
                             const std::string& document, const std::string& pace, double created,
                             bool is_run) {
  Bound b(put_session_);
  b(id)(name)(document)(pace)(created)(static_cast<long>(is_run));
  run(put_session_, "cannot store session");
}

void StateStore::append_command(const std::string& id, long seq, long k, const std::string& command,
                                const std::string& key) {
  Bound b(append_command_);
  b(id)(seq)(k)(command);
  if (key.empty()) {
    b.null();
  } else {
    b(key);
  }
  run(append_command_, "cannot store command");
}

void StateStore::set_progress(const std::string& id, long k) {
  Bound b(set_progress_);
  b(k)(id);
  run(set_progress_, "cannot store progress");
}

void StateStore::put_result(const std::string& id, const std::string& state, long k,
                            const std::string& result, const std::string& description,
                            const std::string& log) {
  const bool own = !in_transaction_;
  if (own) begin();
  try {
    {
      Bound b(put_result_);
      b(result)(description)(log)(state)(k)(id);
      run(put_result_, "cannot store result");
    }
    delete_kept(id,
                true);  // an ended session's samples are not kept; an external plant's record is
  } catch (...) {
    if (own) rollback();
    throw;
  }
  if (own) commit();
}

void StateStore::delete_kept(const std::string& id, bool keep_exchanges) {
  for (sqlite3_stmt* st : {delete_checkpoints_, delete_rows_}) {
    if (keep_exchanges && st == delete_rows_) break;
    Bound b(st);
    b(id);
    run(st, "cannot delete checkpoints");
  }
  if (!keep_exchanges) return;
  for (const RowKind kind : {RowKind::samples, RowKind::history}) {
    Bound b(prune_rows_);
    b(id)(static_cast<long>(kind))(std::numeric_limits<long>::max());
    run(prune_rows_, "cannot delete rows");
  }
}

void StateStore::delete_session(const std::string& id) {
  const bool own = !in_transaction_;
  if (own) begin();
  try {
    {
      Bound b(delete_commands_);
      b(id);
      run(delete_commands_, "cannot delete commands");
    }
    {
      Bound b(delete_session_);
      b(id);
      run(delete_session_, "cannot delete session");
    }
    delete_kept(id);
  } catch (...) {
    if (own) rollback();
    throw;
  }
  if (own) commit();
}

void StateStore::begin() {
  if (in_transaction_) throw StoreError("state database: a transaction is already open");
  run(begin_, "cannot begin");
  sqlite3_reset(begin_);
  in_transaction_ = true;
}

void StateStore::commit() {
  const int rc = sqlite3_step(commit_);
  sqlite3_reset(commit_);
  if (rc != SQLITE_DONE) {
    // A failed COMMIT may leave the transaction open: end it, so the next call starts clean.
    if (!sqlite3_get_autocommit(db_)) {
      sqlite3_step(rollback_);
      sqlite3_reset(rollback_);
    }
    in_transaction_ = false;
    fail("cannot commit", rc);
  }
  in_transaction_ = false;
}

void StateStore::rollback() {
  if (!in_transaction_) return;
  in_transaction_ = false;
  if (!sqlite3_get_autocommit(db_)) {
    sqlite3_step(rollback_);
    sqlite3_reset(rollback_);
  }
}

api::State StoredSession::stored_state() const {
  if (state == "running") return api::State::running;
  return state == "finished" ? api::State::finished : api::State::failed;
}

std::vector<StoredSession> StateStore::load() {
  std::vector<StoredSession> out;
  std::map<std::string, std::size_t> index;
  sqlite3_stmt* st = prepare(
      "SELECT id, name, document, pace, created, run, progress, state, result, description, "
      "log FROM sessions ORDER BY rowid");
  int rc;
  while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
    StoredSession s;
    s.id = text(st, 0);
    s.name = text(st, 1);
    s.document = text(st, 2);
    s.pace = text(st, 3);
    s.created = sqlite3_column_double(st, 4);
    s.run = sqlite3_column_int(st, 5) != 0;
    s.progress = sqlite3_column_int64(st, 6);
    s.state = text(st, 7);
    s.result = text(st, 8);
    s.description = text(st, 9);
    s.log = text(st, 10);
    index[s.id] = out.size();
    out.push_back(std::move(s));
  }
  sqlite3_finalize(st);
  if (rc != SQLITE_DONE) fail("cannot read sessions", rc);
  st = prepare(
      "SELECT session, seq, k, command, idempotency_key FROM commands ORDER BY session, seq");
  while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
    auto it = index.find(text(st, 0));
    if (it == index.end()) continue;  // left by a delete that did not finish: harmless
    out[it->second].commands.push_back(
        {sqlite3_column_int64(st, 1), sqlite3_column_int64(st, 2), text(st, 3), text(st, 4)});
  }
  sqlite3_finalize(st);
  if (rc != SQLITE_DONE) fail("cannot read commands", rc);
  load_checkpoints(out, index);
  add_wal_losses(out);
  return out;
}

void StateStore::add_wal_losses(std::vector<StoredSession>& out) const {
  if (!wal_damage_) return;
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < out.size(); ++i) index[out[i].id] = i;
  for (const wal::Record& r : wal_damage_->table_rows) {
    std::optional<StoredSession> row = session_row(r);
    if (!row) continue;
    const auto it = index.find(row->id);
    if (it == index.end()) {
      row->vanished = true;
      index[row->id] = out.size();
      out.push_back(std::move(*row));
      continue;
    }
    StoredSession& s = out[it->second];
    if (s.vanished) {
      s.progress = std::max(s.progress, row->progress);
    } else if (row->progress > s.progress) {
      s.lost_progress = std::max(s.lost_progress, row->progress);
    }
  }
  for (const wal::Record& r : wal_damage_->index_rows) add_lost_command(r, index, out);
  for (StoredSession& s : out)
    std::sort(s.lost_commands.begin(), s.lost_commands.end(),
              [](const StoredCommand& a, const StoredCommand& b) { return a.seq < b.seq; });
}

}  // namespace tubeguard::server
