// Scenario fields by their JSON path ("attacks[0].profile.slope"): where a grid axis puts its
// values in each point's document.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace tubeguard::campaign {

struct PathStep {
  std::string key;  // empty for an index
  std::size_t index = 0;
};

// "attacks[0].profile.slope" -> attacks, [0], profile, slope; anything else is an error at
// `where`.
std::vector<PathStep> split_path(const std::string& path, const std::string& where);

// Sets the field at `steps` of doc to v: every object and array on the way must exist, the last
// key may be new (a field the base leaves at its default).
void set_path(nlohmann::json& doc, const std::vector<PathStep>& steps, const nlohmann::json& v,
              const std::string& where);

}  // namespace tubeguard::campaign
