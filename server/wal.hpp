// What a SQLite WAL file holds beyond what SQLite will read of it. SQLite reads a WAL's frames in
// order and stops at the first one whose checksum (a running sum over every frame before it) or
// salt does not match, keeping the transactions committed before it: a frame damaged in the
// middle silently drops every transaction committed after it. This reads the file itself,
// before SQLite opens the database (which rewrites the WAL), checks each later frame against
// the checksum stored in the frame before it, and decodes the b-tree pages of the transactions
// so dropped: the rows they held are what was lost.
//
// The format is SQLite's documented file format (https://sqlite.org/fileformat2.html, "The
// Write-Ahead Log" and "B-tree Pages").
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace tubeguard::server::wal {

// One column of a record, as far as it lies on its page (a value spilled to an overflow page is
// `missing`).
struct Value {
  enum Type { null, integer, real, text, blob, missing } type = null;
  std::int64_t integer_value = 0;
  double real_value = 0.0;
  std::string bytes;  // text or blob
};
using Record = std::vector<Value>;

struct Damage {
  long frames = 0;  // whole frames in the file
  // 1-based: the first frame SQLite rejects, where it stops reading; 0: the WAL's header, and
  // SQLite reads none of it.
  long first_bad_frame = 0;
  long kept_commits = 0;  // transactions SQLite reads (before first_bad_frame)
  long lost_commits = 0;  // transactions committed after it, which SQLite drops
  long unreadable = 0;    // frames of those transactions that cannot be read (the damaged)
  // The rows of the dropped transactions' pages, each page as the last of them left it: of
  // table leaf pages (rowid tables) and of index pages (indexes and WITHOUT ROWID tables).
  std::vector<Record> table_rows, index_rows;
};

// nullopt when there is no WAL, or SQLite will read every transaction committed in it (a
// transaction cut off by a crash before its commit frame is not a loss: it was never
// committed). `db_page` and `reserved`: the database's page size and the bytes reserved at the
// end of each page (its header's bytes 16 and 20; 0 if unknown), used where the WAL's own
// header is damaged.
std::optional<Damage> inspect(const std::filesystem::path& wal, std::size_t db_page = 0,
                              int reserved = 0);
// The same of the file's bytes.
std::optional<Damage> inspect_bytes(std::string bytes, std::size_t db_page = 0, int reserved = 0);

}  // namespace tubeguard::server::wal
