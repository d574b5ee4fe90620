#include <cmath>
#include <limits>
#include <string>

#include "api/external.hpp"
#include "api/scenario_sections.hpp"
#include "api/validate.hpp"

namespace tubeguard::api {

using nlohmann::json;
using namespace validate;

namespace {

struct TypeName {
  ModbusRegister::Type type;
  const char* name;
};
constexpr TypeName kModbusTypes[] = {{ModbusRegister::Type::uint16, "uint16"},
                                     {ModbusRegister::Type::int16, "int16"},
                                     {ModbusRegister::Type::uint32, "uint32"},
                                     {ModbusRegister::Type::int32, "int32"},
                                     {ModbusRegister::Type::float32, "float32"}};

ModbusRegister parse_register(const json& v, const std::string& path) {
  const json& o = object(v, path, {"register", "type", "scale", "offset", "word_order"});
  ModbusRegister r;
  r.address =
      static_cast<int>(integer(required(o, path, "register"), join(path, "register"), 0, 65535));
  if (const json* t = field(o, "type")) {
    const std::string name = string(*t, join(path, "type"));
    bool known = false;
    for (const TypeName& n : kModbusTypes)
      if (name == n.name) r.type = n.type, known = true;
    if (!known)
      fail(join(path, "type"),
           "must be uint16, int16, uint32, int32 or float32, not " + in_quotes(name));
  }
  const bool wide = r.type != ModbusRegister::Type::uint16 && r.type != ModbusRegister::Type::int16;
  if (wide && r.address == 65535)
    fail(join(path, "register"), "a 32-bit value takes two registers: at most 65534");
  if (const json* s = field(o, "scale")) {
    r.scale = magnitude(*s, join(path, "scale"));
    if (r.scale == 0.0) fail(join(path, "scale"), "must not be 0");
  }
  if (const json* s = field(o, "offset")) r.offset = magnitude(*s, join(path, "offset"));
  if (const json* w = field(o, "word_order")) {
    const std::string order = string(*w, join(path, "word_order"));
    if (order != "high" && order != "low")
      fail(join(path, "word_order"), "must be \"high\" or \"low\", not " + in_quotes(order));
    r.high_word_first = order == "high";
  }
  return r;
}

std::vector<ModbusRegister> parse_registers(const json* v, const std::string& path, int n) {
  if (!v) fail(path, "is required");
  if (!v->is_array()) fail(path, std::string("must be an array, not ") + type_name(*v));
  if (static_cast<int>(v->size()) != n)
    fail(path, "must have " + std::to_string(n) + " registers, not " + std::to_string(v->size()));
  std::vector<ModbusRegister> out;
  for (std::size_t i = 0; i < v->size(); ++i) out.push_back(parse_register((*v)[i], at(path, i)));
  return out;
}

// Four decimal octets: the server connects to exactly the address the allow list was checked on.
bool ipv4(const std::string& h) {
  int parts = 0;
  std::size_t i = 0;
  while (i <= h.size()) {
    std::size_t j = i;
    long v = 0;
    while (j < h.size() && j - i < 3 && h[j] >= '0' && h[j] <= '9') v = v * 10 + (h[j++] - '0');
    if (j == i || v > 255 || (j - i > 1 && h[i] == '0')) return false;
    ++parts;
    if (j == h.size()) break;
    if (h[j] != '.') return false;
    i = j + 1;
  }
  return parts == 4;
}

ModbusConfig parse_modbus(const json& v, const std::string& path, double dt, int ny, int nu) {
  const json& o = object(
      v, path, {"host", "port", "unit", "measurements", "inputs", "poll", "response_timeout"});
  ModbusConfig m;
  m.host = string(required(o, path, "host"), join(path, "host"));
  if (!ipv4(m.host))
    fail(join(path, "host"),
         "must be an IPv4 address (a name is not resolved), not " + in_quotes(m.host));
  if (const json* p = field(o, "port"))
    m.port = static_cast<int>(integer(*p, join(path, "port"), 1, 65535));
  if (const json* u = field(o, "unit"))
    m.unit = static_cast<int>(integer(*u, join(path, "unit"), 0, 255));
  m.measurements = parse_registers(field(o, "measurements"), join(path, "measurements"), ny);
  m.inputs = parse_registers(field(o, "inputs"), join(path, "inputs"), nu);
  if (const json* p = field(o, "poll")) {
    m.poll = positive(*p, join(path, "poll"));
    if (*m.poll < 1e-3 || *m.poll > 3600.0)
      fail(join(path, "poll"), "must be between 0.001 and 3600 s");
  }
  (void)dt;
  if (const json* t = field(o, "response_timeout")) {
    m.response_timeout = positive(*t, join(path, "response_timeout"));
    if (m.response_timeout > 60.0) fail(join(path, "response_timeout"), "must be at most 60 s");
  }
  return m;
}

std::vector<double> numbers(const json& v, const std::string& path, int n) {
  if (!v.is_array()) fail(path, std::string("must be an array of numbers, not ") + type_name(v));
  if (n >= 0 && static_cast<int>(v.size()) != n)
    fail(path, "must have " + std::to_string(n) + " values, not " + std::to_string(v.size()));
  if (v.size() > static_cast<std::size_t>(engine::kMaxDim)) fail(path, "has too many values");
  std::vector<double> out;
  for (std::size_t i = 0; i < v.size(); ++i) out.push_back(magnitude(v[i], at(path, i)));
  return out;
}

}  // namespace

const char* modbus_type_name(ModbusRegister::Type t) {
  for (const TypeName& n : kModbusTypes)
    if (n.type == t) return n.name;
  return "uint16";
}

ExternalConfig parse_external(const json& v, const std::string& path, double dt, int ny, int nu) {
  const json& o = object(v, path, {"timeout", "safe_input", "max_rate", "max_missed", "modbus"});
  ExternalConfig e;
  e.timeout = 2.0 * dt;
  if (const json* t = field(o, "timeout")) {
    e.timeout = positive(*t, join(path, "timeout"));
    if (e.timeout > 3600.0) fail(join(path, "timeout"), "must be at most 3600 s");
  }
  if (const json* u = field(o, "safe_input"))
    e.safe_input = numbers(*u, join(path, "safe_input"), nu);
  if (const json* r = field(o, "max_rate")) {
    e.max_rate = positive(*r, join(path, "max_rate"));
    if (e.max_rate > 1000.0) fail(join(path, "max_rate"), "must be at most 1000 a second");
  }
  if (const json* m = field(o, "max_missed"))
    e.max_missed = integer(*m, join(path, "max_missed"), 1, 1'000'000);
  if (const json* m = field(o, "modbus"))
    e.modbus = parse_modbus(*m, join(path, "modbus"), dt, ny, nu);
  return e;
}

Record parse_record(const json& v, const std::string& path, int nx, int ny, int nu) {
  const json& o = object(
      v, path, {"format", "version", "session", "scenario", "commands", "exchanges", "replay"});
  const std::string format = string(required(o, path, "format"), join(path, "format"));
  if (format != kRecordFormat)
    fail(join(path, "format"),
         "must be " + in_quotes(kRecordFormat) + ", not " + in_quotes(format));
  if (const json* ver = field(o, "version"))
    integer(*ver, join(path, "version"), kRecordVersion, kRecordVersion);
  Record r;
  if (const json* s = field(o, "scenario")) r.scenario = *s;
  if (const json* c = field(o, "commands")) {
    if (!c->is_array()) fail(join(path, "commands"), "must be an array");
    r.commands = *c;
  }
  const std::string xp = join(path, "exchanges");
  const json& ex = required(o, path, "exchanges");
  if (!ex.is_array()) fail(xp, std::string("must be an array, not ") + type_name(ex));
  if (ex.empty()) fail(xp, "must hold at least one step");
  r.exchanges.reserve(ex.size());
  for (std::size_t i = 0; i < ex.size(); ++i) {
    const std::string p = at(xp, i);
    const json& e = object(ex[i], p, {"k", "y", "x_true", "u", "missed"});
    Exchange x;
    x.k = integer(required(e, p, "k"), join(p, "k"), 0, 1'000'000'000);
    if (x.k != static_cast<long>(i))
      fail(join(p, "k"), "must be " + std::to_string(i) + ": the steps follow one another");
    if (const json* m = field(e, "missed")) x.missed = boolean(*m, join(p, "missed"));
    if (x.missed && i == 0) fail(join(p, "missed"), "the first step cannot be missed");
    if (!x.missed) x.y = numbers(required(e, p, "y"), join(p, "y"), ny);
    if (const json* t = field(e, "x_true")) x.x_true = numbers(*t, join(p, "x_true"), nx);
    x.u = numbers(required(e, p, "u"), join(p, "u"), nu);
    r.exchanges.push_back(std::move(x));
  }
  return r;
}

json exchange_json(const Exchange& e) {
  json j = {{"k", e.k}};
  if (e.missed) j["missed"] = true;
  if (!e.missed) j["y"] = e.y;
  if (!e.x_true.empty()) j["x_true"] = e.x_true;
  j["u"] = e.u;
  return j;
}

json record_json(const Record& r) {
  json ex = json::array();
  for (const Exchange& e : r.exchanges) ex.push_back(exchange_json(e));
  return {{"format", kRecordFormat},
          {"version", kRecordVersion},
          {"scenario", r.scenario},
          {"commands", r.commands},
          {"exchanges", std::move(ex)}};
}

}  // namespace tubeguard::api
