// SQL run on a state database with SQLite itself, as another program (or a damaged disk) would
// leave the file: for the tests that tamper with what the server stored.
#pragma once

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <string>
#include <vector>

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

// The integer columns of every row `sql` selects, in order.
inline std::vector<std::vector<long>> sql_rows(const std::string& db, const std::string& sql) {
  std::vector<std::vector<long>> rows;
  sqlite3* h = nullptr;
  sqlite3_stmt* st = nullptr;
  if (sqlite3_open(db.c_str(), &h) == SQLITE_OK &&
      sqlite3_prepare_v2(h, sql.c_str(), -1, &st, nullptr) == SQLITE_OK)
    while (sqlite3_step(st) == SQLITE_ROW) {
      std::vector<long>& row = rows.emplace_back();
      for (int i = 0; i < sqlite3_column_count(st); ++i) row.push_back(sqlite3_column_int64(st, i));
    }
  sqlite3_finalize(st);
  sqlite3_close(h);
  return rows;
}

// The first column of the first row, or -1 when there is none.
inline long sql_int(const std::string& db, const std::string& sql) {
  const auto rows = sql_rows(db, sql);
  return rows.empty() || rows[0].empty() ? -1 : rows[0][0];
}

}  // namespace tubeguard::test
