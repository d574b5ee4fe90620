#include "server/wal.hpp"

#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <utility>

namespace tubeguard::server::wal {

namespace {

constexpr std::size_t kHeader = 32, kFrameHeader = 24;

std::uint32_t be32(const unsigned char* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         p[3];
}

std::uint32_t le32(const unsigned char* p) {
  return (std::uint32_t{p[3]} << 24) | (std::uint32_t{p[2]} << 16) | (std::uint32_t{p[1]} << 8) |
         p[0];
}

unsigned be16(const unsigned char* p) { return (unsigned{p[0]} << 8) | p[1]; }

struct Sum {
  std::uint32_t a = 0, b = 0;
  bool operator==(const Sum&) const = default;
};

// SQLite's WAL checksum: 32-bit words taken in pairs, in the byte order the magic number names.
Sum add(Sum s, const unsigned char* p, std::size_t n, bool big_endian) {
  for (std::size_t i = 0; i + 8 <= n; i += 8) {
    const std::uint32_t x = big_endian ? be32(p + i) : le32(p + i);
    const std::uint32_t y = big_endian ? be32(p + i + 4) : le32(p + i + 4);
    s.a += x + s.b;
    s.b += y + s.a;
  }
  return s;
}

Sum stored_sum(const unsigned char* p) { return {be32(p), be32(p + 4)}; }

struct File {
  std::string bytes;
  std::size_t page = 0;
  bool big_endian = false;
  bool header_ok = false;

  const unsigned char* at(std::size_t offset) const {
    return reinterpret_cast<const unsigned char*>(bytes.data()) + offset;
  }
  long frames() const {
    return static_cast<long>((bytes.size() - kHeader) / (kFrameHeader + page));
  }
  const unsigned char* frame(long j) const {  // j from 1
    return at(kHeader + static_cast<std::size_t>(j - 1) * (kFrameHeader + page));
  }
  bool commit(long j) const { return be32(frame(j) + 4) != 0; }
  // The checksum stored before frame j: the header's, or frame j-1's.
  Sum seed(long j) const { return stored_sum(j == 1 ? at(24) : frame(j - 1) + 16); }
};

bool power_of_two_page(std::size_t n) { return n >= 512 && n <= 65536 && (n & (n - 1)) == 0; }

// The file's header read, with its page size (the database's when the header is damaged); false
// when there is nothing to read.
bool read_header(File& f, std::size_t db_page) {
  if (f.bytes.size() < kHeader) return false;
  const std::uint32_t magic = be32(f.at(0));
  f.big_endian = (magic & 1) != 0;
  const std::size_t page = be32(f.at(8));
  f.header_ok = (magic & ~1U) == 0x377f0682 && be32(f.at(4)) == 3007000 &&
                power_of_two_page(page) && (db_page == 0 || page == db_page) &&
                add({}, f.at(0), 24, f.big_endian) == stored_sum(f.at(24));
  f.page = f.header_ok ? page : db_page;
  return power_of_two_page(f.page) && f.bytes.size() >= kHeader + kFrameHeader + f.page;
}

// Whether frame j is whole and of this WAL (its salts, its checksum from `seed`).
bool valid(const File& f, const unsigned char* salts, long j, Sum seed, Sum* out) {
  const unsigned char* h = f.frame(j);
  if (std::memcmp(h + 8, salts, 8) != 0 || be32(h) == 0) return false;
  const Sum s = add(add(seed, h, 8, f.big_endian), h + kFrameHeader, f.page, f.big_endian);
  if (!(s == stored_sum(h + 16))) return false;
  if (out) *out = s;
  return true;
}

// Each frame checked as SQLite reads them (the running checksum) up to the first bad one, and
// each later one against the checksum stored in the frame before it.
struct Scan {
  std::vector<char> ok;  // by frame, from 1
  long first_bad = -1;   // -1: none; 0: the header
  long kept_commit = 0;  // the last frame SQLite keeps
  long kept_commits = 0;
};

Scan scan(const File& f, const unsigned char* salts) {
  Scan s;
  const long n = f.frames();
  s.ok.assign(static_cast<std::size_t>(n) + 1, 0);
  if (!f.header_ok) s.first_bad = 0;
  Sum chain = stored_sum(f.at(24));
  for (long j = 1; j <= n; ++j) {
    char& ok = s.ok[static_cast<std::size_t>(j)];
    if (s.first_bad >= 0) {
      ok = valid(f, salts, j, f.seed(j), nullptr);
      continue;
    }
    ok = valid(f, salts, j, chain, &chain);
    if (!ok) {
      s.first_bad = j;
    } else if (f.commit(j)) {
      s.kept_commit = j;
      ++s.kept_commits;
    }
  }
  return s;
}

std::size_t varint(const unsigned char* p, const unsigned char* end, std::uint64_t& v) {
  v = 0;
  for (std::size_t i = 0; i < 9 && p + i < end; ++i) {
    if (i == 8) {
      v = (v << 8) | p[i];
      return 9;
    }
    v = (v << 7) | (p[i] & 0x7f);
    if (!(p[i] & 0x80)) return i + 1;
  }
  return 0;
}

std::size_t value_size(std::uint64_t type) {
  static constexpr std::size_t ints[] = {0, 1, 2, 3, 4, 6, 8, 8, 0, 0, 0, 0};
  return type < 12 ? ints[type] : static_cast<std::size_t>((type - 12) / 2);
}

Value value(std::uint64_t type, const unsigned char* p) {
  Value v;
  const std::size_t n = value_size(type);
  if (type == 0 || type == 10 || type == 11) return v;
  if (type >= 12) {
    v.type = type % 2 ? Value::text : Value::blob;
    v.bytes.assign(reinterpret_cast<const char*>(p), n);
    return v;
  }
  std::uint64_t u = 0;
  for (std::size_t i = 0; i < n; ++i) u = (u << 8) | p[i];
  if (type == 7) {
    v.type = Value::real;
    std::memcpy(&v.real_value, &u, sizeof u);
    return v;
  }
  if (n > 0 && n < 8 && (p[0] & 0x80)) u |= ~std::uint64_t{0} << (8 * n);  // sign-extend
  v.type = Value::integer;
  v.integer_value = type == 8 ? 0 : type == 9 ? 1 : static_cast<std::int64_t>(u);
  return v;
}

// A record whose first `local` bytes lie at p; columns past them are `missing`.
Record record(const unsigned char* p, std::size_t local) {
  Record r;
  std::uint64_t header = 0;
  std::size_t at = varint(p, p + local, header);
  if (at == 0 || header > local) return r;
  std::size_t offset = static_cast<std::size_t>(header);
  while (at < header) {
    std::uint64_t type = 0;
    const std::size_t used = varint(p + at, p + header, type);
    if (used == 0) break;
    at += used;
    const std::size_t n = value_size(type);
    if (n > local - offset) {  // on an overflow page, and so is every later column
      offset = local;
      Value v;
      v.type = Value::missing;
      r.push_back(std::move(v));
      continue;
    }
    r.push_back(value(type, p + offset));
    offset += n;
  }
  return r;
}

// How much of a cell's payload of `p` bytes lies on its page (the rest is on overflow pages).
std::size_t local_size(std::uint64_t p, std::size_t u, bool table) {
  const std::size_t x = table ? u - 35 : (u - 12) * 64 / 255 - 23;
  if (p <= x) return static_cast<std::size_t>(p);
  const std::size_t m = (u - 12) * 32 / 255 - 23;
  const std::size_t k = m + static_cast<std::size_t>((p - m) % (u - 4));
  return k <= x ? k : m;
}

// The records of a b-tree page: table leaf (0x0d) rows, index leaf (0x0a) and interior (0x02)
// keys; other pages hold none.
void page_rows(const unsigned char* page, std::size_t usable, Damage& d) {
  const unsigned type = page[0];
  if (type != 0x02 && type != 0x0a && type != 0x0d) return;
  const bool table = type == 0x0d;
  const std::size_t header = type == 0x02 ? 12 : 8;
  const unsigned cells = be16(page + 3);
  const unsigned char* end = page + usable;
  for (std::size_t i = 0; i < cells && header + 2 * i + 2 <= usable; ++i) {
    std::size_t at = be16(page + header + 2 * i) + (type == 0x02 ? 4 : 0);  // 4: a child's page
    std::uint64_t payload = 0, rowid = 0;
    std::size_t used = at < usable ? varint(page + at, end, payload) : 0;
    at += used;
    if (used > 0 && table) at += (used = at < usable ? varint(page + at, end, rowid) : 0);
    const std::size_t local = local_size(payload, usable, table);
    if (used == 0 || at + local > usable) continue;
    (table ? d.table_rows : d.index_rows).push_back(record(page + at, local));
  }
}

}  // namespace

std::optional<Damage> inspect(const std::filesystem::path& path, std::size_t db_page,
                              int reserved) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  return inspect_bytes({std::istreambuf_iterator<char>(in), {}}, db_page, reserved);
}

std::optional<Damage> inspect_bytes(std::string bytes, std::size_t db_page, int reserved) {
  File f;
  f.bytes = std::move(bytes);
  if (reserved < 0 || !read_header(f, db_page) || static_cast<std::size_t>(reserved) > f.page / 2)
    return std::nullopt;
  const unsigned char* salts = f.header_ok ? f.at(16) : f.frame(1) + 8;
  const Scan s = scan(f, salts);
  if (s.first_bad < 0) return std::nullopt;
  Damage d;
  d.frames = f.frames();
  d.first_bad_frame = s.first_bad;
  d.kept_commits = s.kept_commits;
  long last = 0;  // the last commit SQLite drops
  for (long j = s.first_bad + 1; j <= d.frames; ++j)
    if (s.ok[static_cast<std::size_t>(j)] && f.commit(j)) {
      last = j;
      ++d.lost_commits;
    }
  if (d.lost_commits == 0) return std::nullopt;  // only a transaction never committed
  std::map<std::uint32_t, long> latest;          // page number -> its last frame
  for (long j = s.kept_commit + 1; j <= last; ++j) {
    if (s.ok[static_cast<std::size_t>(j)]) {
      latest[be32(f.frame(j))] = j;
    } else {
      ++d.unreadable;
    }
  }
  const std::size_t usable = f.page - static_cast<std::size_t>(reserved);
  for (const auto& [page, j] : latest)
    if (page != 1) page_rows(f.frame(j) + kFrameHeader, usable, d);  // 1: the schema's
  return d;
}

}  // namespace tubeguard::server::wal
