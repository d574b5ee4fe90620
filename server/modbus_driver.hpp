// The loop of a plant behind a PLC: every poll period one thread reads the measurement
// registers (server/modbus_link.hpp), hands them to the exchange (the session's step) and writes
// the input it answers. A lost connection is closed and retried with back-off, counted and
// logged once per change of state.
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "api/external.hpp"
#include "server/external.hpp"
#include "server/modbus_link.hpp"

namespace tubeguard::server {

// What the driver shows of its connection (the session's state shows it).
struct ModbusStatus {
  bool connected = false;
  long reconnects = 0;  // connections made after the first
  long failures = 0;    // failed connects, reads and writes
  std::string last_error;
  long reads = 0;
  long writes = 0;
};
void to_json(nlohmann::json& j, const ModbusStatus& s);

// The answer of one exchange: the input to write, or (error not empty) why there is none.
struct ModbusAnswer {
  std::vector<double> u;
  std::string error;
};
using ModbusDone = std::function<void(ModbusAnswer)>;

class ModbusDriver {
 public:
  // Step k with the measurements y; `done` is called once, from any thread, possibly after the
  // driver stopped waiting (a late answer is dropped).
  using Exchange = std::function<void(long k, const std::vector<double>& y, ModbusDone done)>;
  // Called on the driver's thread; none may call stop().
  struct Hooks {
    Exchange exchange;
    // The k of the next exchange; absent: the driver's count of reads, from 0.
    std::function<long()> expected_k;
    // Whether a deadline was missed while the connection was down; absent: always after a loss.
    std::function<bool()> deadline_missed;
  };

  // `poll`: seconds between reads (the config's poll, or dt); a request's response timeout is
  // the config's or half of it. `safe_input`: written first on a reconnection after a miss.
  // `session`: the id the log lines carry (may be empty).
  ModbusDriver(api::ModbusConfig config, double poll, std::optional<std::vector<double>> safe_input,
               Hooks hooks, std::string session = {});
  ModbusDriver(const ModbusDriver&) = delete;
  ModbusDriver& operator=(const ModbusDriver&) = delete;
  ~ModbusDriver();  // stop()

  // How long an exchange may take to answer before its step is given up (nothing written): at
  // least the poll period. Before start().
  void set_answer_wait(double seconds) {
    answer_wait_ =
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  }
  void start();
  // Wakes the thread from any wait and joins it (a request under way finishes first: a response
  // timeout at most); the connection is closed. Idempotent.
  void stop();
  ModbusStatus status() const;

  // Back-off between attempts after a failure: from the first, doubling, up to the last.
  static constexpr std::chrono::milliseconds kFirstRetry{100}, kLastRetry{5000};

 private:
  using Clock = std::chrono::steady_clock;
  struct Shared;  // what the thread, status() and the answers share (outlives the driver)

  void run();
  bool connect();
  bool exchange_once();  // false when the link failed
  // Hands y_ to the exchange as step k and waits (a poll period at most) for the input to write.
  std::optional<ModbusAnswer> ask(long k);
  void failed(const std::string& reason);
  bool sleep_until(Clock::time_point t);  // false when stopped

  ModbusLink link_;
  Clock::duration poll_;
  Clock::duration answer_wait_{};
  std::optional<std::vector<double>> safe_input_;
  Hooks hooks_;
  std::string session_;
  std::shared_ptr<Shared> shared_;
  std::vector<double> y_;
  long k_ = 0;
  bool ever_connected_ = false, down_ = false;  // down_: a failure since the last connection
  std::thread thread_;
};

// The exchange of session `id` through the one every transport calls (server/external.hpp):
// {"k", "y"} in; the 200 answer's "u" out, any other answer its status and error message.
ModbusDriver::Exchange modbus_exchange(ExternalExchange& exchange, std::string id);

}  // namespace tubeguard::server
