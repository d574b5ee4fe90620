// The request target, taken apart: path segments, query parameters, percent-decoding, and the
// check that text from a client is UTF-8 before it may reach a JSON body, a log line or a label.
// Pure functions of their input, so a fuzz target can drive them directly.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace tubeguard::server {

// Whether `s` is well-formed UTF-8 (no overlong forms, surrogates or code points past U+10FFFF).
bool valid_utf8(std::string_view s);

// `s` with every ill-formed byte replaced by U+FFFD, for echoing client text back safely.
std::string sanitize_utf8(std::string_view s);

// Decodes %XX escapes (and '+' as a space when `plus_is_space`, as in a query). Nullopt for a
// malformed escape ('%' not followed by two hex digits).
std::optional<std::string> percent_decode(std::string_view s, bool plus_is_space);

// Non-empty segments of a path, percent-decoded; nullopt when a segment does not decode to
// UTF-8 without a NUL (such a path names no route).
std::optional<std::vector<std::string>> split_path(std::string_view path);

struct QueryError {
  std::string key;  // the offending key as far as it could be read (UTF-8), or ""
  std::string message;
};

// key=value pairs, both percent-decoded. A repeated key, a malformed escape, or a key or value
// that is not UTF-8 is an error.
std::map<std::string, std::string> parse_query(std::string_view query,
                                               std::optional<QueryError>& error);

}  // namespace tubeguard::server
