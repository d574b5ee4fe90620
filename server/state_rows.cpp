// The state store's checkpoints and blocks of rows: written, pruned, read back and listed at
// load.
#include <sqlite3.h>
#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <map>

#include "server/state.hpp"
#include "server/state_sql.hpp"

namespace tubeguard::server {

using state_sql::Bound;
using state_sql::text;

namespace {

// A block's rows: little-endian doubles (their 64-bit patterns), deflated (zlib). Sample rows
// shrink to about a third (constant columns, neighbouring values), so that several blocks of a
// second's rows share a page.
std::vector<unsigned char> encode_values(std::span<const double> values) {
  std::vector<unsigned char> raw(values.size() * 8);
  for (std::size_t i = 0; i < values.size(); ++i) {
    const auto bits = std::bit_cast<std::uint64_t>(values[i]);
    for (int b = 0; b < 8; ++b) raw[i * 8 + b] = static_cast<unsigned char>(bits >> (8 * b));
  }
  uLongf size = compressBound(static_cast<uLong>(raw.size()));
  std::vector<unsigned char> out(size);
  if (compress2(out.data(), &size, raw.data(), static_cast<uLong>(raw.size()), 1) != Z_OK)
    throw StoreError("state database: cannot compress samples");
  out.resize(size);
  return out;
}

// The `n` values of a block, or false if its bytes are not that (damaged).
bool decode_values(const unsigned char* p, std::size_t bytes, std::size_t n,
                   std::vector<double>& out) {
  std::vector<unsigned char> raw(n * 8);
  uLongf size = static_cast<uLongf>(raw.size());
  if (uncompress(raw.data(), &size, p, static_cast<uLong>(bytes)) != Z_OK || size != raw.size())
    return false;
  out.reserve(out.size() + n);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint64_t bits = 0;
    for (int b = 7; b >= 0; --b) bits = (bits << 8) | raw[i * 8 + b];
    out.push_back(std::bit_cast<double>(bits));
  }
  return true;
}

}  // namespace

void StateStore::append_rows(const std::string& id, RowKind kind, long k0, long n,
                             std::span<const double> values) {
  if (n <= 0) return;
  const std::size_t width = values.size() / static_cast<std::size_t>(n);
  for (long i = 0; i < n; i += kMaxBlockRows) {
    const long rows = std::min(kMaxBlockRows, n - i);
    const auto part =
        values.subspan(static_cast<std::size_t>(i) * width, static_cast<std::size_t>(rows) * width);
    Bound b(append_rows_);
    b(id)(static_cast<long>(kind))(k0 +
                                   i)(rows)(std::span<const unsigned char>(encode_values(part)));
    run(append_rows_, "cannot store samples");
  }
}

void StateStore::put_checkpoint(const std::string& id, const StoredCheckpoint& c,
                                std::span<const unsigned char> bytes) {
  Bound b(put_checkpoint_);
  b(id)(c.k)(c.commands)(c.history_from)(bytes);
  run(put_checkpoint_, "cannot store checkpoint");
}

void StateStore::prune(const std::string& id, long checkpoints_before, long samples_before,
                       long history_before) {
  {
    Bound b(prune_checkpoints_);
    b(id)(checkpoints_before);
    run(prune_checkpoints_, "cannot prune checkpoints");
  }
  const std::pair<RowKind, long> rows[] = {{RowKind::samples, samples_before},
                                           {RowKind::history, history_before}};
  for (const auto& [kind, before] : rows) {
    Bound b(prune_rows_);
    b(id)(static_cast<long>(kind))(before);
    run(prune_rows_, "cannot prune samples");
  }
}

std::vector<unsigned char> StateStore::read_checkpoint(const std::string& id, long k) {
  Bound b(read_checkpoint_);
  b(id)(k);
  const int rc = sqlite3_step(read_checkpoint_);
  if (rc != SQLITE_ROW && rc != SQLITE_DONE) fail("cannot read a checkpoint", rc);
  if (rc == SQLITE_DONE) return {};
  const auto* p = static_cast<const unsigned char*>(sqlite3_column_blob(read_checkpoint_, 0));
  return {p, p + sqlite3_column_bytes(read_checkpoint_, 0)};
}

std::vector<double> StateStore::read_rows(const std::string& id, RowKind kind, long from, long to,
                                          std::size_t width, long& first) {
  // Newest first, back from `to` until a gap or `from`; then put in order.
  std::vector<std::vector<double>> pieces;
  first = to;
  Bound b(read_rows_);
  b(id)(static_cast<long>(kind))(to)(from);
  int rc;
  while ((rc = sqlite3_step(read_rows_)) == SQLITE_ROW && first > from) {
    const long k0 = sqlite3_column_int64(read_rows_, 0), n = sqlite3_column_int64(read_rows_, 1);
    const auto bytes = static_cast<std::size_t>(sqlite3_column_bytes(read_rows_, 2));
    const auto* p = static_cast<const unsigned char*>(sqlite3_column_blob(read_rows_, 2));
    std::vector<double> block;
    if (n <= 0 || n > kMaxBlockRows || k0 + n < first || width == 0 || width > kMaxRowWidth ||
        !decode_values(p, bytes, static_cast<std::size_t>(n) * width, block))
      break;  // a gap, or a block that is not what it says
    const long lo = std::max(k0, from), hi = std::min(k0 + n, first);
    const auto at = static_cast<std::ptrdiff_t>(static_cast<std::size_t>(lo - k0) * width);
    pieces.emplace_back(block.begin() + at,
                        block.begin() + at + static_cast<std::ptrdiff_t>((hi - lo) * width));
    first = lo;
  }
  if (rc != SQLITE_ROW && rc != SQLITE_DONE) fail("cannot read samples", rc);
  std::vector<double> out;
  for (auto it = pieces.rbegin(); it != pieces.rend(); ++it)
    out.insert(out.end(), it->begin(), it->end());
  return out;
}

void StateStore::load_checkpoints(std::vector<StoredSession>& out,
                                  const std::map<std::string, std::size_t>& index) {
  sqlite3_stmt* st = prepare(
      "SELECT session, k, commands, history_from FROM checkpoints ORDER BY session, k DESC");
  int rc;
  while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
    auto it = index.find(text(st, 0));
    if (it == index.end()) continue;
    out[it->second].checkpoints.push_back(
        {sqlite3_column_int64(st, 1), sqlite3_column_int64(st, 2), sqlite3_column_int64(st, 3)});
  }
  sqlite3_finalize(st);
  if (rc != SQLITE_DONE) fail("cannot read checkpoints", rc);
}

long StateStore::rows_end(const std::string& id, RowKind kind) {
  Bound b(rows_end_);
  b(id)(static_cast<long>(kind));
  const int rc = sqlite3_step(rows_end_);
  if (rc != SQLITE_ROW && rc != SQLITE_DONE) fail("cannot read the samples kept", rc);
  return rc == SQLITE_ROW ? sqlite3_column_int64(rows_end_, 0) : 0;
}

}  // namespace tubeguard::server
