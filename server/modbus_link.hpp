// The server's Modbus/TCP client of one external plant (api::ModbusConfig): reads the
// measurement registers, writes the input registers, through libmodbus. Not thread-safe: one
// thread uses a link (the driver's, server/modbus_driver.hpp).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "api/external.hpp"

struct _modbus;  // NOLINT(bugprone-reserved-identifier): libmodbus' name of modbus_t

namespace tubeguard::server {

// A failed connect, read or write, with libmodbus' reason; the connection is to be closed.
class ModbusError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// How many holding registers a value of type `t` takes (1 or 2).
int modbus_register_count(api::ModbusRegister::Type t);

// The value `regs` (modbus_register_count(r.type) registers, as read) hold: raw * scale + offset,
// raw read as the type (int16 and int32 signed, float32 its bits; 32-bit types in r's word order).
double modbus_decode(const api::ModbusRegister& r, const std::uint16_t* regs);

// The registers that hold `value`: round((value - offset) / scale) clamped to the type's range;
// float32 unrounded, clamped to float's finite range. False (and `regs` untouched) for a value
// that is not finite or a scale that leaves no number (0 / 0).
bool modbus_encode(const api::ModbusRegister& r, double value, std::uint16_t* regs);

// A run of consecutive holding registers read or written in one request.
struct ModbusBlock {
  int start = 0;
  int count = 0;
};

// The requests that cover `regs`: sorted by address, neighbours merged when the gap between them
// is at most `max_gap` registers and the block stays within `max_count` (the protocol's bound per
// request). Gaps are read too; a small bound keeps a PLC's unmapped registers out of a request.
std::vector<ModbusBlock> modbus_blocks(const std::vector<api::ModbusRegister>& regs, int max_gap,
                                       int max_count);

class ModbusLink {
 public:
  // `default_response_timeout` (seconds) applies when the config's response_timeout is 0.
  ModbusLink(api::ModbusConfig config, double default_response_timeout);
  ModbusLink(const ModbusLink&) = delete;
  ModbusLink& operator=(const ModbusLink&) = delete;
  ~ModbusLink();

  // Opens the connection (a link already open is closed first). Throws ModbusError.
  void connect();
  bool connected() const { return ctx_ != nullptr; }
  // The measurements, one per configured register, in order. Throws ModbusError.
  void read_measurements(std::vector<double>& y);
  // Writes one value per input register, in order. Throws ModbusError (the connection is then
  // to be closed) or std::invalid_argument for a wrong length or a value not finite (nothing is
  // written then).
  void write_inputs(const std::vector<double>& u);
  void close();

  const api::ModbusConfig& config() const { return config_; }
  // "host:port", for the log.
  std::string endpoint() const;
  // The requests one read_measurements makes (the plan, fixed at construction).
  const std::vector<ModbusBlock>& read_blocks() const { return read_blocks_; }

 private:
  [[noreturn]] void fail(const char* what);

  api::ModbusConfig config_;
  double response_timeout_;
  std::vector<ModbusBlock> read_blocks_, write_blocks_;
  // The blocks' registers one after another; where each value's first register is in them.
  std::vector<std::uint16_t> read_buf_, write_buf_;
  std::vector<std::size_t> read_pos_, write_pos_;
  _modbus* ctx_ = nullptr;
};

}  // namespace tubeguard::server
