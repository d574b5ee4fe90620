#include "campaign/record.hpp"

#include <type_traits>

#include "api/json_text.hpp"

namespace tubeguard::campaign {

using nlohmann::json;

namespace {

template <typename T>
json value_json(const T& v) {
  return json(v);
}
template <typename T>
json value_json(const std::optional<T>& v) {
  return v ? json(*v) : json(nullptr);
}
json value_json(const std::vector<Detection>& ds) {
  json out = json::array();
  for (const Detection& d : ds) {
    json one = json::array();
    for (const DetectionField& f : detection_fields)
      std::visit([&](auto m) { one.push_back(value_json(d.*m)); }, f.member);
    out.push_back(std::move(one));
  }
  return out;
}

// A run file is the program's own output, but may have been edited or damaged: its integers
// are read checked (a json::exception, which merge reports with the file's name).
template <typename T>
T value_of(const json& j) {
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>)
    return api::json_integer<T>(j);
  else
    return j.get<T>();
}
template <typename T>
void read_value(const json& j, T& out) {
  out = value_of<T>(j);
}
template <typename T>
void read_value(const json& j, std::optional<T>& out) {
  out = j.is_null() ? std::nullopt : std::optional<T>(value_of<T>(j));
}
void read_value(const json& j, std::vector<Detection>& out) {
  for (const json& d : j) {
    Detection x;
    for (std::size_t i = 0; i < std::size(detection_fields); ++i)
      std::visit([&](auto m) { read_value(d.at(i), x.*m); }, detection_fields[i].member);
    out.push_back(x);
  }
}

}  // namespace

json record_json(const RunRecord& r) {
  json j = json::object();
  for (const RecordField& f : record_fields)
    std::visit([&](auto m) { j[std::string(f.name)] = value_json(r.*m); }, f.member);
  return j;
}

RunRecord record_from_json(const json& j) {
  RunRecord r;
  for (const RecordField& f : record_fields)
    std::visit([&](auto m) { read_value(j.at(std::string(f.name)), r.*m); }, f.member);
  return r;
}

}  // namespace tubeguard::campaign
