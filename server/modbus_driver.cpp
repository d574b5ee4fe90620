#include "server/modbus_driver.hpp"

#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <utility>

#include "server/log.hpp"

namespace tubeguard::server {

void to_json(nlohmann::json& j, const ModbusStatus& s) {
  j = {{"connected", s.connected},   {"reconnects", s.reconnects}, {"failures", s.failures},
       {"last_error", s.last_error}, {"reads", s.reads},           {"writes", s.writes}};
}

struct ModbusDriver::Shared {
  std::mutex m;
  std::condition_variable cv;  // stop, or an answer
  bool stopping = false;
  std::uint64_t exchange = 0;  // the exchange an answer is for; a late one finds it moved on
  std::optional<ModbusAnswer> answer;
  ModbusStatus status;
};

ModbusDriver::ModbusDriver(api::ModbusConfig config, double poll,
                           std::optional<std::vector<double>> safe_input, Hooks hooks,
                           std::string session)
    : link_(std::move(config), poll / 2),
      poll_(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(poll))),
      safe_input_(std::move(safe_input)),
      hooks_(std::move(hooks)),
      session_(std::move(session)),
      shared_(std::make_shared<Shared>()) {}

ModbusDriver::~ModbusDriver() { stop(); }

void ModbusDriver::start() {
  if (!thread_.joinable()) thread_ = std::thread([this] { run(); });
}

void ModbusDriver::stop() {
  {
    std::lock_guard lock(shared_->m);
    shared_->stopping = true;
  }
  shared_->cv.notify_all();
  if (thread_.joinable()) thread_.join();
  link_.close();
}

ModbusStatus ModbusDriver::status() const {
  std::lock_guard lock(shared_->m);
  return shared_->status;
}

bool ModbusDriver::sleep_until(Clock::time_point t) {
  std::unique_lock lock(shared_->m);
  return !shared_->cv.wait_until(lock, t, [this] { return shared_->stopping; });
}

namespace {

nlohmann::json fields(const std::string& session, const ModbusLink& link) {
  nlohmann::json f = nlohmann::json::object();
  if (!session.empty()) f["session"] = session;
  f["modbus"] = link.endpoint();
  return f;
}

}  // namespace

void ModbusDriver::run() {
  Clock::duration backoff = kFirstRetry;
  Clock::time_point next = Clock::now();
  for (;;) {
    if (!link_.connected()) {
      if (!connect()) {
        if (!sleep_until(Clock::now() + backoff)) break;
        backoff = std::min<Clock::duration>(2 * backoff, kLastRetry);
        continue;
      }
      next = Clock::now();
    }
    if (!sleep_until(next)) break;
    // Periods lost to a slow exchange are skipped, not caught up in a burst.
    next = std::max(next + poll_, Clock::now());
    if (exchange_once()) backoff = kFirstRetry;
  }
  link_.close();
  std::lock_guard lock(shared_->m);
  shared_->status.connected = false;
}

bool ModbusDriver::connect() {
  try {
    link_.connect();
  } catch (const ModbusError& e) {
    failed(e.what());
    return false;
  }
  const bool after_loss = down_;
  long reconnects = 0;
  {
    std::lock_guard lock(shared_->m);
    shared_->status.connected = true;
    if (ever_connected_) ++shared_->status.reconnects;
    reconnects = shared_->status.reconnects;
  }
  nlohmann::json f = fields(session_, link_);
  f["reconnects"] = reconnects;
  log::info(ever_connected_ ? "modbus reconnected" : "modbus connected", f);
  ever_connected_ = true;
  down_ = false;
  // The PLC holds the last input written before the loss; after a miss that is stale.
  if (after_loss && safe_input_ && (!hooks_.deadline_missed || hooks_.deadline_missed())) {
    try {
      link_.write_inputs(*safe_input_);
    } catch (const ModbusError& e) {
      failed(e.what());
      return false;
    } catch (const std::invalid_argument& e) {
      std::lock_guard lock(shared_->m);
      shared_->status.last_error = std::string("safe input: ") + e.what();
      return true;
    }
    std::lock_guard lock(shared_->m);
    ++shared_->status.writes;
  }
  return true;
}

void ModbusDriver::failed(const std::string& reason) {
  link_.close();
  {
    std::lock_guard lock(shared_->m);
    ++shared_->status.failures;
    shared_->status.connected = false;
    shared_->status.last_error = reason;
  }
  if (down_) return;  // retrying: logged once, when it went down
  down_ = true;
  nlohmann::json f = fields(session_, link_);
  f["reason"] = reason;
  log::warning(ever_connected_ ? "modbus connection lost" : "modbus connection failed", f);
}

bool ModbusDriver::exchange_once() {
  try {
    link_.read_measurements(y_);
  } catch (const ModbusError& e) {
    failed(e.what());
    return false;
  }
  const long k = hooks_.expected_k ? hooks_.expected_k() : k_;
  ++k_;
  const std::optional<ModbusAnswer> a = ask(k);
  if (!a) return true;
  try {
    link_.write_inputs(a->u);
  } catch (const ModbusError& e) {
    failed(e.what());
    return false;
  } catch (const std::invalid_argument& e) {
    std::lock_guard lock(shared_->m);
    shared_->status.last_error = "step " + std::to_string(k) + ": " + e.what();
    return true;
  }
  std::lock_guard lock(shared_->m);
  ++shared_->status.writes;
  return true;
}

std::optional<ModbusAnswer> ModbusDriver::ask(long k) {
  std::uint64_t id = 0;
  {
    std::lock_guard lock(shared_->m);
    ++shared_->status.reads;
    id = ++shared_->exchange;
    shared_->answer.reset();
  }
  auto done = [s = shared_, id](ModbusAnswer a) {
    {
      std::lock_guard lock(s->m);
      if (s->exchange != id || s->answer) return;
      s->answer = std::move(a);
    }
    s->cv.notify_all();
  };
  try {
    hooks_.exchange(k, y_, std::move(done));
  } catch (const std::exception& e) {
    std::lock_guard lock(shared_->m);
    if (shared_->exchange == id && !shared_->answer) shared_->answer = ModbusAnswer{{}, e.what()};
  }
  std::unique_lock lock(shared_->m);
  const bool answered = shared_->cv.wait_for(lock, std::max(poll_, answer_wait_), [this] {
    return shared_->stopping || shared_->answer.has_value();
  });
  ++shared_->exchange;  // an answer still to come is for an exchange given up
  if (shared_->stopping) return std::nullopt;
  if (!answered) {
    shared_->status.last_error = "step " + std::to_string(k) + ": no answer within the poll";
    return std::nullopt;
  }
  ModbusAnswer a = std::move(*shared_->answer);
  shared_->answer.reset();
  if (!a.error.empty()) {
    shared_->status.last_error = "step " + std::to_string(k) + ": " + a.error;
    return std::nullopt;
  }
  return a;
}

namespace {

ModbusAnswer answer_of(int status, const std::string& body) {
  const nlohmann::json j = nlohmann::json::parse(body, nullptr, false);
  ModbusAnswer a;
  if (status == 200 && j.is_object() && j.contains("u") && j["u"].is_array()) {
    for (const nlohmann::json& v : j["u"]) {
      if (!v.is_number()) return {{}, "an answer's u is not numbers"};
      a.u.push_back(v.get<double>());
    }
    return a;
  }
  a.error = "status " + std::to_string(status);
  if (j.is_object() && j.contains("error") && j["error"].is_object() &&
      j["error"].contains("message") && j["error"]["message"].is_string())
    a.error += ": " + j["error"]["message"].get<std::string>();
  return a;
}

}  // namespace

ModbusDriver::Exchange modbus_exchange(ExternalExchange& exchange, std::string id) {
  return [&exchange, id = std::move(id)](long k, const std::vector<double>& y, ModbusDone done) {
    exchange.exchange(id, nlohmann::json{{"k", k}, {"y", y}}.dump(),
                      [done = std::move(done)](int status, const std::string& body) {
                        done(answer_of(status, body));
                      });
  };
}

}  // namespace tubeguard::server
