// A plant outside the process: the session's model is the controller's, the plant sends its
// measurements (HTTP, WebSocket, or the server's Modbus/TCP client reading its registers) and
// applies the inputs it is answered with. Plain values: the server does the I/O and the timing.
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace tubeguard::api {

// One value in a PLC's holding registers: raw * scale + offset is the measurement (an input u is
// written as round((u - offset) / scale), clamped to the type's range).
struct ModbusRegister {
  enum class Type { uint16, int16, uint32, int32, float32 };
  int address = 0;  // 0-based holding register; 32-bit types take address and address + 1
  Type type = Type::uint16;
  double scale = 1.0;
  double offset = 0.0;
  // 32-bit types: the first register holds the high word (Modbus' usual order) unless false.
  bool high_word_first = true;
};

struct ModbusConfig {
  std::string host;
  int port = 502;
  int unit = 1;                              // the slave/unit id
  std::vector<ModbusRegister> measurements;  // one per output, in order
  std::vector<ModbusRegister> inputs;        // one per input, in order
  std::optional<double> poll;                // seconds between reads; dt when absent
  double response_timeout = 0.0;             // seconds a request may take; 0: half the poll
};

struct ExternalConfig {
  double timeout = 0.0;  // seconds without a measurement before a step is missed
  std::optional<std::vector<double>> safe_input;  // applied on a miss; else the last input held
  double max_rate = 1000.0;  // measurements a second at most (HTTP 429 past it)
  long max_missed = 100;     // consecutive misses recorded before the session waits (stalled)
  std::optional<ModbusConfig> modbus;
};

const char* modbus_type_name(ModbusRegister::Type t);

// One step of an external plant as it happened: the measurement received (before any sensor
// attack) and, when told, the plant's own state, or a miss; and the input it was answered with
// (on a miss, the one held).
struct Exchange {
  long k = 0;
  bool missed = false;
  std::vector<double> y, x_true, u;  // x_true empty: not told; y empty on a miss
};

// A recorded experiment (the record of an external session, GET /v1/sessions/{id}/record): its
// scenario document, its command log and its exchanges, k = 0, 1, ... in order.
struct Record {
  nlohmann::json scenario;
  nlohmann::json commands = nlohmann::json::array();  // the command log's entries
  std::vector<Exchange> exchanges;
};
inline constexpr const char* kRecordFormat = "tubeguard-record";
inline constexpr int kRecordVersion = 1;

// A record document; throws ScenarioError naming the path (`path` prefixes it). Its exchanges
// must have ny outputs and nu inputs (and nx values of x_true when given); -1: not checked.
Record parse_record(const nlohmann::json& v, const std::string& path, int nx = -1, int ny = -1,
                    int nu = -1);
nlohmann::json record_json(const Record& r);
nlohmann::json exchange_json(const Exchange& e);

}  // namespace tubeguard::api
