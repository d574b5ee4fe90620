// The byte format of checkpoints: a session's whole state written out so that a fresh one made
// from the same configuration can take it back and go on as if it had never stopped, bit for bit.
//
// Little-endian fixed-width integers, doubles as their 64-bit patterns (never as decimal text),
// lengths before contents. A sealed buffer starts with a 4-byte magic and a format version and
// ends with the FNV-1a 64 hash of everything before it, so that damaged bytes are refused rather
// than believed. The reader checks every length against what is left, so that no stored count
// can make it allocate more than the bytes it was given.
#pragma once

#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "engine/types.hpp"

namespace tubeguard::engine {

// Bytes that are not a checkpoint this version can take back (damaged, cut short, another
// format version, or made for another configuration); what() says which.
class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// FNV-1a, 64 bits.
std::uint64_t fnv1a(std::span<const unsigned char> bytes);

class ByteWriter {
 public:
  // Starts a sealed buffer: magic (4 characters) and version.
  ByteWriter(std::string_view magic, std::uint32_t version);
  ByteWriter() = default;

  void u8(std::uint8_t v) { bytes_.push_back(v); }
  void u32(std::uint32_t v);
  void u64(std::uint64_t v);
  void i64(long v) { u64(static_cast<std::uint64_t>(v)); }
  void f64(double v);
  void flag(bool v) { u8(v ? 1 : 0); }
  void doubles(std::span<const double> v);
  void vec(const Vec& v) { doubles(std::span<const double>(v.data(), v.size())); }
  void text(std::string_view s);
  void blob(std::span<const unsigned char> b);
  // Appends the hash and hands the bytes over.
  std::vector<unsigned char> seal();

 private:
  std::vector<unsigned char> bytes_;
};

class ByteReader {
 public:
  // Checks the hash, the magic and the version of a sealed buffer (CheckpointError otherwise);
  // `what` names the buffer in messages.
  ByteReader(std::span<const unsigned char> sealed, std::string_view magic, std::uint32_t version,
             const char* what);

  std::uint8_t u8();
  std::uint32_t u32();
  std::uint64_t u64();
  long i64();
  double f64();
  bool flag();
  // A length written by doubles()/text()/blob(), each element `each` bytes: at most `max`, and
  // no more than is left.
  std::size_t length(std::size_t max, std::size_t each);
  std::vector<double> doubles(std::size_t max = SIZE_MAX);
  // Exactly `n` doubles into out.
  void doubles_into(double* out, std::size_t n);
  Vec vec(int n);  // exactly n values (n <= kMaxDim)
  std::string text(std::size_t max = SIZE_MAX);
  std::span<const unsigned char> blob(std::size_t max = SIZE_MAX);
  // An integer in [lo, hi] (CheckpointError naming `what` otherwise).
  long bounded(long lo, long hi, const char* what);
  // Throws unless every byte was read.
  void finish() const;
  [[noreturn]] void fail(const std::string& why) const;

 private:
  void need(std::size_t n) const;

  std::span<const unsigned char> bytes_;  // the payload, between the header and the hash
  std::size_t at_ = 0;
  const char* what_;
};

}  // namespace tubeguard::engine
