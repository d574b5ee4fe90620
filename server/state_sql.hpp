// The SQL helpers the state store's files share: binding a statement's values and reading a
// text column.
#pragma once

#include <sqlite3.h>

#include <span>
#include <string>

namespace tubeguard::server::state_sql {

inline std::string text(sqlite3_stmt* st, int col) {
  const auto* p = sqlite3_column_text(st, col);
  return p ? std::string(reinterpret_cast<const char*>(p), sqlite3_column_bytes(st, col)) : "";
}

// Binds values by position and resets the statement on the way out, so that a statement left
// half-run by an error does not hold a read lock.
class Bound {
 public:
  explicit Bound(sqlite3_stmt* st) : st_(st) {}
  ~Bound() {
    sqlite3_reset(st_);
    sqlite3_clear_bindings(st_);
  }
  Bound& operator()(const std::string& s) {
    sqlite3_bind_text(st_, ++i_, s.data(), static_cast<int>(s.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Bound& operator()(long v) {
    sqlite3_bind_int64(st_, ++i_, v);
    return *this;
  }
  Bound& operator()(double v) {
    sqlite3_bind_double(st_, ++i_, v);
    return *this;
  }
  Bound& operator()(std::span<const unsigned char> b) {
    sqlite3_bind_blob64(st_, ++i_, b.data(), b.size(), SQLITE_TRANSIENT);
    return *this;
  }
  Bound& null() {
    sqlite3_bind_null(st_, ++i_);
    return *this;
  }

 private:
  sqlite3_stmt* st_;
  int i_ = 0;
};

}  // namespace tubeguard::server::state_sql
