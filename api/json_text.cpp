#include "api/json_text.hpp"

#include <algorithm>
#include <array>
#include <optional>
#include <utility>
#include <vector>

namespace tubeguard::api {

using nlohmann::json;

namespace {

constexpr std::string_view kReplacement = "\xEF\xBF\xBD";  // U+FFFD
constexpr std::string_view kEllipsis = "\xE2\x80\xA6";     // U+2026

// nlohmann's parse_error text, without the "last read: '...'" part that quotes input bytes.
// What remains is nlohmann's own fixed vocabulary; anything else is masked all the same.
std::string syntax_detail(const json::exception& e) {
  if (e.id == 406) return "number out of range";  // the text quotes the number
  std::string what = e.what();
  const auto start = what.find("syntax error");
  if (start == std::string::npos) return "syntax error";
  what = what.substr(start);
  if (const auto quote = what.find("; last read: '"); quote != std::string::npos) {
    static constexpr std::array<std::string_view, 16> kTokens = {"<uninitialized>",
                                                                 "true literal",
                                                                 "false literal",
                                                                 "null literal",
                                                                 "string literal",
                                                                 "number literal",
                                                                 "'['",
                                                                 "'{'",
                                                                 "']'",
                                                                 "'}'",
                                                                 "':'",
                                                                 "','",
                                                                 "<parse error>",
                                                                 "end of input",
                                                                 "'[', '{', or a literal",
                                                                 "unknown token"};
    std::string expected;
    if (const auto at = what.rfind("; expected "); at != std::string::npos && at > quote) {
      const std::string_view name = std::string_view(what).substr(at + 11);
      for (std::string_view t : kTokens)
        if (name == t) expected = what.substr(at);
    }
    what = what.substr(0, quote) + expected;
  }
  for (char& c : what)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7E) c = '?';
  return what;
}

[[noreturn]] void malformed(std::string_view text, std::size_t byte, const std::string& detail) {
  // Line and column of the byte, as an editor shows them (1-based).
  std::size_t line = 1, col = 1;
  for (std::size_t i = 0; i + 1 < byte && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      col = 1;
    } else {
      ++col;
    }
  }
  throw ScenarioError("", "invalid JSON at line " + std::to_string(line) + ", column " +
                              std::to_string(col) + " (byte " + std::to_string(byte) +
                              "): " + detail);
}

// Builds the document from nlohmann's SAX events, as its own DOM parser does, and refuses
// repeated keys and deep nesting on the way.
class StrictBuilder {
 public:
  explicit StrictBuilder(json& root) : root_(root) {}

  bool null() { return put(nullptr); }
  bool boolean(bool v) { return put(v); }
  bool number_integer(json::number_integer_t v) { return put(v); }
  bool number_unsigned(json::number_unsigned_t v) { return put(v); }
  bool number_float(json::number_float_t v, const json::string_t&) { return put(v); }
  bool string(json::string_t& v) { return put(std::move(v)); }
  bool binary(json::binary_t&) { return false; }  // JSON text has none
  bool start_object(std::size_t) { return open(json::object()); }
  bool start_array(std::size_t) { return open(json::array()); }
  bool end_object() { return close(); }
  bool end_array() { return close(); }

  bool key(json::string_t& k) {
    Frame& f = stack_.back();
    if (f.value->contains(k)) {
      duplicate_ = path_to(k);
      return false;
    }
    f.slot = &(*f.value)[k];
    f.key = std::move(k);
    return true;
  }

  bool parse_error(std::size_t position, const std::string&, const json::exception& e) {
    error_byte_ = position;
    error_ = syntax_detail(e);
    return false;
  }

  // Why the parse stopped, if it did.
  const std::optional<std::string>& duplicate() const { return duplicate_; }
  bool too_deep() const { return too_deep_; }
  const std::string& error() const { return error_; }
  std::size_t error_byte() const { return error_byte_; }

 private:
  struct Frame {
    json* value;
    json* slot = nullptr;  // objects: the value of the current key
    std::string key;
  };

  json* place(json&& v) {
    if (stack_.empty()) {
      root_ = std::move(v);
      return &root_;
    }
    Frame& f = stack_.back();
    if (f.value->is_array()) {
      f.value->push_back(std::move(v));
      return &f.value->back();
    }
    *f.slot = std::move(v);
    return f.slot;
  }
  bool put(json&& v) {
    place(std::move(v));
    return true;
  }
  bool open(json&& container) {
    if (stack_.size() >= static_cast<std::size_t>(kMaxJsonDepth)) {
      too_deep_ = true;
      return false;
    }
    stack_.push_back(Frame{place(std::move(container)), nullptr, {}});
    return true;
  }
  bool close() {
    stack_.pop_back();
    return true;
  }

  // The JSON path of key `k` of the innermost object, in the scenario's error-path style.
  std::string path_to(const std::string& k) const {
    std::string path;
    auto add_key = [&](const std::string& key) {
      if (!path.empty()) path += '.';
      path += safe_excerpt(key);
    };
    for (std::size_t i = 0; i + 1 < stack_.size(); ++i) {
      const Frame& f = stack_[i];
      if (f.value->is_array()) {
        path += "[" + std::to_string(f.value->size() - 1) + "]";
      } else {
        add_key(f.key);
      }
    }
    add_key(k);
    return path;
  }

  json& root_;
  std::vector<Frame> stack_;
  std::optional<std::string> duplicate_;
  bool too_deep_ = false;
  std::string error_;
  std::size_t error_byte_ = 0;
};

}  // namespace

json parse_json_text(std::string_view text) {
  // nlohmann skips a BOM silently and reads a NUL byte as the end of the input (so that
  // anything after one would pass unread): both are refused before it sees the text.
  if (text.substr(0, 3) == "\xEF\xBB\xBF") malformed(text, 1, "a byte order mark is not allowed");
  if (const auto nul = text.find('\0'); nul != std::string_view::npos)
    malformed(text, nul + 1, "NUL byte");
  json root;
  StrictBuilder builder(root);
  if (json::sax_parse(text.begin(), text.end(), &builder)) return root;
  if (builder.duplicate()) throw ScenarioError(*builder.duplicate(), "duplicate key");
  if (builder.too_deep())
    throw ScenarioError(
        "", "invalid JSON: nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
  malformed(text, builder.error_byte(), builder.error());
}

std::string safe_excerpt(std::string_view s, std::size_t max_bytes) {
  std::string out;
  out.reserve(std::min(s.size(), max_bytes) + kEllipsis.size());
  for (std::size_t i = 0; i < s.size();) {
    char32_t cp = 0;
    std::size_t n = utf8_sequence(s, i, cp);
    const bool control = cp < 0x20 || (cp >= 0x7F && cp <= 0x9F);
    const std::string_view piece = n == 0 || control ? kReplacement : s.substr(i, n);
    if (out.size() + piece.size() > max_bytes) {
      out += kEllipsis;
      break;
    }
    out += piece;
    i += n == 0 ? 1 : n;
  }
  return out;
}

std::size_t utf8_sequence(std::string_view s, std::size_t i, char32_t& cp) {
  const auto b = [&](std::size_t j) { return static_cast<unsigned char>(s[j]); };
  const unsigned char c = b(i);
  if (c < 0x80) {
    cp = c;
    return 1;
  }
  std::size_t n;
  char32_t min;
  if ((c & 0xE0) == 0xC0) {
    n = 2, cp = c & 0x1F, min = 0x80;
  } else if ((c & 0xF0) == 0xE0) {
    n = 3, cp = c & 0x0F, min = 0x800;
  } else if ((c & 0xF8) == 0xF0) {
    n = 4, cp = c & 0x07, min = 0x10000;
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  for (std::size_t j = 1; j < n; ++j) {
    if ((b(i + j) & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (b(i + j) & 0x3F);
  }
  if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
  return n;
}

std::size_t utf8_sequence(std::string_view s, std::size_t i) {
  char32_t cp;
  return utf8_sequence(s, i, cp);
}

std::size_t utf8_length(std::string_view s) {
  std::size_t n = 0;
  for (const char c : s) n += (static_cast<unsigned char>(c) & 0xC0) != 0x80;
  return n;
}

}  // namespace tubeguard::api
