#include "engine/checkpoint.hpp"

#include <algorithm>
#include <bit>
#include <cstring>

namespace tubeguard::engine {

namespace {

constexpr std::size_t kHeader = 8, kHash = 8;

std::uint64_t read_le(const unsigned char* p, int bytes) {
  std::uint64_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

}  // namespace

std::uint64_t fnv1a(std::span<const unsigned char> bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char b : bytes) {
    h ^= b;
    h *= 0x100000001b3ULL;
  }
  return h;
}

// ---- ByteWriter -------------------------------------------------------------------------------

ByteWriter::ByteWriter(std::string_view magic, std::uint32_t version) {
  for (std::size_t i = 0; i < 4; ++i)
    u8(static_cast<std::uint8_t>(i < magic.size() ? magic[i] : ' '));
  u32(version);
}

void ByteWriter::u32(std::uint32_t v) {
  for (int i = 0; i < 4; ++i) u8(static_cast<std::uint8_t>(v >> (8 * i)));
}

void ByteWriter::u64(std::uint64_t v) {
  for (int i = 0; i < 8; ++i) u8(static_cast<std::uint8_t>(v >> (8 * i)));
}

void ByteWriter::f64(double v) { u64(std::bit_cast<std::uint64_t>(v)); }

void ByteWriter::doubles(std::span<const double> v) {
  u64(v.size());
  for (double d : v) f64(d);
}

void ByteWriter::text(std::string_view s) {
  u64(s.size());
  bytes_.insert(bytes_.end(), s.begin(), s.end());
}

void ByteWriter::blob(std::span<const unsigned char> b) {
  u64(b.size());
  bytes_.insert(bytes_.end(), b.begin(), b.end());
}

std::vector<unsigned char> ByteWriter::seal() {
  u64(fnv1a(bytes_));
  return std::move(bytes_);
}

// ---- ByteReader -------------------------------------------------------------------------------

ByteReader::ByteReader(std::span<const unsigned char> sealed, std::string_view magic,
                       std::uint32_t version, const char* what)
    : what_(what) {
  if (sealed.size() < kHeader + kHash)
    fail("cut short (" + std::to_string(sealed.size()) + " bytes)");
  const std::size_t body = sealed.size() - kHash;
  if (fnv1a(sealed.first(body)) != read_le(sealed.data() + body, 8))
    fail("damaged (its hash does not match its bytes)");
  if (std::memcmp(sealed.data(), magic.data(), std::min<std::size_t>(magic.size(), 4)) != 0)
    fail("not a checkpoint of this kind");
  const auto v = static_cast<std::uint32_t>(read_le(sealed.data() + 4, 4));
  if (v != version)
    fail("format version " + std::to_string(v) + ", this version reads " + std::to_string(version));
  bytes_ = sealed.subspan(kHeader, body - kHeader);
}

void ByteReader::fail(const std::string& why) const {
  throw CheckpointError(std::string(what_) + ": " + why);
}

void ByteReader::need(std::size_t n) const {
  if (bytes_.size() - at_ < n) fail("cut short");
}

std::uint8_t ByteReader::u8() {
  need(1);
  return bytes_[at_++];
}

std::uint32_t ByteReader::u32() {
  need(4);
  const auto v = static_cast<std::uint32_t>(read_le(bytes_.data() + at_, 4));
  at_ += 4;
  return v;
}

std::uint64_t ByteReader::u64() {
  need(8);
  const std::uint64_t v = read_le(bytes_.data() + at_, 8);
  at_ += 8;
  return v;
}

long ByteReader::i64() { return static_cast<long>(u64()); }

double ByteReader::f64() { return std::bit_cast<double>(u64()); }

bool ByteReader::flag() {
  const std::uint8_t v = u8();
  if (v > 1) fail("a flag is " + std::to_string(v));
  return v == 1;
}

std::size_t ByteReader::length(std::size_t max, std::size_t each) {
  const std::uint64_t n = u64();
  if (n > max)
    fail("a length of " + std::to_string(n) + " where at most " + std::to_string(max) + " fit");
  if (each > 0 && n > (bytes_.size() - at_) / each) fail("a length beyond its bytes");
  return static_cast<std::size_t>(n);
}

std::vector<double> ByteReader::doubles(std::size_t max) {
  std::vector<double> v(length(max, 8));
  for (double& d : v) d = f64();
  return v;
}

void ByteReader::doubles_into(double* out, std::size_t n) {
  const std::size_t got = length(n, 8);
  if (got != n) fail(std::to_string(got) + " values where " + std::to_string(n) + " belong");
  for (std::size_t i = 0; i < n; ++i) out[i] = f64();
}

Vec ByteReader::vec(int n) {
  if (n < 0 || n > kMaxDim) fail("a vector of " + std::to_string(n) + " values");
  Vec v(n);
  doubles_into(v.data(), static_cast<std::size_t>(n));
  return v;
}

std::string ByteReader::text(std::size_t max) {
  const std::size_t n = length(max, 1);
  std::string s(reinterpret_cast<const char*>(bytes_.data() + at_), n);
  at_ += n;
  return s;
}

std::span<const unsigned char> ByteReader::blob(std::size_t max) {
  const std::size_t n = length(max, 1);
  const auto b = bytes_.subspan(at_, n);
  at_ += n;
  return b;
}

long ByteReader::bounded(long lo, long hi, const char* what) {
  const long v = i64();
  if (v < lo || v > hi)
    fail(std::string(what) + " is " + std::to_string(v) + ", outside [" + std::to_string(lo) +
         ", " + std::to_string(hi) + "]");
  return v;
}

void ByteReader::finish() const {
  if (at_ != bytes_.size()) fail(std::to_string(bytes_.size() - at_) + " bytes left over");
}

}  // namespace tubeguard::engine
