// Reading JSON text strictly, and quoting document content in messages safely.
//
// Error messages travel into JSON error bodies, logs and terminals: they never carry raw bytes
// of the input, only fixed text, numbers and excerpts made safe by safe_excerpt().
#pragma once

#include <cmath>
#include <concepts>
#include <cstddef>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "api/scenario.hpp"

namespace tubeguard::api {

// Deepest nesting of arrays and objects that parse_json_text accepts (the root is depth 1).
inline constexpr int kMaxJsonDepth = 64;

// One JSON document, stricter than nlohmann::json::parse: rejects a UTF-8 byte order mark, any
// NUL byte, content after the document, a key repeated within one object (at any depth), invalid
// UTF-8 and nesting deeper than kMaxJsonDepth. Throws ScenarioError: path "" and a message
// "invalid JSON at line L, column C (byte B): ..." for malformed text; the JSON path of the
// repeated key ("attacks[0].profile.value") and "duplicate key" for a duplicate.
nlohmann::json parse_json_text(std::string_view text);

// `s` as message text that is safe anywhere: valid UTF-8 without control characters (invalid
// bytes and controls become U+FFFD), at most `max_bytes` long, cut at a character boundary and
// ended with "…" when longer.
std::string safe_excerpt(std::string_view s, std::size_t max_bytes = 64);

// Length of the well-formed UTF-8 sequence at s[i] and its code point, or 0 if ill-formed
// (overlong forms, surrogates and code points above U+10FFFF included; RFC 3629). The one
// decoder of the api and the service; render keeps its own, as it may include only render/.
std::size_t utf8_sequence(std::string_view s, std::size_t i, char32_t& cp);
std::size_t utf8_sequence(std::string_view s, std::size_t i);

// Characters (code points) of a string from a parsed document, which is valid UTF-8: what the
// contract's "N characters" limits count.
std::size_t utf8_length(std::string_view s);

// The integer that a JSON value holds, for files this program wrote and reads back (run
// records, a campaign's status): an integer, or a whole number written as a double, within
// T's range. Throws nlohmann::json::type_error for anything else (a fraction, a string) and
// out_of_range past T's range, where get<T>() would convert a double with undefined behaviour.
template <std::integral T>
T json_integer(const nlohmann::json& j) {
  using json = nlohmann::json;
  using L = std::numeric_limits<T>;
  if (j.is_number_unsigned()) {
    if (j.get<std::uint64_t>() > static_cast<std::uint64_t>(L::max()))
      throw json::out_of_range::create(406, "integer out of range", &j);
    return static_cast<T>(j.get<std::uint64_t>());
  }
  if (j.is_number_integer()) {
    const std::int64_t v = j.get<std::int64_t>();
    if (v < static_cast<std::int64_t>(L::min()) ||
        (v > 0 && static_cast<std::uint64_t>(v) > static_cast<std::uint64_t>(L::max())))
      throw json::out_of_range::create(406, "integer out of range", &j);
    return static_cast<T>(v);
  }
  if (!j.is_number_float()) throw json::type_error::create(302, "not a number", &j);
  const double d = j.get<double>();
  if (d != std::floor(d)) throw json::type_error::create(302, "not an integer", &j);
  // -2^63 and 2^64 (for an unsigned 64-bit T) are exact doubles; L::max() + 1 is a power of two.
  const double limit = std::ldexp(1.0, L::digits);
  if (d < static_cast<double>(L::min()) || d >= limit)
    throw json::out_of_range::create(406, "integer out of range", &j);
  return static_cast<T>(d);
}

}  // namespace tubeguard::api
