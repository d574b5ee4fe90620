#include "server/uri.hpp"

#include "api/json_text.hpp"

namespace tubeguard::server {

using api::utf8_sequence;

namespace {

int hex(char c) {
  return c >= '0' && c <= '9'   ? c - '0'
         : c >= 'a' && c <= 'f' ? c - 'a' + 10
         : c >= 'A' && c <= 'F' ? c - 'A' + 10
                                : -1;
}

}  // namespace

bool valid_utf8(std::string_view s) {
  for (std::size_t i = 0; i < s.size();) {
    const std::size_t n = utf8_sequence(s, i);
    if (n == 0) return false;
    i += n;
  }
  return true;
}

std::string sanitize_utf8(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size();) {
    const std::size_t n = utf8_sequence(s, i);
    if (n == 0) {
      out += "\xEF\xBF\xBD";
      ++i;
    } else {
      out.append(s.substr(i, n));
      i += n;
    }
  }
  return out;
}

std::optional<std::string> percent_decode(std::string_view s, bool plus_is_space) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%') {
      if (i + 2 >= s.size() || hex(s[i + 1]) < 0 || hex(s[i + 2]) < 0) return std::nullopt;
      out += static_cast<char>(hex(s[i + 1]) * 16 + hex(s[i + 2]));
      i += 2;
    } else {
      out += plus_is_space && s[i] == '+' ? ' ' : s[i];
    }
  }
  return out;
}

std::optional<std::vector<std::string>> split_path(std::string_view path) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < path.size()) {
    while (i < path.size() && path[i] == '/') ++i;
    if (i >= path.size()) break;
    std::size_t j = path.find('/', i);
    if (j == std::string_view::npos) j = path.size();
    auto seg = percent_decode(path.substr(i, j - i), false);
    if (!seg || !valid_utf8(*seg) || seg->find('\0') != std::string::npos) return std::nullopt;
    out.push_back(std::move(*seg));
    i = j;
  }
  return out;
}

std::map<std::string, std::string> parse_query(std::string_view q,
                                               std::optional<QueryError>& error) {
  std::map<std::string, std::string> out;
  error.reset();
  std::size_t i = 0;
  while (i < q.size()) {
    std::size_t amp = q.find('&', i);
    if (amp == std::string_view::npos) amp = q.size();
    const std::string_view kv = q.substr(i, amp - i);
    i = amp + 1;
    if (kv.empty()) continue;
    const std::size_t eq = kv.find('=');
    auto key = percent_decode(kv.substr(0, eq), true);
    if (!key || !valid_utf8(*key)) {
      error = QueryError{"", "a query parameter's name is not percent-encoded UTF-8"};
      return {};
    }
    auto value = percent_decode(eq == std::string_view::npos ? "" : kv.substr(eq + 1), true);
    if (!value || !valid_utf8(*value)) {
      error = QueryError{*key, "must be percent-encoded UTF-8"};
      return {};
    }
    if (out.count(*key)) {
      error = QueryError{*key, "is given more than once"};
      return {};
    }
    out.emplace(std::move(*key), std::move(*value));
  }
  return out;
}

}  // namespace tubeguard::server
