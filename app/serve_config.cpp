#include "app/serve_config.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <sstream>
#include <type_traits>
#include <vector>

namespace tubeguard::app {

namespace log = server::log;
namespace {

constexpr std::size_t kMaxTokenFile = 4096;
constexpr std::size_t kMaxConfigFile = 1 << 20;

// Sets one option from its text; returns what is wrong with the value, or "".
using Setter =
    std::function<std::string(ServeConfig&, const std::string& value, const std::string& base)>;

struct Option {
  const char* name;
  bool flag;  // on the command line: --NAME or --no-NAME, no value
  Setter set;
  // The value as the help text gives its default ("" when it words it otherwise).
  std::function<std::string(const ServeConfig&)> show = [](const ServeConfig&) { return ""; };
};

std::string count(const std::string& s, long lo, long hi, long& out) {
  long v = 0;
  const char* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, v);
  if (s.empty() || r.ec != std::errc() || r.ptr != end || v < lo || v > hi)
    return "must be a number from " + std::to_string(lo) + " to " + std::to_string(hi);
  out = v;
  return "";
}

std::string shown(double v) {
  if (v == std::floor(v) && std::fabs(v) < 1e15) return std::to_string(static_cast<long long>(v));
  std::ostringstream o;
  o << v;
  return o.str();
}

// A whole number from lo to hi into the field `get` names (in units of `scale`: MB as bytes).
template <class Get>
Option count_option(const char* name, long lo, long hi, Get get, double scale = 1.0) {
  return {name, false,
          [=](ServeConfig& c, const std::string& v, const std::string&) {
            long n = 0;
            std::string err = count(v, lo, hi, n);
            using Field = std::remove_reference_t<decltype(get(c))>;
            if (err.empty()) get(c) = static_cast<Field>(static_cast<double>(n) * scale);
            return err;
          },
          [=](const ServeConfig& c) { return shown(static_cast<double>(get(c)) / scale); }};
}

std::string truth(const std::string& v, bool& out) {
  if (v == "true" || v == "yes" || v == "on" || v == "1") {
    out = true;
  } else if (v == "false" || v == "no" || v == "off" || v == "0") {
    out = false;
  } else {
    return "must be true or false";
  }
  return "";
}

std::string set_listen(ServeConfig& c, const std::string& v, const std::string&) {
  const auto colon = v.rfind(':');
  long port = 0;
  if (colon == std::string::npos || !count(v.substr(colon + 1), 0, 65535, port).empty())
    return "must be HOST:PORT, e.g. 127.0.0.1:8080";
  std::string host = v.substr(0, colon);
  if (host.size() > 1 && host.front() == '[' && host.back() == ']')
    host = host.substr(1, host.size() - 2);
  boost::system::error_code ec;
  const auto address = boost::asio::ip::make_address(host, ec);
  if (ec) return "cannot parse address '" + host + "'";
  c.listen = v;
  c.address = address;
  c.port = static_cast<unsigned short>(port);
  return "";
}

std::string set_solve_time(ServeConfig& c, const std::string& v, const std::string&) {
  double d = 0;
  const char* end = v.data() + v.size();
  const auto r = std::from_chars(v.data(), end, d);
  if (v.empty() || r.ec != std::errc() || r.ptr != end || !(d >= 0.001 && d <= 3600))
    return "must be a number of seconds from 0.001 to 3600";
  c.service.solve_time_limit = d;
  return "";
}

// A file or folder, relative to the configuration file's directory.
template <class Get>
Option path_option(const char* name, const char* needs, Get get) {
  return {name, false, [=](ServeConfig& c, const std::string& v, const std::string& base) {
            if (v.empty()) return std::string(needs);
            get(c) = base.empty() || v.front() == '/' ? v : base + "/" + v;
            return std::string();
          }};
}

// One row per option, in the order of the help text; the defaults are the owners' own.
const std::vector<Option>& options() {  // NOLINT(readability-function-size)
  static const std::vector<Option> rows = {
      {"listen", false, set_listen, [](const ServeConfig& c) { return c.listen; }},
      path_option(
          "token-file", "needs a file", [](auto& c) -> auto& { return c.token_file; }),
      path_option(
          "state-dir", "needs a folder", [](auto& c) -> auto& { return c.state_dir; }),
      {"no-state", true,
       [](ServeConfig& c, const std::string& v, const std::string&) {
         return truth(v, c.no_state);
       }},
      count_option(
          "checkpoint-steps", 1, 10'000'000,
          [](auto& c) -> auto& { return c.service.checkpoint_steps; }),
      count_option(
          "max-sessions", 1, 100'000, [](auto& c) -> auto& { return c.service.max_sessions; }),
      count_option(
          "max-samples", 1, 10'000'000, [](auto& c) -> auto& { return c.service.max_samples; }),
      count_option(
          "max-model-memory", 1, 1 << 20,
          [](auto& c) -> auto& { return c.service.max_model_memory; }, 1 << 20),
      count_option(
          "max-connections", 1, 1'000'000, [](auto& c) -> auto& { return c.http.max_connections; }),
      count_option(
          "request-timeout", 1, 3600, [](auto& c) -> auto& { return c.http.header_timeout_s; }),
      count_option(
          "max-horizon", 2, 500, [](auto& c) -> auto& { return c.service.max_horizon; }),
      count_option(
          "max-run-work", 1, 1'000'000'000'000L,
          [](auto& c) -> auto& { return c.service.max_run_work; }),
      {"solve-time-limit", false, set_solve_time,
       [](const ServeConfig& c) { return shown(c.service.solve_time_limit); }},
      count_option(
          "solve-iteration-limit", 1, 10'000,
          [](auto& c) -> auto& { return c.service.solve_iteration_limit; }),
      count_option(
          "max-campaigns", 1, 1000,
          [](auto& c) -> auto& { return c.service.campaigns.max_campaigns; }),
      count_option(
          "max-campaign-runs", 1, 1'000'000,
          [](auto& c) -> auto& { return c.service.campaigns.max_runs; }),
      count_option(
          "max-campaign-steps", 1, 1'000'000'000'000L,
          [](auto& c) -> auto& { return c.service.campaigns.max_steps; }),
      count_option(
          "campaign-nice", 0, 19, [](auto& c) -> auto& { return c.service.campaigns.nice; }),
      count_option(
          "max-campaign-output", 1, 100'000,
          [](auto& c) -> auto& { return c.service.campaigns.max_output_bytes; }, 1e6),
      count_option(
          "threads", 1, 64, [](auto& c) -> auto& { return c.threads; }),
      // 0 (the default) is one per core, which the help says in words.
      {"steppers", false,
       count_option(
           "steppers", 1, 64, [](auto& c) -> auto& { return c.service.steppers; })
           .set},
      {"demo", true,
       [](ServeConfig& c, const std::string& v, const std::string&) { return truth(v, c.demo); }},
      {"modbus-allow", false,
       [](ServeConfig& c, const std::string& v, const std::string&) -> std::string {
         std::vector<std::string> patterns;
         std::size_t at = 0;
         while (at <= v.size()) {
           const std::size_t comma = std::min(v.find(',', at), v.size());
           const std::string p = v.substr(at, comma - at);
           if (p.empty() || p.find(':') == std::string::npos)
             return "must be HOST:PORT patterns separated by commas ('*' any characters), e.g. "
                    "127.*:*,10.0.0.5:502";
           patterns.push_back(p);
           at = comma + 1;
         }
         c.service.modbus_allow = std::move(patterns);
         return "";
       },
       [](const ServeConfig& c) {
         std::string out;
         for (const std::string& p : c.service.modbus_allow) out += (out.empty() ? "" : ",") + p;
         return out;
       }},
      {"log-format", false,
       [](ServeConfig& c, const std::string& v, const std::string&) -> std::string {
         return log::parse_format(v, c.log_format) ? "" : "must be text or json";
       }},
      {"log-level", false,
       [](ServeConfig& c, const std::string& v, const std::string&) -> std::string {
         return log::parse_level(v, c.log_level) ? "" : "must be debug, info, warning or error";
       }},
  };
  return rows;
}

const Option* find_option(std::string_view name) {
  for (const Option& o : options())
    if (name == o.name) return &o;
  return nullptr;
}

std::string trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string_view::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return std::string(s.substr(b, e - b + 1));
}

// Reads a whole regular file of at most `limit` bytes; throws ConfigError("PREFIX: cannot
// read FILE: reason"). Bounded, so that /dev/zero or a FIFO cannot make the server read forever.
std::string read_all(const std::string& path, const std::string& prefix, std::size_t limit) {
  auto fail = [&](const std::string& why) {
    return ConfigError(prefix + "cannot read " + path + ": " + why);
  };
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec) throw fail(ec.message());
  if (std::filesystem::is_directory(status)) throw fail(std::strerror(EISDIR));
  if (!std::filesystem::is_regular_file(status)) throw fail("not a regular file");
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw fail(std::strerror(errno));
  std::string text;
  char buf[4096];
  std::size_t n;
  while (text.size() <= limit && (n = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, n);
  const int err = std::ferror(f) ? (errno ? errno : EIO) : 0;
  std::fclose(f);
  if (err) throw fail(std::strerror(err));
  if (text.size() > limit) throw fail("larger than " + std::to_string(limit) + " bytes");
  return text;
}

struct Assignment {
  const Option* option;
  std::string value;
  std::string where;  // "--NAME" or "FILE:LINE: NAME", for messages
};

std::vector<Assignment> parse_file(const std::string& path) {
  const std::string text = read_all(path, "", kMaxConfigFile);
  std::vector<Assignment> out;
  std::map<std::string, int> first_line;
  int line_no = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t nl = std::min(text.find('\n', pos), text.size());
    std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++line_no;
    // A '#' at the start or after blank space begins a comment.
    for (std::size_t i = 0; i < line.size(); ++i)
      if (line[i] == '#' && (i == 0 || line[i - 1] == ' ' || line[i - 1] == '\t')) {
        line.resize(i);
        break;
      }
    line = trim(line);
    if (line.empty()) continue;
    const std::string at = path + ":" + std::to_string(line_no) + ": ";
    const auto eq = line.find('=');
    if (eq == std::string::npos || trim(line.substr(0, eq)).empty())
      throw ConfigError(at + "expected 'key = value'");
    const std::string key = trim(line.substr(0, eq));
    const std::string value = trim(line.substr(eq + 1));
    const Option* o = find_option(key);
    if (!o) throw ConfigError(at + key + ": unknown key");
    if (auto [it, fresh] = first_line.emplace(key, line_no); !fresh)
      throw ConfigError(at + key + ": given twice (first on line " + std::to_string(it->second) +
                        ")");
    if (value.empty()) throw ConfigError(at + key + ": needs a value");
    out.push_back({o, value, at + key});
  }
  return out;
}

// The option --NAME sets, or the flag that --no-NAME clears (negated).
const Option* cli_option(const std::string& name, bool& negated) {
  negated = false;
  if (const Option* o = find_option(name)) return o;
  if (name.compare(0, 3, "no-") != 0) return nullptr;
  negated = true;
  const Option* o = find_option(name.substr(3));
  return o && o->flag ? o : nullptr;
}

// One --NAME or --NAME=VALUE argument.
struct CliArg {
  std::string name, value;
  bool has_value = false;
};

CliArg split_arg(const std::string& a) {
  if (a.size() < 3 || a.compare(0, 2, "--") != 0)
    throw ConfigError("unexpected argument '" + a + "'");
  CliArg r{a.substr(2), "", false};
  if (const auto eq = r.name.find('='); eq != std::string::npos) {
    r.value = r.name.substr(eq + 1);
    r.name.resize(eq);
    r.has_value = true;
  }
  return r;
}

// The value of `arg`: after its '=', else the next argument (taken: i moves on).
std::string value_of(const CliArg& arg, int argc, const char* const* argv, int& i) {
  if (arg.has_value) return arg.value;
  if (i + 1 >= argc) throw ConfigError("--" + arg.name + " needs a value");
  return argv[++i];
}

// The command line's assignments; --config goes to config_file instead.
std::vector<Assignment> parse_cli(int argc, const char* const* argv, std::string& config_file) {
  std::vector<Assignment> cli;
  for (int i = 1; i < argc; ++i) {
    const CliArg arg = split_arg(argv[i]);
    if (arg.name == "config") {
      if (!config_file.empty()) throw ConfigError("--config: given twice");
      config_file = value_of(arg, argc, argv, i);
      if (config_file.empty()) throw ConfigError("--config: needs a file");
      continue;
    }
    bool negated = false;
    const Option* o = cli_option(arg.name, negated);
    if (!o) throw ConfigError("unknown option --" + arg.name);
    std::string value = arg.value;
    if (o->flag) {
      if (negated && arg.has_value) throw ConfigError("--" + arg.name + " takes no value");
      if (!arg.has_value) value = negated ? "false" : "true";
    } else {
      value = value_of(arg, argc, argv, i);
    }
    cli.push_back({o, value, "--" + std::string(o->name)});
  }
  return cli;
}

// Sets every assignment in order; `where` keeps the place of each option's last one.
void apply(ServeConfig& c, const std::vector<Assignment>& assignments, const std::string& base,
           std::map<std::string, std::string>& where) {
  for (const auto& as : assignments) {
    if (std::string err = as.option->set(c, as.value, base); !err.empty())
      throw ConfigError(as.where + ": " + err);
    where[as.option->name] = as.where;
  }
}

}  // namespace

ServeConfig parse_serve_config(int argc, const char* const* argv) {
  ServeConfig c;
  const std::vector<Assignment> cli = parse_cli(argc, argv, c.config_file);

  // The file first, then the command line over it.
  const std::vector<Assignment> file =
      c.config_file.empty() ? std::vector<Assignment>{} : parse_file(c.config_file);
  const std::string base =
      c.config_file.empty() ? "" : std::filesystem::path(c.config_file).parent_path().string();
  std::map<std::string, std::string> where;
  apply(c, file, base, where);
  apply(c, cli, "", where);

  if (!c.token_file.empty()) {
    const std::string at = where["token-file"] + ": ";
    std::string t = read_all(c.token_file, at, kMaxTokenFile);
    while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ')) t.pop_back();
    if (t.size() < 16)
      throw ConfigError(at + "the token in " + c.token_file + " must be at least 16 characters");
    c.service.token = std::move(t);
  }
  if (!c.address.is_loopback() && c.service.token.empty())
    throw ConfigError(where["listen"] + ": refusing to listen on " + c.address.to_string() +
                      " without --token-file (only loopback is open)");
  return c;
}

std::vector<ServeOptionInfo> serve_options() {
  std::vector<ServeOptionInfo> out;
  const ServeConfig defaults;
  for (const Option& o : options()) out.push_back({o.name, o.flag, o.show(defaults)});
  return out;
}

}  // namespace tubeguard::app
