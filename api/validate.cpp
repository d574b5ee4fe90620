#include "api/validate.hpp"

#include <cmath>
#include <cstdint>
#include <sstream>

#include "api/json_text.hpp"

namespace tubeguard::api::validate {

[[noreturn]] void fail(const std::string& path, const std::string& message) {
  throw ScenarioError(path, message);
}

std::string join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}
// A path segment or quoted value taken from the document: bounded and safe in any message.
std::string echo(const std::string& s) { return safe_excerpt(s); }
std::string in_quotes(const std::string& s) { return "\"" + safe_excerpt(s) + "\""; }
std::string at(const std::string& path, std::size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}
const char* type_name(const json& v) {
  switch (v.type()) {
    case json::value_t::null:
      return "null";
    case json::value_t::boolean:
      return "a boolean";
    case json::value_t::string:
      return "a string";
    case json::value_t::array:
      return "an array";
    case json::value_t::object:
      return "an object";
    default:
      return "a number";
  }
}

// An object whose keys are all known; `path` names it.
const json& object(const json& v, const std::string& path,
                   std::initializer_list<const char*> keys) {
  if (!v.is_object()) fail(path, std::string("must be an object, not ") + type_name(v));
  for (const auto& [key, _] : v.items()) {
    bool known = false;
    for (const char* k : keys) known = known || key == k;
    if (!known) fail(join(path, echo(key)), "unknown key");
  }
  return v;
}

const json* field(const json& obj, const char* key) {
  auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

const json& required(const json& obj, const std::string& path, const char* key) {
  const json* x = field(obj, key);
  if (!x) fail(join(path, key), "is required");
  return *x;
}

double number(const json& v, const std::string& path) {
  if (!v.is_number()) fail(path, std::string("must be a number, not ") + type_name(v));
  const double d = v.get<double>();
  if (!std::isfinite(d)) fail(path, "must be finite");
  return d;
}

double positive(const json& v, const std::string& path) {
  const double d = number(v, path);
  if (!(d > 0.0)) fail(path, "must be > 0");
  return d;
}

double nonnegative(const json& v, const std::string& path) {
  const double d = number(v, path);
  if (!(d >= 0.0)) fail(path, "must be >= 0");
  return d;
}

double at_most(double d, const std::string& path, double hi, const char* hi_text) {
  if (d > hi) fail(path, std::string("must be <= ") + hi_text);
  return d;
}

// A value in the plant's units: |v| <= limits::magnitude.
double magnitude(const json& v, const std::string& path) {
  const double d = number(v, path);
  if (std::abs(d) > limits::magnitude) fail(path, "must be between -1e6 and 1e6");
  return d;
}
double positive_magnitude(const json& v, const std::string& path) {
  return at_most(positive(v, path), path, limits::magnitude, "1e6");
}
double nonnegative_magnitude(const json& v, const std::string& path) {
  return at_most(nonnegative(v, path), path, limits::magnitude, "1e6");
}
// Q, R, terminal_weight.
double weight(const json& v, const std::string& path) {
  return at_most(nonnegative(v, path), path, limits::weight, "1e12");
}
// Penalties and the detector threshold.
double positive_weight(const json& v, const std::string& path) {
  return at_most(positive(v, path), path, limits::weight, "1e12");
}
double radius(const json& v, const std::string& path) {
  const double d = positive(v, path);
  if (d < limits::min_radius || d > limits::magnitude) fail(path, "must be between 1e-9 and 1e6");
  return d;
}

long integer(const json& v, const std::string& path, long lo, long hi) {
  const auto out_of_range = [&] {
    fail(path, "must be between " + std::to_string(lo) + " and " + std::to_string(hi));
  };
  if (v.is_number_unsigned()) {
    if (v.get<std::uint64_t>() > static_cast<std::uint64_t>(hi)) out_of_range();
  } else if (v.is_number_integer()) {
    if (v.get<long>() < lo || v.get<long>() > hi) out_of_range();
  } else {
    const double d = number(v, path);
    if (d != std::floor(d)) fail(path, "must be an integer");
    if (d < static_cast<double>(lo) || d > static_cast<double>(hi)) out_of_range();
    return static_cast<long>(d);
  }
  const long n = v.get<long>();
  if (n < lo) out_of_range();
  return n;
}

bool boolean(const json& v, const std::string& path) {
  if (!v.is_boolean()) fail(path, std::string("must be true or false, not ") + type_name(v));
  return v.get<bool>();
}

std::string string(const json& v, const std::string& path) {
  if (!v.is_string()) fail(path, std::string("must be a string, not ") + type_name(v));
  return v.get<std::string>();
}

engine::Interval interval(const json& v, const std::string& path) {
  if (!v.is_array() || v.size() != 2) fail(path, "must be a pair [lo, hi]");
  const engine::Interval r{magnitude(v[0], at(path, 0)), magnitude(v[1], at(path, 1))};
  if (!(r.lo < r.hi)) fail(path, "lower bound must be < upper bound");
  return r;
}

// Bounds per component: [[lo, hi], ...], or one [lo, hi] for every component.
std::vector<engine::Interval> intervals(const json& v, const std::string& path, int n) {
  if (v.is_array() && v.size() == 2 && v[0].is_number()) {
    return std::vector<engine::Interval>(n, interval(v, path));
  }
  if (!v.is_array() || static_cast<int>(v.size()) != n)
    fail(path, "must be " + std::to_string(n) + " pairs [lo, hi]");
  std::vector<engine::Interval> out;
  out.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) out.push_back(interval(v[i], at(path, i)));
  return out;
}

// null, or a positive weight.
std::optional<double> penalty(const json& v, const std::string& path) {
  if (v.is_null()) return std::nullopt;
  return positive_weight(v, path);
}

double time_point(const json& v, const std::string& path) {
  return at_most(nonnegative(v, path), path, limits::max_time, "1e9");
}

}  // namespace tubeguard::api::validate
