// Readers of the two documents the contract tests check against the code's tables: api/openapi.yaml
// by its indentation (the file keeps two spaces a level, lists as "- a" or "[a, b]") and
// api/CONTRACT.md by its lines and table rows. Enough for the lists these documents hold, no more.
#pragma once

#include <gtest/gtest.h>

#include <cstddef>
#include <fstream>
#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

namespace tubeguard::documents {

inline constexpr std::size_t npos = std::string::npos;

inline std::vector<std::string> read_lines(const char* path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << "cannot read " << path;
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

inline std::size_t indent(const std::string& line) {
  const std::size_t n = line.find_first_not_of(' ');
  return n == npos ? line.size() : n;
}

inline bool blank(const std::string& line) { return line.find_first_not_of(' ') == npos; }

inline std::string trimmed(std::string_view s) {
  const std::size_t b = s.find_first_not_of(' ');
  if (b == std::string_view::npos) return "";
  return std::string(s.substr(b, s.find_last_not_of(' ') - b + 1));
}

// The line after `from` that is `text` at `indent` spaces, within the block of `from`; npos if
// there is none (or `from` is npos).
inline std::size_t find(const std::vector<std::string>& lines, std::size_t from,
                        std::size_t at_indent, const std::string& text) {
  if (from == npos) return npos;
  for (std::size_t i = from + 1; i < lines.size(); ++i) {
    if (blank(lines[i])) continue;
    if (indent(lines[i]) < at_indent) break;
    if (lines[i] == std::string(at_indent, ' ') + text) return i;
  }
  return npos;
}

// The line of the block of `from` (one level deeper) whose key is `key`: "key:" alone or
// "key: value"; npos if none.
inline std::size_t key(const std::vector<std::string>& lines, std::size_t from,
                       const std::string& name) {
  if (from == npos) return npos;
  const std::size_t at = indent(lines[from]) + 2;
  for (std::size_t i = from + 1; i < lines.size(); ++i) {
    if (blank(lines[i])) continue;
    if (indent(lines[i]) < at) break;
    if (indent(lines[i]) == at && lines[i].compare(at, name.size() + 1, name + ":") == 0) return i;
  }
  return npos;
}

// A path of keys below `from`, each one level deeper than the last.
inline std::size_t path(const std::vector<std::string>& lines, std::size_t from,
                        std::initializer_list<const char*> keys) {
  for (const char* k : keys) from = key(lines, from, k);
  return from;
}

// The entries of the block below line `at`, one level (2 spaces) deeper: keys of a map ("a:"),
// or items of a list ("- a"); or, for a line "key: [a, b]", its items.
inline std::vector<std::string> entries(const std::vector<std::string>& lines, std::size_t at) {
  std::vector<std::string> out;
  if (at == npos) return out;
  if (const std::size_t open = lines[at].find(": ["); open != npos) {
    const std::string& l = lines[at];
    const std::string items = l.substr(open + 3, l.rfind(']') - open - 3);
    for (std::size_t b = 0; b <= items.size();) {
      std::size_t e = items.find(',', b);
      if (e == npos) e = items.size();
      out.push_back(trimmed(std::string_view(items).substr(b, e - b)));
      b = e + 1;
    }
    return out;
  }
  const std::size_t deeper = indent(lines[at]) + 2;
  for (std::size_t i = at + 1; i < lines.size(); ++i) {
    if (blank(lines[i])) continue;
    if (indent(lines[i]) < deeper) break;
    if (indent(lines[i]) > deeper) continue;
    std::string entry = lines[i].substr(deeper);
    if (entry.rfind("- ", 0) == 0) entry = entry.substr(2);
    if (entry.find(':') != npos) entry = entry.substr(0, entry.find(':'));
    out.push_back(entry);
  }
  return out;
}

// The line of components.schemas.NAME in the OpenAPI document, or npos.
inline std::size_t schema(const std::vector<std::string>& lines, const std::string& name) {
  // Line 0 is "openapi: ...", so searching after it misses nothing.
  return find(lines, find(lines, find(lines, 0, 0, "components:"), 2, "schemas:"), 4, name + ":");
}

// The first line at or after `from` that begins with `prefix`, or npos.
inline std::size_t starting(const std::vector<std::string>& lines, std::size_t from,
                            std::string_view prefix) {
  if (from == npos) return npos;
  for (std::size_t i = from; i < lines.size(); ++i)
    if (std::string_view(lines[i]).substr(0, prefix.size()) == prefix) return i;
  return npos;
}

// The cells of a Markdown table row "| a | b |", trimmed.
inline std::vector<std::string> cells(const std::string& row) {
  std::vector<std::string> out;
  std::size_t b = row.find('|');
  while (b != npos) {
    const std::size_t e = row.find('|', b + 1);
    if (e == npos) break;
    out.push_back(trimmed(std::string_view(row).substr(b + 1, e - b - 1)));
    b = e;
  }
  return out;
}

// What stands in backticks in a text, without the quotes of a JSON string ("`\"a\"`" is a).
inline std::vector<std::string> quoted(std::string_view text) {
  std::vector<std::string> out;
  for (std::size_t b = text.find('`'); b != std::string_view::npos; b = text.find('`', b + 1)) {
    const std::size_t e = text.find('`', b + 1);
    if (e == std::string_view::npos) break;
    std::string word(text.substr(b + 1, e - b - 1));
    if (word.size() >= 2 && word.front() == '"' && word.back() == '"')
      word = word.substr(1, word.size() - 2);
    out.push_back(word);
    b = e;
  }
  return out;
}

}  // namespace tubeguard::documents
