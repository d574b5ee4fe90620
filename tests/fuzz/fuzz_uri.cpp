// The request target's pieces (server/uri.hpp), against their own promises: sanitize_utf8
// gives UTF-8 and leaves UTF-8 alone, split_path and parse_query give UTF-8 or refuse, and
// percent_decode undoes percent-encoding.
#include <cstdint>
#include <optional>
#include <string>

#include "server/uri.hpp"
#include "tests/fuzz/fuzz.hpp"

using namespace tubeguard;
using fuzz::require;

namespace {

std::string percent_encode(std::string_view s) {
  static const char* hex = "0123456789ABCDEF";
  std::string out;
  for (unsigned char c : s) {
    out += '%';
    out += hex[c >> 4];
    out += hex[c & 15];
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view s = fuzz::text_of(data, size);

  const std::string clean = server::sanitize_utf8(s);
  require(server::valid_utf8(clean), "sanitize_utf8 gives UTF-8");
  require(server::sanitize_utf8(clean) == clean, "sanitize_utf8 is idempotent");
  if (server::valid_utf8(s)) require(clean == s, "sanitize_utf8 leaves UTF-8 alone");
  require(clean.size() >= s.size(), "sanitizing drops no byte without a replacement");

  for (const bool plus : {false, true}) {
    const auto decoded = server::percent_decode(s, plus);
    if (decoded) {
      require(decoded->size() <= s.size(), "decoding never lengthens");
      if (s.find('%') == std::string_view::npos && (!plus || s.find('+') == std::string_view::npos))
        require(*decoded == s, "text without escapes decodes to itself");
    }
    const auto round = server::percent_decode(percent_encode(s), plus);
    require(round && *round == s, "percent_decode undoes percent-encoding");
  }

  if (const auto parts = server::split_path(s)) {
    for (const auto& p : *parts) {
      require(!p.empty(), "path segments are not empty");
      require(server::valid_utf8(p), "path segments are UTF-8", p);
      require(p.find('\0') == std::string::npos, "path segments hold no NUL", p);
    }
  }

  std::optional<server::QueryError> error;
  const auto query = server::parse_query(s, error);
  if (error) {
    require(query.empty(), "a query error gives no parameters");
    require(server::valid_utf8(error->key), "a query error's key is UTF-8", error->key);
    require(server::valid_utf8(error->message), "a query error's message is UTF-8");
  }
  for (const auto& [k, v] : query) {
    require(server::valid_utf8(k), "query keys are UTF-8", k);
    require(server::valid_utf8(v), "query values are UTF-8", v);
  }
  return 0;
}
