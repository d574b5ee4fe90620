#include "server/modbus_link.hpp"

#include <modbus.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cfloat>
#include <cmath>
#include <limits>
#include <utility>

namespace tubeguard::server {

namespace {

using Type = api::ModbusRegister::Type;

// Gaps read through between two measurement registers: a few wasted registers cost less than a
// second request, and few enough that a PLC's map is unlikely to have a hole there.
constexpr int kMaxReadGap = 8;

std::uint32_t join(const api::ModbusRegister& r, const std::uint16_t* regs) {
  const std::uint32_t hi = r.high_word_first ? regs[0] : regs[1];
  const std::uint32_t lo = r.high_word_first ? regs[1] : regs[0];
  return (hi << 16) | lo;
}

void split(const api::ModbusRegister& r, std::uint32_t v, std::uint16_t* regs) {
  const auto hi = static_cast<std::uint16_t>(v >> 16), lo = static_cast<std::uint16_t>(v);
  regs[0] = r.high_word_first ? hi : lo;
  regs[1] = r.high_word_first ? lo : hi;
}

// round(x) within [lo, hi]; x is not NaN.
double rounded_within(double x, double lo, double hi) { return std::clamp(std::round(x), lo, hi); }

// Where each register's first word lies in the blocks' registers laid one after another.
std::vector<std::size_t> positions(const std::vector<api::ModbusRegister>& regs,
                                   const std::vector<ModbusBlock>& blocks) {
  std::vector<std::size_t> pos;
  for (const api::ModbusRegister& r : regs) {
    std::size_t offset = 0;
    for (const ModbusBlock& b : blocks) {
      if (b.start <= r.address && r.address + modbus_register_count(r.type) <= b.start + b.count) {
        pos.push_back(offset + static_cast<std::size_t>(r.address - b.start));
        break;
      }
      offset += static_cast<std::size_t>(b.count);
    }
  }
  return pos;
}

std::size_t total(const std::vector<ModbusBlock>& blocks) {
  std::size_t n = 0;
  for (const ModbusBlock& b : blocks) n += static_cast<std::size_t>(b.count);
  return n;
}

}  // namespace

int modbus_register_count(Type t) { return (t == Type::uint16 || t == Type::int16) ? 1 : 2; }

double modbus_decode(const api::ModbusRegister& r, const std::uint16_t* regs) {
  double raw = 0.0;
  switch (r.type) {
    case Type::uint16:
      raw = regs[0];
      break;
    case Type::int16:
      raw = static_cast<std::int16_t>(regs[0]);
      break;
    case Type::uint32:
      raw = join(r, regs);
      break;
    case Type::int32:
      raw = static_cast<std::int32_t>(join(r, regs));
      break;
    case Type::float32:
      raw = std::bit_cast<float>(join(r, regs));
      break;
  }
  return raw * r.scale + r.offset;
}

bool modbus_encode(const api::ModbusRegister& r, double value, std::uint16_t* regs) {
  if (!std::isfinite(value)) return false;
  const double x = (value - r.offset) / r.scale;  // ±inf (a tiny scale) clamps below
  if (std::isnan(x)) return false;
  switch (r.type) {
    case Type::uint16:
      regs[0] = static_cast<std::uint16_t>(rounded_within(x, 0, 65535));
      break;
    case Type::int16:
      regs[0] =
          static_cast<std::uint16_t>(static_cast<std::int16_t>(rounded_within(x, -32768, 32767)));
      break;
    case Type::uint32:
      split(r, static_cast<std::uint32_t>(rounded_within(x, 0, 4294967295.0)), regs);
      break;
    case Type::int32:
      split(r,
            static_cast<std::uint32_t>(
                static_cast<std::int32_t>(rounded_within(x, -2147483648.0, 2147483647.0))),
            regs);
      break;
    case Type::float32:
      split(r,
            std::bit_cast<std::uint32_t>(
                static_cast<float>(std::clamp(x, -double{FLT_MAX}, double{FLT_MAX}))),
            regs);
      break;
  }
  return true;
}

std::vector<ModbusBlock> modbus_blocks(const std::vector<api::ModbusRegister>& regs, int max_gap,
                                       int max_count) {
  std::vector<ModbusBlock> spans;
  spans.reserve(regs.size());
  for (const api::ModbusRegister& r : regs)
    spans.push_back({r.address, modbus_register_count(r.type)});
  std::sort(spans.begin(), spans.end(),
            [](const ModbusBlock& a, const ModbusBlock& b) { return a.start < b.start; });
  std::vector<ModbusBlock> blocks;
  for (const ModbusBlock& s : spans) {
    if (!blocks.empty()) {
      ModbusBlock& b = blocks.back();
      const int end = std::max(b.start + b.count, s.start + s.count);
      if (s.start - (b.start + b.count) <= max_gap && end - b.start <= max_count) {
        b.count = end - b.start;
        continue;
      }
    }
    blocks.push_back(s);
  }
  return blocks;
}

ModbusLink::ModbusLink(api::ModbusConfig config, double default_response_timeout)
    : config_(std::move(config)),
      response_timeout_(config_.response_timeout > 0 ? config_.response_timeout
                                                     : default_response_timeout),
      read_blocks_(modbus_blocks(config_.measurements, kMaxReadGap, MODBUS_MAX_READ_REGISTERS)),
      // Only consecutive inputs share a request: a gap written would overwrite a register.
      write_blocks_(modbus_blocks(config_.inputs, 0, MODBUS_MAX_WRITE_REGISTERS)),
      read_buf_(total(read_blocks_)),
      write_buf_(total(write_blocks_)),
      read_pos_(positions(config_.measurements, read_blocks_)),
      write_pos_(positions(config_.inputs, write_blocks_)) {}

ModbusLink::~ModbusLink() { close(); }

std::string ModbusLink::endpoint() const {
  return config_.host + ":" + std::to_string(config_.port);
}

void ModbusLink::fail(const char* what) {
  const int e = errno;
  const std::string reason = std::string(what) + ": " + modbus_strerror(e);
  close();
  throw ModbusError(reason);
}

void ModbusLink::connect() {
  close();
  // The protocol-independent constructor: a host name or an IPv6 address as well as IPv4.
  ctx_ = modbus_new_tcp_pi(config_.host.c_str(), std::to_string(config_.port).c_str());
  if (!ctx_) fail("modbus_new_tcp_pi");
  if (modbus_set_slave(ctx_, config_.unit) != 0) fail("unit");
  // At least a millisecond: libmodbus refuses a zero timeout.
  const auto us = std::max<long long>(1000, std::llround(response_timeout_ * 1e6));
  if (modbus_set_response_timeout(ctx_, static_cast<std::uint32_t>(us / 1000000),
                                  static_cast<std::uint32_t>(us % 1000000)) != 0)
    fail("response timeout");
  if (modbus_connect(ctx_) != 0) fail("connect");
}

void ModbusLink::read_measurements(std::vector<double>& y) {
  if (!ctx_) throw ModbusError("not connected");
  std::size_t offset = 0;
  for (const ModbusBlock& b : read_blocks_) {
    if (modbus_read_registers(ctx_, b.start, b.count, read_buf_.data() + offset) != b.count)
      fail("read");
    offset += static_cast<std::size_t>(b.count);
  }
  y.resize(config_.measurements.size());
  for (std::size_t i = 0; i < y.size(); ++i)
    y[i] = modbus_decode(config_.measurements[i], read_buf_.data() + read_pos_[i]);
}

void ModbusLink::write_inputs(const std::vector<double>& u) {
  if (u.size() != config_.inputs.size())
    throw std::invalid_argument("inputs: " + std::to_string(u.size()) + " values for " +
                                std::to_string(config_.inputs.size()) + " registers");
  for (std::size_t i = 0; i < u.size(); ++i)
    if (!modbus_encode(config_.inputs[i], u[i], write_buf_.data() + write_pos_[i]))
      throw std::invalid_argument("u[" + std::to_string(i) + "] is not a number to write");
  if (!ctx_) throw ModbusError("not connected");
  std::size_t offset = 0;
  for (const ModbusBlock& b : write_blocks_) {
    const std::uint16_t* regs = write_buf_.data() + offset;
    // One register with function 6, which every PLC has; several with function 16.
    const int rc = b.count == 1 ? modbus_write_register(ctx_, b.start, regs[0])
                                : modbus_write_registers(ctx_, b.start, b.count, regs);
    if (rc != (b.count == 1 ? 1 : b.count)) fail("write");
    offset += static_cast<std::size_t>(b.count);
  }
}

void ModbusLink::close() {
  if (!ctx_) return;
  modbus_close(ctx_);
  modbus_free(ctx_);
  ctx_ = nullptr;
}

}  // namespace tubeguard::server
