// The WAL reader (server/wal.hpp) on WALs made of the input: frames with their checksums made
// right, so that the page decoder sees every kind of page, and one frame spoilt, so that the
// frames after it are what SQLite drops. It must not crash, read out of bounds or allocate
// without bound, and must find the frame spoilt when a commit follows it.
//
// Input: byte 0 the page size (512, 1024 or 4096), byte 1 the frame to spoil (from 1; 0: none),
// byte 2 the reserved bytes per page; then, per frame, 1 byte (its page number, 0 taken as 2;
// odd: a commit) and the page's bytes.
#include <algorithm>
#include <cstdint>
#include <string>

#include "server/wal.hpp"
#include "tests/fuzz/fuzz.hpp"

using namespace tubeguard;
using fuzz::require;

namespace {

void put32(std::string& s, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) s[at + i] = static_cast<char>(v >> (24 - 8 * i));
}

std::uint32_t get32(const std::string& s, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v = (v << 8) | static_cast<unsigned char>(s[at + i]);
  return v;
}

// SQLite's checksum over big-endian words (magic 0x377f0683).
void checksum(const std::string& s, std::size_t at, std::size_t n, std::uint32_t& a,
              std::uint32_t& b) {
  for (std::size_t i = 0; i + 8 <= n; i += 8) {
    a += get32(s, at + i) + b;
    b += get32(s, at + i + 4) + a;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 3) return 0;
  static constexpr std::size_t pages[] = {512, 1024, 4096};
  const std::size_t page = pages[data[0] % 3];
  const long spoil = data[1];
  const int reserved = data[2] % 64;
  std::string wal(32, '\0');
  put32(wal, 0, 0x377f0683);
  put32(wal, 4, 3007000);
  put32(wal, 8, static_cast<std::uint32_t>(page));
  put32(wal, 16, 0x12345678);
  put32(wal, 20, 0x9abcdef0);
  std::uint32_t a = 0, b = 0;
  checksum(wal, 0, 24, a, b);
  put32(wal, 24, a);
  put32(wal, 28, b);
  long frames = 0, commits_after = 0;
  for (std::size_t at = 3; at < size; at += 1 + page) {
    const std::size_t from = wal.size();
    wal.resize(from + 24 + page, '\0');
    const std::uint8_t tag = data[at];
    const std::size_t n = std::min(page, size - at - 1);
    wal.replace(from + 24, n, reinterpret_cast<const char*>(data + at + 1), n);
    put32(wal, from, tag / 2 ? tag / 2 : 2);
    put32(wal, from + 4, tag % 2 ? 1 : 0);
    const std::string salts = wal.substr(16, 8);
    wal.replace(from + 8, 8, salts);
    checksum(wal, from, 8, a, b);
    checksum(wal, from + 24, page, a, b);
    put32(wal, from + 16, a);
    put32(wal, from + 20, b);
    ++frames;
    if (spoil > 0 && frames > spoil && tag % 2) ++commits_after;
  }
  if (spoil > 0 && spoil <= frames) {
    // The page's first word: the checksum's first pass reads it, so the frame is bad.
    wal[32 + static_cast<std::size_t>(spoil - 1) * (24 + page) + 24] ^= 0x55;
  }
  const auto d = server::wal::inspect_bytes(wal, page, reserved);
  if (spoil > 0 && spoil <= frames && commits_after > 0) {
    require(d.has_value(), "a commit after a spoilt frame is found");
    require(d->first_bad_frame == spoil, "the spoilt frame is the first bad one");
    require(d->lost_commits == commits_after, "every commit after it is counted");
    require(d->unreadable >= 1, "the spoilt frame is unreadable");
  } else {
    require(!d.has_value(), "a WAL without a spoilt frame before a commit loses nothing");
  }
  return 0;
}
