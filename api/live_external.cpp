// The exchanges of a live session whose plant is outside the process.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "api/live.hpp"
#include "api/validate.hpp"

namespace tubeguard::api {

using nlohmann::json;

namespace {

// A measurement's values: finite, within the document's magnitudes, n of them.
std::vector<double> values(const json& v, const char* key, int n) {
  if (!v.is_array())
    throw ScenarioError(key, std::string("must be an array of ") + std::to_string(n) +
                                 " numbers, not " + validate::type_name(v));
  if (static_cast<int>(v.size()) != n)
    throw ScenarioError(
        key, "must have " + std::to_string(n) + " values, not " + std::to_string(v.size()));
  std::vector<double> out;
  out.reserve(v.size());
  for (std::size_t i = 0; i < v.size(); ++i)
    out.push_back(validate::magnitude(v[i], validate::at(key, i)));
  return out;
}

std::size_t exchange_bytes(const Exchange& e) {
  return sizeof(Exchange) + (e.y.size() + e.x_true.size() + e.u.size()) * sizeof(double);
}

}  // namespace

json LiveSession::measure(const json& msg) {
  if (!external()) throw StateError("this session simulates its plant: it takes no measurements");
  if (!msg.is_object())
    throw ScenarioError("", std::string("must be an object, not ") + validate::type_name(msg));
  for (const auto& [key, v] : msg.items())
    if (key != "k" && key != "y" && key != "x_true")
      throw ScenarioError(validate::echo(key), "unknown key");
  if (!msg.contains("k")) throw ScenarioError("k", "is required");
  const long k_in = validate::integer(msg["k"], "k", 0, 1'000'000'000'000L);
  if (k_in + 1 == k() && !last_answer_.is_null() && last_answer_.value("k", -1L) == k_in)
    return last_answer_;  // a retry: the plant did not get the answer
  if (state_ != State::running) throw StateError(std::string("session is ") + state_name(state_));
  if (k_in != k())
    throw StepError(
        "expected the measurement of step " + std::to_string(k()) + ", not " + std::to_string(k_in),
        k());
  const engine::Dims d = session_.plant().dims();
  if (!msg.contains("y")) throw ScenarioError("y", "is required");
  const std::vector<double> y = values(msg["y"], "y", d.ny);
  std::vector<double> x_true;
  if (msg.contains("x_true")) x_true = values(msg["x_true"], "x_true", d.nx);
  const engine::Sample* next = nullptr;
  try {
    next = &session_.step_external(y.data(), x_true.empty() ? nullptr : x_true.data());
  } catch (const engine::NonFinite& e) {
    fail(e.what());
    throw StateError(std::string("the step failed: ") + e.what());
  } catch (const engine::Interrupted&) {
    interrupted_ = true;
    throw;
  }
  const engine::Sample& s = *next;
  consecutive_missed_ = 0;
  current_input_.assign(s.u_applied.begin(), s.u_applied.end());
  record_exchange(s, y.data(), x_true.empty() ? nullptr : x_true.data());
  took(s);
  if (record_bytes_ >= options_.max_record_bytes && state_ == State::running) {
    record_full_ = true;
    set_state(State::finished);
  }
  last_answer_ = {{"k", s.k},
                  {"u", current_input_},
                  {"alarm", s.alarm},
                  {"statistic", s.cusum},
                  {"response", s.response != 0},
                  {"missed", missed_}};
  return last_answer_;
}

bool LiveSession::miss() {
  if (!external() || state_ != State::running || k() == 0 || stalled()) return false;
  const ExternalConfig& e = *scenario_.external;
  const std::vector<double> hold = e.safe_input ? *e.safe_input : current_input_;
  const engine::Sample& s = session_.miss(hold.data());
  ++missed_;
  ++consecutive_missed_;
  current_input_.assign(s.u_applied.begin(), s.u_applied.end());
  record_exchange(s, nullptr, nullptr);
  took(s);
  if (record_bytes_ >= options_.max_record_bytes && state_ == State::running) {
    record_full_ = true;
    set_state(State::finished);
  }
  return true;
}

json LiveSession::external_json() const {
  const ExternalConfig& e = *scenario_.external;
  json j = {{"expected_k", expected_k()},
            {"timeout", e.timeout},
            {"max_rate", e.max_rate},
            {"measurements", static_cast<long>(exchanges_.size()) - missed_},
            {"missed", missed_},
            {"consecutive_missed", consecutive_missed_},
            {"stalled", stalled()},
            {"input", current_input_},
            {"record_bytes", record_bytes_},
            {"max_record_bytes", options_.max_record_bytes},
            {"record_full", record_full_},
            {"transport", e.modbus ? "modbus" : "http"},
            // Attacks on a real rig are a red-team experiment: what it injects is in every
            // sample's ya, ua and attacks columns.
            {"red_team", !session_.attacks().empty()}};
  if (e.safe_input) j["safe_input"] = *e.safe_input;
  return j;
}

json LiveSession::result() const {
  json r = result_.to_json();
  if (external()) {
    const long measured = static_cast<long>(exchanges_.size()) - missed_;
    r["external"] = {{"measurements", measured}, {"missed", missed_}};
    for (const Exchange& x : exchanges_)
      if (x.missed) {
        r["external"]["first_missed"] = {{"k", x.k}, {"t", engine::step_time(x.k, dt())}};
        break;
      }
  }
  return r;
}

void LiveSession::record_exchange(const engine::Sample& s, const double* y, const double* x_true) {
  Exchange e;
  e.k = s.k;
  e.missed = s.missed;
  const engine::Dims d = session_.plant().dims();
  if (y) e.y.assign(y, y + d.ny);
  if (x_true) e.x_true.assign(x_true, x_true + d.nx);
  e.u.assign(s.u_applied.begin(), s.u_applied.end());
  record_bytes_ += exchange_bytes(e);
  exchanges_.push_back(std::move(e));
}

int LiveSession::exchange_width() const {
  const engine::Dims d = session_.plant().dims();
  return 2 + d.ny + d.nx + d.nu;
}

long LiveSession::exchange_rows(long from, std::vector<double>& out) const {
  const engine::Dims d = session_.plant().dims();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const long first = std::max(from, 0L);
  for (auto i = static_cast<std::size_t>(first); i < exchanges_.size(); ++i) {
    const Exchange& e = exchanges_[i];
    out.push_back(static_cast<double>(e.k));
    out.push_back(e.missed ? 1.0 : 0.0);
    for (int j = 0; j < d.ny; ++j) out.push_back(e.y.empty() ? nan : e.y[j]);
    for (int j = 0; j < d.nx; ++j) out.push_back(e.x_true.empty() ? nan : e.x_true[j]);
    for (int j = 0; j < d.nu; ++j) out.push_back(e.u[j]);
  }
  return first;
}

std::vector<Exchange> LiveSession::exchanges_of_rows(std::span<const double> rows,
                                                     const engine::Dims& d) {
  const std::size_t w = 2 + static_cast<std::size_t>(d.ny) + static_cast<std::size_t>(d.nx) +
                        static_cast<std::size_t>(d.nu);
  std::vector<Exchange> out;
  for (std::size_t at = 0; at + w <= rows.size(); at += w) {
    const double* r = rows.data() + at;
    Exchange e;
    e.k = static_cast<long>(r[0]);
    e.missed = r[1] != 0.0;
    r += 2;
    if (!e.missed) e.y.assign(r, r + d.ny);
    r += d.ny;
    if (d.nx > 0 && !std::isnan(r[0])) e.x_true.assign(r, r + d.nx);
    r += d.nx;
    e.u.assign(r, r + d.nu);
    out.push_back(std::move(e));
  }
  return out;
}

Record LiveSession::record(const json& document) const {
  Record r;
  r.scenario = document;
  r.commands = log_;
  r.exchanges = exchanges_;
  return r;
}

}  // namespace tubeguard::api
