// Reading JSON text strictly, and quoting document content in messages safely.
//
// Error messages travel into JSON error bodies, logs and terminals: they never carry raw bytes
// of the input, only fixed text, numbers and excerpts made safe by safe_excerpt().
#pragma once

#include <cstddef>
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

}  // namespace tubeguard::api
