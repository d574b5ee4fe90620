#include "campaign/cells.hpp"

#include <charconv>

namespace tubeguard::campaign {

void append_num(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

void append_opt(std::string& out, const std::optional<double>& v) {
  if (v) append_num(out, *v);
}

void append_value(std::string& out, const nlohmann::json& v) {
  if (v.is_number_float()) return append_num(out, v.get<double>());
  const std::string s = v.dump();
  if (s.find_first_of(",\"\n") == std::string::npos) {
    out += s;
    return;
  }
  out += '"';
  for (char ch : s) {
    if (ch == '"') out += '"';
    out += ch;
  }
  out += '"';
}

}  // namespace tubeguard::campaign
