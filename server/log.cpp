#include "server/log.hpp"

#include <sys/stat.h>

#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <mutex>

namespace tubeguard::server::log {

using nlohmann::json;

namespace {

Format g_format = Format::text;
Level g_level = Level::info;
bool g_journal = false;  // stderr is journald's stream: prefix lines with their priority
std::mutex g_mutex;

std::string dump(const json& v) {
  // Messages may carry bytes from requests; never throw on invalid UTF-8.
  return v.dump(-1, ' ', false, json::error_handler_t::replace);
}

// A text-mode value: bare when unambiguous, else JSON-quoted (so it stays on one line).
std::string text_value(const json& v) {
  if (!v.is_string()) return dump(v);
  const auto& s = v.get_ref<const std::string&>();
  bool bare = !s.empty();
  for (const unsigned char c : s)
    if (c <= ' ' || c == '"' || c == '=' || c == '\\' || c == 0x7f) bare = false;
  return bare ? s : dump(v);
}

std::string one_line(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
    if (c == '\n') {
      out += "\\n";
    } else if (static_cast<unsigned char>(c) < ' ' && c != '\t') {
      out += '?';
    } else {
      out += c;
    }
  }
  return out;
}

std::string iso8601(std::chrono::system_clock::time_point now) {
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count();
  const std::time_t secs = static_cast<std::time_t>(ms / 1000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[96];  // room for any int, so the compiler can see nothing is cut
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<int>(ms % 1000));
  return buf;
}

// systemd sets JOURNAL_STREAM=DEV:INODE when stdout/stderr go to the journal.
bool stderr_is_journal() {
  const char* env = std::getenv("JOURNAL_STREAM");
  if (!env) return false;
  unsigned long long dev = 0, ino = 0;
  if (std::sscanf(env, "%llu:%llu", &dev, &ino) != 2) return false;
  struct stat st {};
  if (fstat(2, &st) != 0) return false;
  return static_cast<unsigned long long>(st.st_dev) == dev &&
         static_cast<unsigned long long>(st.st_ino) == ino;
}

int syslog_priority(Level level) {
  switch (level) {
    case Level::debug:
      return 7;
    case Level::info:
      return 6;
    case Level::warning:
      return 4;
    case Level::error:
      return 3;
  }
  return 6;
}

}  // namespace

const char* level_name(Level level) {
  switch (level) {
    case Level::debug:
      return "debug";
    case Level::info:
      return "info";
    case Level::warning:
      return "warning";
    case Level::error:
      return "error";
  }
  return "info";
}

bool parse_level(std::string_view name, Level& out) {
  for (const Level l : {Level::debug, Level::info, Level::warning, Level::error})
    if (name == level_name(l)) {
      out = l;
      return true;
    }
  return false;
}

bool parse_format(std::string_view name, Format& out) {
  if (name == "text") {
    out = Format::text;
  } else if (name == "json") {
    out = Format::json;
  } else {
    return false;
  }
  return true;
}

void configure(Format format, Level level) {
  g_format = format;
  g_level = level;
  g_journal = stderr_is_journal();
}

bool enabled(Level level) { return level >= g_level; }

std::string format_line(Format format, Level level, std::string_view msg, const json& fields,
                        std::chrono::system_clock::time_point now) {
  const json* session =
      fields.is_object() && fields.contains("session") ? &fields["session"] : nullptr;
  std::string line;
  if (format == Format::json) {
    // Built by hand to keep a readable key order: ts, level, msg, session, the rest.
    line = "{\"ts\":\"" + iso8601(now) + "\",\"level\":\"" + level_name(level) +
           "\",\"msg\":" + dump(json(std::string(msg)));
    if (session) line += ",\"session\":" + dump(*session);
    if (fields.is_object())
      for (const auto& [key, value] : fields.items())
        if (key != "session") line += "," + dump(json(key)) + ":" + dump(value);
    line += "}";
  } else {
    // No timestamp: journald stamps every line.
    line = std::string(level_name(level)) + ": " + one_line(msg);
    if (session) line += " session=" + text_value(*session);
    if (fields.is_object())
      for (const auto& [key, value] : fields.items())
        if (key != "session") line += " " + key + "=" + text_value(value);
  }
  return line;
}

void write(Level level, std::string_view msg, const json& fields) {
  if (!enabled(level)) return;
  std::string line = format_line(g_format, level, msg, fields, std::chrono::system_clock::now());
  if (g_journal) line = "<" + std::to_string(syslog_priority(level)) + ">" + line;
  line += '\n';
  std::lock_guard lock(g_mutex);
  std::fwrite(line.data(), 1, line.size(), stderr);
  std::fflush(stderr);
}

}  // namespace tubeguard::server::log
