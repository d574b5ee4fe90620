#include "campaign/json_path.hpp"

#include <cctype>
#include <charconv>

#include "api/json_text.hpp"
#include "api/validate.hpp"

namespace tubeguard::campaign {

using api::validate::fail;
using api::validate::join;
using nlohmann::json;

std::vector<PathStep> split_path(const std::string& path, const std::string& where) {
  std::vector<PathStep> steps;
  std::size_t i = 0;
  const auto bad = [&](const char* why) { fail(where, std::string("not a field path: ") + why); };
  if (path.empty() || api::utf8_length(path) > 200) bad("empty or longer than 200 characters");
  while (i < path.size()) {
    std::size_t j = i;
    while (j < path.size() && (std::isalnum(static_cast<unsigned char>(path[j])) || path[j] == '_'))
      ++j;
    if (j == i) bad("a key must be letters, digits and _");
    steps.push_back({path.substr(i, j - i), 0});
    i = j;
    while (i < path.size() && path[i] == '[') {
      std::size_t n = 0;
      const auto r = std::from_chars(path.data() + i + 1, path.data() + path.size(), n);
      if (r.ec != std::errc() || r.ptr == path.data() + path.size() || *r.ptr != ']' || n > 9999)
        bad("an index is [digits]");
      steps.push_back({"", n});
      i = static_cast<std::size_t>(r.ptr - path.data()) + 1;
    }
    if (i < path.size()) {
      if (path[i] != '.' || i + 1 == path.size()) bad("keys are joined by '.'");
      ++i;
    }
  }
  return steps;
}

namespace {

// One step of set_path into an object: its member `key`, made when the base leaves out an
// object on the way ({} means its defaults).
json* member(json* at, const std::string& key, bool make, std::string& walked,
             const std::string& where) {
  if (!at->is_object()) fail(where, (walked.empty() ? "the base" : walked) + " is not an object");
  walked = join(walked, key);
  if (make && !at->contains(key)) (*at)[key] = json::object();
  return &(*at)[key];
}

}  // namespace

void set_path(json& doc, const std::vector<PathStep>& steps, const json& v,
              const std::string& where) {
  json* at = &doc;
  std::string walked;
  for (std::size_t s = 0; s < steps.size(); ++s) {
    const PathStep& st = steps[s];
    const bool last = s + 1 == steps.size();
    if (!st.key.empty()) {
      // An array on the way must be in the base: its elements' shape is the document's.
      const bool next_is_index = !last && steps[s + 1].key.empty();
      if (next_is_index && at->is_object() && !at->contains(st.key))
        fail(where, join(walked, st.key) + " is not in the base scenario");
      at = member(at, st.key, !last, walked, where);
      continue;
    }
    walked += "[";
    walked += std::to_string(st.index);
    walked += "]";
    if (!at->is_array() || st.index >= at->size())
      fail(where, walked + " is not in the base scenario");
    at = &(*at)[st.index];
  }
  *at = v;
}

}  // namespace tubeguard::campaign
