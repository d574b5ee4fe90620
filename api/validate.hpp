// The vocabulary every document parser of the contract validates with (scenarios, campaigns):
// each check takes the value and its JSON path, returns what it read and throws ScenarioError
// naming the path otherwise.
#pragma once

#include <cstddef>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "api/scenario.hpp"
#include "engine/types.hpp"

namespace tubeguard::api::validate {

using nlohmann::json;

[[noreturn]] void fail(const std::string& path, const std::string& message);

// path.key (key alone at the top), and path[i].
std::string join(const std::string& path, const std::string& key);
std::string at(const std::string& path, std::size_t i);
// A path segment or quoted value taken from the document: bounded and safe in any message.
std::string echo(const std::string& s);
std::string in_quotes(const std::string& s);
std::string fmt(double v);
// "a string", "an array", ...: what a value is, for "must be X, not Y".
const char* type_name(const json& v);

// An object whose keys are all known; `path` names it.
const json& object(const json& v, const std::string& path, std::initializer_list<const char*> keys);
const json* field(const json& obj, const char* key);  // null when absent
const json& required(const json& obj, const std::string& path, const char* key);

double number(const json& v, const std::string& path);  // finite
double positive(const json& v, const std::string& path);
double nonnegative(const json& v, const std::string& path);
double at_most(double d, const std::string& path, double hi, const char* hi_text);
// A value in the plant's units: |v| <= limits::magnitude.
double magnitude(const json& v, const std::string& path);
double positive_magnitude(const json& v, const std::string& path);
double nonnegative_magnitude(const json& v, const std::string& path);
double weight(const json& v, const std::string& path);           // Q, R, terminal_weight
double positive_weight(const json& v, const std::string& path);  // penalties, thresholds
double radius(const json& v, const std::string& path);
double time_point(const json& v, const std::string& path);
// An integer in [lo, hi]; a JSON integer is compared exactly (a seed near 2^53 too).
long integer(const json& v, const std::string& path, long lo, long hi);
bool boolean(const json& v, const std::string& path);
std::string string(const json& v, const std::string& path);

// A per-component vector: an array of n numbers, or one number for every component.
template <typename Check>
engine::Vec vec(const json& v, const std::string& path, int n, Check check) {
  engine::Vec out(n);
  if (v.is_number()) {
    out.setConstant(check(v, path));
  } else if (v.is_array()) {
    if (static_cast<int>(v.size()) != n)
      fail(path, "must have " + std::to_string(n) + " components, not " + std::to_string(v.size()));
    for (int i = 0; i < n; ++i) out[i] = check(v[i], at(path, i));
  } else {
    fail(path, std::string("must be a number or an array of numbers, not ") + type_name(v));
  }
  return out;
}

engine::Interval interval(const json& v, const std::string& path);
// Bounds per component: [[lo, hi], ...], or one [lo, hi] for every component.
std::vector<engine::Interval> intervals(const json& v, const std::string& path, int n);
// null, or a positive weight.
std::optional<double> penalty(const json& v, const std::string& path);

}  // namespace tubeguard::api::validate
