// Tests of the service's state database (server/state.hpp) on real files: what is written comes
// back after reopening, a process killed while writing loses nothing it had committed, and a
// file that is damaged, another program's or in use is recognised as such and left untouched.
#include "server/state.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "sql.hpp"

namespace tubeguard::server {
namespace {

namespace fs = std::filesystem;

class StateStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (fs::temp_directory_path() / "tubeguard-state-XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path db() const { return dir_ / StateStore::kFileName; }

  // Runs SQL on the file with SQLite itself, as another program would.
  void raw(const std::string& sql) const { test::run_sql(db().string(), sql); }
  long raw_int(const std::string& sql) const { return test::sql_int(db().string(), sql); }
  std::string bytes(const fs::path& p) const {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
  }

  fs::path dir_;
};

TEST_F(StateStoreTest, AFreshFolderGetsAnEmptyTaggedDatabaseInWalMode) {
  const fs::path nested = dir_ / "var" / "lib" / "tubeguard";
  {
    auto s = StateStore::open(nested);
    EXPECT_EQ(s->path(), nested / "tubeguard.db");
    EXPECT_TRUE(s->load().empty());
  }
  dir_ = nested;  // for raw()
  EXPECT_EQ(raw_int("PRAGMA application_id"), StateStore::kApplicationId);
  EXPECT_EQ(raw_int("PRAGMA user_version"), StateStore::kSchemaVersion);
  // WAL is recorded in the file header: every later open uses it.
  sqlite3* h = nullptr;
  sqlite3_open(db().c_str(), &h);
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(h, "PRAGMA journal_mode", -1, &st, nullptr);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)), "wal");
  sqlite3_finalize(st);
  sqlite3_close(h);
}

TEST_F(StateStoreTest, SessionsCommandsProgressAndResultsComeBackAfterReopening) {
  {
    auto s = StateStore::open(dir_);
    s->put_session("a1", "first", R"({"name":"first","duration":10})", "\"max\"", 1700000000.5);
    s->put_session("b2", "second", R"({"name":"second","duration":20})", "1", 1700000001.0);
    s->put_session("c3", "", R"({"duration":5})", "\"max\"", 1700000002.0, true);
    s->append_command("b2", 0, 7, R"({"cmd":"pause"})");
    s->append_command("a1", 0, 3, R"({"cmd":"set","params":{"detector.delta":0.02}})");
    s->append_command("b2", 1, 7, R"({"cmd":"step","n":5})");
    s->append_command("b2", 2, 12, R"({"cmd":"resume"})");
    s->set_progress("b2", 40);
    s->set_progress("b2", 55);
    s->put_result("c3", "finished", 50, R"({"ok":true,"steps":50})", R"({"state":"finished"})",
                  R"([{"seq":0}])");
  }
  auto s = StateStore::open(dir_);
  const auto all = s->load();
  ASSERT_EQ(all.size(), 3u);
  // Oldest first, whatever the ids.
  EXPECT_EQ(all[0].id, "a1");
  EXPECT_EQ(all[1].id, "b2");
  EXPECT_EQ(all[2].id, "c3");
  EXPECT_EQ(all[0].name, "first");
  EXPECT_EQ(all[0].document, R"({"name":"first","duration":10})");
  EXPECT_EQ(all[0].pace, "\"max\"");
  EXPECT_DOUBLE_EQ(all[0].created, 1700000000.5);
  EXPECT_FALSE(all[0].run);
  EXPECT_EQ(all[0].state, "running");
  EXPECT_EQ(all[0].result, "");
  ASSERT_EQ(all[0].commands.size(), 1u);
  EXPECT_EQ(all[0].commands[0].k, 3);
  EXPECT_EQ(all[0].commands[0].command, R"({"cmd":"set","params":{"detector.delta":0.02}})");

  EXPECT_EQ(all[1].progress, 55);
  ASSERT_EQ(all[1].commands.size(), 3u);
  for (long i = 0; i < 3; ++i) EXPECT_EQ(all[1].commands[i].seq, i);
  EXPECT_EQ(all[1].commands[1].command, R"({"cmd":"step","n":5})");
  EXPECT_EQ(all[1].commands[2].k, 12);

  EXPECT_TRUE(all[2].run);
  EXPECT_EQ(all[2].state, "finished");
  EXPECT_EQ(all[2].progress, 50);
  EXPECT_EQ(all[2].result, R"({"ok":true,"steps":50})");
  EXPECT_EQ(all[2].description, R"({"state":"finished"})");
  EXPECT_EQ(all[2].log, R"([{"seq":0}])");
}

// Rows of `n` steps from k0, `width` values each, made to be told apart bit for bit (a
// negative zero, a subnormal, the largest double).
std::vector<double> rows(long k0, long n, int width) {
  std::vector<double> v;
  for (long k = k0; k < k0 + n; ++k)
    for (int i = 0; i < width; ++i)
      v.push_back(i == 0   ? static_cast<double>(k)
                  : i == 1 ? -0.0
                  : i == 2 ? 4.9e-324 * static_cast<double>(k + 1)
                  : i == 3 ? 1.7976931348623157e308
                           : 0.1 * static_cast<double>(k) + i);
  return v;
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

TEST_F(StateStoreTest, CheckpointsAndRowsComeBackBitForBitAndGoWithTheSessionOrItsEnd) {
  const std::vector<unsigned char> cp1 = {1, 2, 3, 0, 255}, cp2(70000, 7);
  {
    auto s = StateStore::open(dir_);
    s->put_session("a1", "a", R"({"name":"a"})", "1", 1.0);
    s->put_session("b2", "b", R"({"name":"b"})", "1", 2.0);
    s->begin();
    s->append_rows("a1", RowKind::samples, 0, 10, rows(0, 10, 5));
    s->append_rows("a1", RowKind::samples, 10, 15, rows(10, 15, 5));
    s->append_rows("a1", RowKind::history, 0, 25, rows(0, 25, 3));
    s->put_checkpoint("a1", {10, 2, 0}, cp1);
    s->put_checkpoint("a1", {20, 3, 4}, cp2);
    s->append_rows("b2", RowKind::samples, 0, 5000, rows(0, 5000, 5));  // two blocks
    s->commit();
  }
  auto s = StateStore::open(dir_);
  const auto all = s->load();
  ASSERT_EQ(all.size(), 2u);
  ASSERT_EQ(all[0].checkpoints.size(), 2u);  // newest first
  EXPECT_EQ(all[0].checkpoints[0].k, 20);
  EXPECT_EQ(all[0].checkpoints[0].commands, 3);
  EXPECT_EQ(all[0].checkpoints[0].history_from, 4);
  EXPECT_EQ(all[0].checkpoints[1].k, 10);
  EXPECT_EQ(s->rows_end("a1", RowKind::samples), 25);
  EXPECT_EQ(s->rows_end("a1", RowKind::history), 25);
  EXPECT_EQ(s->rows_end("b2", RowKind::samples), 5000);
  EXPECT_EQ(s->rows_end("b2", RowKind::history), 0);
  EXPECT_TRUE(s->read_checkpoint("a1", 10) == cp1);
  EXPECT_TRUE(s->read_checkpoint("a1", 20) == cp2);
  EXPECT_TRUE(s->read_checkpoint("a1", 15).empty());

  long first = -1;
  EXPECT_TRUE(same_bits(s->read_rows("a1", RowKind::samples, 3, 22, 5, first), rows(3, 19, 5)));
  EXPECT_EQ(first, 3);
  EXPECT_TRUE(same_bits(s->read_rows("a1", RowKind::history, 4, 20, 3, first), rows(4, 16, 3)));
  EXPECT_TRUE(same_bits(s->read_rows("b2", RowKind::samples, 0, 5000, 5, first), rows(0, 5000, 5)));
  EXPECT_EQ(first, 0);
  // Rows of another width are not these.
  s->read_rows("a1", RowKind::samples, 0, 25, 4, first);
  EXPECT_EQ(first, 25);

  // The older checkpoint, and the rows only it needed, go.
  s->prune("a1", 20, 10, 4);
  EXPECT_TRUE(s->read_checkpoint("a1", 10).empty());
  EXPECT_FALSE(s->read_checkpoint("a1", 20).empty());
  EXPECT_TRUE(s->read_rows("a1", RowKind::samples, 0, 25, 5, first).size() == 15u * 5);
  EXPECT_EQ(first, 10);
  // An ended session keeps neither; a deleted one neither.
  s->put_result("a1", "finished", 25, "{}", "{}", "[]");
  EXPECT_TRUE(s->read_checkpoint("a1", 20).empty());
  EXPECT_TRUE(s->read_rows("a1", RowKind::history, 0, 25, 3, first).empty());
  s.reset();
  EXPECT_EQ(raw_int("SELECT count(*) FROM blocks WHERE session = 'b2'"), 2);  // in two blocks
  s = StateStore::open(dir_);
  s->delete_session("b2");
  s.reset();
  EXPECT_EQ(raw_int("SELECT count(*) FROM checkpoints"), 0);
  EXPECT_EQ(raw_int("SELECT count(*) FROM blocks"), 0);
}

TEST_F(StateStoreTest, RowsAreReadBackFromTheirEndToAGapOrADamagedBlock) {
  {
    auto s = StateStore::open(dir_);
    s->put_session("a1", "a", R"({"name":"a"})", "1", 1.0);
    for (long k0 = 0; k0 < 100; k0 += 10)
      s->append_rows("a1", RowKind::samples, k0, 10, rows(k0, 10, 4));
  }
  raw("DELETE FROM blocks WHERE k0 = 30; UPDATE blocks SET data = x'00112233' WHERE k0 = 70");
  auto s = StateStore::open(dir_);
  long first = -1;
  EXPECT_TRUE(same_bits(s->read_rows("a1", RowKind::samples, 0, 100, 4, first), rows(80, 20, 4)));
  EXPECT_EQ(first, 80);
  EXPECT_TRUE(same_bits(s->read_rows("a1", RowKind::samples, 0, 65, 4, first), rows(40, 25, 4)));
  EXPECT_EQ(first, 40);
}

TEST_F(StateStoreTest, AnOlderFileGetsTheCheckpointTables) {
  {
    auto s = StateStore::open(dir_);
    s->put_session("a1", "a", R"({"name":"a"})", "1", 1.0);
  }
  raw("DROP TABLE checkpoints; DROP TABLE blocks");
  auto s = StateStore::open(dir_);
  EXPECT_EQ(s->load().size(), 1u);
  s->put_checkpoint("a1", {5, 0, 0}, std::vector<unsigned char>{9});
  EXPECT_EQ(s->load()[0].checkpoints.size(), 1u);
}

TEST_F(StateStoreTest, ADeletedSessionLeavesNeitherItselfNorItsCommands) {
  auto s = StateStore::open(dir_);
  s->put_session("a", "", "{}", "\"max\"", 1.0);
  s->put_session("b", "", "{}", "\"max\"", 2.0);
  s->append_command("a", 0, 0, R"({"cmd":"pause"})");
  s->append_command("b", 0, 0, R"({"cmd":"pause"})");
  s->delete_session("a");
  const auto all = s->load();
  ASSERT_EQ(all.size(), 1u);
  EXPECT_EQ(all[0].id, "b");
  EXPECT_EQ(all[0].commands.size(), 1u);
  s.reset();
  EXPECT_EQ(raw_int("SELECT count(*) FROM commands"), 1);
}

TEST_F(StateStoreTest, WritesGroupedInATransactionLandTogetherOrNotAtAll) {
  auto s = StateStore::open(dir_);
  s->put_session("a", "", "{}", "\"max\"", 1.0);
  s->begin();
  s->set_progress("a", 10);
  s->append_command("a", 0, 10, R"({"cmd":"pause"})");
  s->rollback();
  EXPECT_EQ(s->load()[0].progress, 0);
  EXPECT_TRUE(s->load()[0].commands.empty());
  s->begin();
  s->set_progress("a", 20);
  s->append_command("a", 0, 20, R"({"cmd":"pause"})");
  s->delete_session("a");  // inside the open transaction, not a nested one
  s->put_session("b", "", "{}", "\"max\"", 2.0);
  s->commit();
  const auto all = s->load();
  ASSERT_EQ(all.size(), 1u);
  EXPECT_EQ(all[0].id, "b");
}

TEST_F(StateStoreTest, ACommandStoredTwiceWithTheSameSeqIsRefused) {
  auto s = StateStore::open(dir_);
  s->put_session("a", "", "{}", "\"max\"", 1.0);
  s->append_command("a", 0, 1, R"({"cmd":"pause"})");
  EXPECT_THROW(s->append_command("a", 0, 2, R"({"cmd":"resume"})"), StoreError);
  // The store is still usable after the error.
  s->append_command("a", 1, 2, R"({"cmd":"resume"})");
  EXPECT_EQ(s->load()[0].commands.size(), 2u);
}

TEST_F(StateStoreTest, EveryCommandCommittedBeforeTheWriterIsKilledComesBack) {
  int acks[2];
  ASSERT_EQ(pipe(acks), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    close(acks[0]);
    auto s = StateStore::open(dir_);
    s->put_session("a", "", "{}", "\"max\"", 1.0);
    for (long seq = 0;; ++seq) {
      s->append_command("a", seq, seq * 3, R"({"cmd":"ack_alarm"})");
      if (seq % 16 == 0) {
        s->begin();
        s->set_progress("a", seq * 3);
        s->commit();
      }
      // Acknowledged only once committed, as the service does.
      if (write(acks[1], &seq, sizeof seq) != sizeof seq) _exit(1);
    }
  }
  close(acks[1]);
  long acked = -1, seq = 0;
  while (acked < 200 && read(acks[0], &seq, sizeof seq) == sizeof seq) acked = seq;
  kill(child, SIGKILL);
  while (read(acks[0], &seq, sizeof seq) == sizeof seq) acked = seq;  // sent before it died
  close(acks[0]);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));

  auto s = StateStore::open(dir_);  // also: the killed writer's lock went with it
  EXPECT_FALSE(s->wal_damage()) << "a kill is not damage: a transaction it cut off was never "
                                   "committed";
  const auto all = s->load();
  ASSERT_EQ(all.size(), 1u);
  const auto& cmds = all[0].commands;
  ASSERT_GE(static_cast<long>(cmds.size()), acked + 1);
  for (std::size_t i = 0; i < cmds.size(); ++i) {
    EXPECT_EQ(cmds[i].seq, static_cast<long>(i));
    EXPECT_EQ(cmds[i].k, static_cast<long>(i) * 3);
  }
  EXPECT_LE(all[0].progress, static_cast<long>(cmds.size() - 1) * 3);
}

// A writer that ends without closing (as a killed server does), leaving its WAL: session "a"
// with commands 0..4, then (after the WAL size it sends through `mark`) session "b" with
// commands 0..2 and a's 5..9, and a's progress.
void write_and_vanish(const fs::path& dir, int mark) {
  auto s = StateStore::open(dir);
  s->put_session("a", "first", R"({"name":"first"})", "\"manual\"", 1.0);
  for (long seq = 0; seq < 5; ++seq) s->append_command("a", seq, seq, R"({"cmd":"ack_alarm"})");
  const auto size = static_cast<long>(fs::file_size(dir / "tubeguard.db-wal"));
  if (write(mark, &size, sizeof size) != sizeof size) _exit(1);
  s->put_session("b", "second", R"({"name":"second","pace":"manual"})", "\"manual\"", 2.0);
  for (long seq = 0; seq < 3; ++seq) s->append_command("b", seq, 10 + seq, R"({"cmd":"pause"})");
  for (long seq = 5; seq < 10; ++seq) s->append_command("a", seq, seq, R"({"cmd":"ack_alarm"})");
  s->set_progress("a", 9);
  _exit(0);
}

// Bytes of `file` from `at` replaced by `n` others.
void overwrite(const fs::path& file, std::uintmax_t at, std::size_t n) {
  std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(static_cast<std::streamoff>(at));
  const std::string junk(n, '\x5a');
  f.write(junk.data(), static_cast<std::streamsize>(n));
}

TEST_F(StateStoreTest, AWalFrameDamagedInTheMiddleNamesWhatSqliteDropsAfterIt) {
  int mark[2];
  ASSERT_EQ(pipe(mark), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) write_and_vanish(dir_, mark[1]);
  long size = 0;
  ASSERT_EQ(read(mark[0], &size, sizeof size), static_cast<ssize_t>(sizeof size));
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  const fs::path wal = db().string() + "-wal";
  const std::uintmax_t frame = 24 + 4096;
  ASSERT_EQ((fs::file_size(wal) - 32) % frame, 0u) << "not 4096-byte pages";
  const std::uintmax_t first = (static_cast<std::uintmax_t>(size) - 32) / frame;  // from 0
  ASSERT_GT((fs::file_size(wal) - 32) / frame, first + 3) << "nothing after the mark";
  overwrite(wal, 32 + first * frame + 24 + 1000, 16);
  const std::string damaged = bytes(wal);

  auto s = StateStore::open(dir_);
  ASSERT_TRUE(s->wal_damage());
  const wal::Damage& d = *s->wal_damage();
  EXPECT_EQ(d.first_bad_frame, static_cast<long>(first) + 1);
  EXPECT_EQ(d.lost_commits, 1 + 3 + 5 + 1);  // b, its commands, a's, a's progress
  EXPECT_EQ(d.unreadable, 1);
  ASSERT_FALSE(s->wal_copy().empty());
  EXPECT_EQ(bytes(s->wal_copy()), damaged);

  const auto all = s->load();
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].id, "a");
  EXPECT_FALSE(all[0].vanished);
  EXPECT_EQ(all[0].commands.size(), 5u);  // what SQLite kept
  ASSERT_EQ(all[0].lost_commands.size(), 5u);
  for (long i = 0; i < 5; ++i) {
    EXPECT_EQ(all[0].lost_commands[i].seq, 5 + i);
    EXPECT_EQ(all[0].lost_commands[i].k, 5 + i);
    EXPECT_EQ(all[0].lost_commands[i].command, R"({"cmd":"ack_alarm"})");
  }
  EXPECT_EQ(all[0].progress, 0);
  EXPECT_EQ(all[0].lost_progress, 9);
  EXPECT_EQ(all[1].id, "b");
  EXPECT_TRUE(all[1].vanished);
  EXPECT_EQ(all[1].name, "second");
  EXPECT_EQ(all[1].document, R"({"name":"second","pace":"manual"})");
  EXPECT_EQ(all[1].pace, "\"manual\"");
  EXPECT_DOUBLE_EQ(all[1].created, 2.0);
  ASSERT_EQ(all[1].lost_commands.size(), 3u);
  EXPECT_EQ(all[1].lost_commands[2].k, 12);
}

TEST_F(StateStoreTest, AWalWhoseLastFrameIsCutOrDamagedHasLostNothingCommitted) {
  // The last frame is the commit of the last transaction: cut off or damaged, it is what a
  // crash during that write leaves, and that transaction was never acknowledged.
  for (const bool cut : {true, false}) {
    int mark[2];
    ASSERT_EQ(pipe(mark), 0);
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) write_and_vanish(dir_, mark[1]);
    int status = 0;
    waitpid(child, &status, 0);
    close(mark[0]);
    close(mark[1]);
    const fs::path wal = db().string() + "-wal";
    const std::uintmax_t size = fs::file_size(wal);
    if (cut) {
      fs::resize_file(wal, size - 1000);
    } else {
      overwrite(wal, size - 1000, 16);
    }
    auto s = StateStore::open(dir_);
    EXPECT_FALSE(s->wal_damage()) << (cut ? "cut" : "damaged");
    const auto all = s->load();
    ASSERT_EQ(all.size(), 2u);
    EXPECT_EQ(all[0].commands.size(), 10u);
    EXPECT_EQ(all[0].progress, 0);  // the one transaction that was cut off
    EXPECT_TRUE(all[0].lost_commands.empty());
    s.reset();
    fs::remove(db());
  }
}

TEST_F(StateStoreTest, ACommandsIdempotencyKeyComesBackAndAnOlderFileGetsItsColumn) {
  // A file as the first servers of schema version 1 left it: commands without a key.
  raw("CREATE TABLE sessions (id TEXT PRIMARY KEY, name TEXT NOT NULL, document TEXT NOT NULL, "
      "pace TEXT NOT NULL, created REAL NOT NULL, run INTEGER NOT NULL DEFAULT 0, progress "
      "INTEGER NOT NULL DEFAULT 0, state TEXT NOT NULL DEFAULT 'running', result TEXT, "
      "description TEXT, log TEXT); CREATE TABLE commands (session TEXT NOT NULL, seq INTEGER NOT "
      "NULL, k INTEGER NOT NULL, command TEXT NOT NULL, PRIMARY KEY (session, seq)) WITHOUT ROWID; "
      "INSERT INTO sessions (id, name, document, pace, created) VALUES ('a', '', '{}', "
      "'\"max\"', 1.0); INSERT INTO commands VALUES ('a', 0, 0, '{\"cmd\":\"pause\"}'); "
      "PRAGMA application_id = " +
      std::to_string(StateStore::kApplicationId) + "; PRAGMA user_version = 1");
  {
    auto s = StateStore::open(dir_);
    s->append_command("a", 1, 0, R"({"cmd":"resume"})", "retry-7");
    s->append_command("a", 2, 0, R"({"cmd":"ack_alarm"})");
  }
  auto s = StateStore::open(dir_);
  const auto all = s->load();
  ASSERT_EQ(all.size(), 1u);
  ASSERT_EQ(all[0].commands.size(), 3u);
  EXPECT_EQ(all[0].commands[0].key, "");
  EXPECT_EQ(all[0].commands[1].key, "retry-7");
  EXPECT_EQ(all[0].commands[1].command, R"({"cmd":"resume"})");
  EXPECT_EQ(all[0].commands[2].key, "");
  s.reset();
  EXPECT_EQ(raw_int("SELECT count(*) FROM commands WHERE idempotency_key IS NULL"), 2);
  EXPECT_EQ(raw_int("PRAGMA user_version"), 1);
}

TEST_F(StateStoreTest, ASecondServerOnTheSameFolderIsRefusedWhileTheFirstHoldsIt) {
  auto first = StateStore::open(dir_);
  first->put_session("a", "", "{}", "\"max\"", 1.0);
  try {
    StateStore::open(dir_);
    ADD_FAILURE() << "opened twice";
  } catch (const UnusableStore& e) {
    ADD_FAILURE() << "a busy file is not an unusable one: " << e.what();
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("another tubeguard serve"), std::string::npos) << e.what();
  }
  first.reset();
  EXPECT_EQ(StateStore::open(dir_)->load().size(), 1u);
}

TEST_F(StateStoreTest, AnotherProgramsDatabaseIsRecognisedAndLeftAsItWas) {
  raw("CREATE TABLE notes (body TEXT); INSERT INTO notes VALUES ('mine')");
  const std::string before = bytes(db());
  try {
    StateStore::open(dir_);
    ADD_FAILURE() << "opened a foreign database";
  } catch (const UnusableStore& e) {
    EXPECT_NE(std::string(e.what()).find("not a tubeguard state database"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find(db().string()), std::string::npos) << e.what();
  }
  EXPECT_EQ(bytes(db()), before);
}

TEST_F(StateStoreTest, AFileThatIsNotADatabaseIsUnusable) {
  std::ofstream(db(), std::ios::binary) << std::string(8192, 'x');
  EXPECT_THROW(StateStore::open(dir_), UnusableStore);
  EXPECT_EQ(bytes(db()), std::string(8192, 'x'));
}

TEST_F(StateStoreTest, ADamagedDatabaseIsUnusable) {
  {
    auto s = StateStore::open(dir_);
    for (int i = 0; i < 200; ++i) {
      const std::string id = "s" + std::to_string(i);
      s->put_session(id, id, std::string(500, 'd'), "\"max\"", i);
      s->append_command(id, 0, i, R"({"cmd":"pause"})");
    }
  }
  ASSERT_FALSE(fs::exists(db().string() + "-wal"));  // checkpointed on close
  ASSERT_GT(fs::file_size(db()), 16u * 4096u);
  {
    // Garbage over a page in the middle of the tables.
    std::fstream f(db(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(8 * 4096);
    const std::string junk(4096, '\x5a');
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  EXPECT_THROW(StateStore::open(dir_), UnusableStore);
}

TEST_F(StateStoreTest, ADatabaseOfANewerSchemaIsUnusable) {
  StateStore::open(dir_);
  raw("PRAGMA user_version = " + std::to_string(StateStore::kSchemaVersion + 1));
  try {
    StateStore::open(dir_);
    ADD_FAILURE() << "opened a newer schema";
  } catch (const UnusableStore& e) {
    EXPECT_NE(std::string(e.what()).find("schema version 2"), std::string::npos) << e.what();
  }
}

TEST_F(StateStoreTest, AnUnusableFileMovedAsideMakesRoomForAFreshDatabase) {
  std::ofstream(db(), std::ios::binary) << "not sqlite at all, just text of some length......";
  std::ofstream(db().string() + "-wal", std::ios::binary) << "stray";
  ASSERT_THROW(StateStore::open(dir_), UnusableStore);
  const fs::path aside = StateStore::move_aside(dir_);
  EXPECT_EQ(aside.parent_path(), dir_);
  EXPECT_EQ(aside.filename().string().rfind("tubeguard.db.unusable-", 0), 0u) << aside;
  EXPECT_EQ(bytes(aside), "not sqlite at all, just text of some length......");
  EXPECT_EQ(bytes(aside.string() + "-wal"), "stray");
  EXPECT_FALSE(fs::exists(db().string() + "-wal"));
  auto s = StateStore::open(dir_);
  EXPECT_TRUE(s->load().empty());
}

TEST_F(StateStoreTest, AFolderThatCannotBeMadeIsAClearError) {
  std::ofstream(dir_ / "file") << "x";
  try {
    StateStore::open(dir_ / "file" / "sub");
    ADD_FAILURE() << "opened below a file";
  } catch (const UnusableStore&) {
    ADD_FAILURE() << "not a file problem";
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("state folder"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tubeguard::server
