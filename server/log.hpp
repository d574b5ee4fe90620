// Event log of `tubeguard serve`: one line per event on standard error, which journald (or a
// container runtime) collects. Text lines read "LEVEL: message session=ID key=value..."; JSON
// lines are one object with "ts" (ISO-8601 UTC), "level", "msg", "session" where there is one,
// and the event's other fields. The engine never logs: it stays free of clocks and I/O.
#pragma once

#include <chrono>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace tubeguard::server::log {

enum class Level { debug, info, warning, error };
enum class Format { text, json };

const char* level_name(Level level);
bool parse_level(std::string_view name, Level& out);
bool parse_format(std::string_view name, Format& out);

// Set once at start-up, before other threads log.
void configure(Format format, Level level);
bool enabled(Level level);

// `fields`: a JSON object; its "session", if any, comes right after the message.
void write(Level level, std::string_view msg,
           const nlohmann::json& fields = nlohmann::json::object());
inline void debug(std::string_view msg, const nlohmann::json& f = nlohmann::json::object()) {
  write(Level::debug, msg, f);
}
inline void info(std::string_view msg, const nlohmann::json& f = nlohmann::json::object()) {
  write(Level::info, msg, f);
}
inline void warning(std::string_view msg, const nlohmann::json& f = nlohmann::json::object()) {
  write(Level::warning, msg, f);
}
inline void error(std::string_view msg, const nlohmann::json& f = nlohmann::json::object()) {
  write(Level::error, msg, f);
}

// One line, without its newline (what write() prints, minus any journald priority prefix).
std::string format_line(Format format, Level level, std::string_view msg,
                        const nlohmann::json& fields, std::chrono::system_clock::time_point now);

}  // namespace tubeguard::server::log
