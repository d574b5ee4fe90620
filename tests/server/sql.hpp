// SQL run on a state database with SQLite itself, as another program (or a damaged disk) would
// leave the file: for the tests that tamper with what the server stored.
#pragma once

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <string>

namespace tubeguard::test {

inline void run_sql(const std::string& db, const std::string& sql) {
  sqlite3* h = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &h), SQLITE_OK);
  char* err = nullptr;
  const int rc = sqlite3_exec(h, sql.c_str(), nullptr, nullptr, &err);
  const std::string msg = err ? err : "";
  sqlite3_free(err);
  sqlite3_close(h);
  ASSERT_EQ(rc, SQLITE_OK) << msg;
}

}  // namespace tubeguard::test
