// Unit tests of `tubeguard serve`'s option parsing (command line and configuration file) and of
// the event log's line formats.
#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "app/serve_config.hpp"
#include "server/log.hpp"

namespace tubeguard::app {

namespace log = server::log;
namespace {

class ServeConfigTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (std::filesystem::temp_directory_path() / "tubeguard-conf-XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string write(const std::string& name, const std::string& text) {
    const std::string path = dir_ + "/" + name;
    std::ofstream(path) << text;
    return path;
  }
  static ServeConfig parse(std::vector<std::string> args) {
    args.insert(args.begin(), "serve");
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());
    return parse_serve_config(static_cast<int>(argv.size()), argv.data());
  }
  // The ConfigError message of parsing `args`, or "" if it parses.
  static std::string error_of(const std::vector<std::string>& args) {
    try {
      parse(args);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  }

  std::string dir_;
};

TEST_F(ServeConfigTest, DefaultsWithoutOptions) {
  const ServeConfig c = parse({});
  EXPECT_EQ(c.listen, "127.0.0.1:8080");
  EXPECT_EQ(c.port, 8080);
  EXPECT_EQ(c.service.max_sessions, 256);
  EXPECT_EQ(c.service.max_samples, 36'000);
  EXPECT_EQ(c.threads, 2);
  EXPECT_EQ(c.service.steppers, 0) << "0: one per core";
  EXPECT_FALSE(c.demo);
  EXPECT_EQ(c.log_format, log::Format::text);
  EXPECT_EQ(c.log_level, log::Level::info);
  EXPECT_TRUE(c.service.token.empty());
}

TEST_F(ServeConfigTest, GoodFileSetsEveryKey) {
  write("token", "0123456789abcdef0123\n");
  const std::string conf = write("tubeguard.conf",
                                 "# a comment\n"
                                 "\n"
                                 "listen = 0.0.0.0:9001\n"
                                 "  token-file=token   # relative to this file\n"
                                 "max-sessions = 7\r\n"
                                 "max-samples = 1000\n"
                                 "threads = 3\n"
                                 "steppers = 5\n"
                                 "demo = yes\n"
                                 "log-format = json\n"
                                 "log-level = warning\n");
  const ServeConfig c = parse({"--config", conf});
  EXPECT_EQ(c.listen, "0.0.0.0:9001");
  EXPECT_EQ(c.port, 9001);
  EXPECT_EQ(c.address.to_string(), "0.0.0.0");
  EXPECT_EQ(c.token_file, dir_ + "/token");
  EXPECT_EQ(c.service.token, "0123456789abcdef0123");
  EXPECT_EQ(c.service.max_sessions, 7);
  EXPECT_EQ(c.service.max_samples, 1000);
  EXPECT_EQ(c.threads, 3);
  EXPECT_EQ(c.service.steppers, 5);
  EXPECT_TRUE(c.demo);
  EXPECT_EQ(c.log_format, log::Format::json);
  EXPECT_EQ(c.log_level, log::Level::warning);
}

TEST_F(ServeConfigTest, CommandLineWinsWhateverTheOrder) {
  const std::string conf = write("c.conf",
                                 "listen = 127.0.0.1:9001\nmax-sessions = 7\ndemo = true\n"
                                 "log-format = json\n");
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"--listen", "127.0.0.1:0", "--config", conf, "--no-demo", "--log-format=text"},
           {"--config", conf, "--listen", "127.0.0.1:0", "--no-demo", "--log-format=text"},
           {"--no-demo", "--log-format", "text", "--config=" + conf, "--listen=127.0.0.1:0"}}) {
    const ServeConfig c = parse(args);
    EXPECT_EQ(c.listen, "127.0.0.1:0") << args[0];
    EXPECT_EQ(c.port, 0) << args[0];
    EXPECT_FALSE(c.demo) << args[0];
    EXPECT_EQ(c.log_format, log::Format::text) << args[0];
    EXPECT_EQ(c.service.max_sessions, 7) << "from the file, not overridden";
  }
}

TEST_F(ServeConfigTest, UnknownKeyNamesFileLineAndKey) {
  const std::string conf = write("c.conf", "listen = 127.0.0.1:1\n\nmax-sesions = 3\n");
  EXPECT_EQ(error_of({"--config", conf}), conf + ":3: max-sesions: unknown key");
}

TEST_F(ServeConfigTest, BadValuesNameFileLineAndKey) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"max-sessions = 0", "max-sessions: must be a number from 1 to 100000"},
      {"max-samples = 12k", "max-samples: must be a number from 1 to 10000000"},
      {"threads = 65", "threads: must be a number from 1 to 64"},
      {"steppers = 0", "steppers: must be a number from 1 to 64"},
      {"steppers = 65", "steppers: must be a number from 1 to 64"},
      {"listen = localhost", "listen: must be HOST:PORT, e.g. 127.0.0.1:8080"},
      {"listen = nohost:80", "listen: cannot parse address 'nohost'"},
      {"demo = maybe", "demo: must be true or false"},
      {"log-format = xml", "log-format: must be text or json"},
      {"log-level = loud", "log-level: must be debug, info, warning or error"},
      {"threads =", "threads: needs a value"},
      {"just words", "expected 'key = value'"},
      {"= 3", "expected 'key = value'"},
  };
  for (const auto& [line, message] : cases) {
    const std::string conf = write("c.conf", "# first\n" + line + "\n");
    EXPECT_EQ(error_of({"--config", conf}), conf + ":2: " + message) << line;
  }
}

TEST_F(ServeConfigTest, BadFileValueIsAnErrorEvenWhenTheCommandLineOverridesIt) {
  const std::string conf = write("c.conf", "threads = many\n");
  EXPECT_EQ(error_of({"--config", conf, "--threads", "2"}),
            conf + ":1: threads: must be a number from 1 to 64");
}

TEST_F(ServeConfigTest, KeyGivenTwiceIsAnError) {
  const std::string conf = write("c.conf", "threads = 2\nthreads = 3\n");
  EXPECT_EQ(error_of({"--config", conf}), conf + ":2: threads: given twice (first on line 1)");
}

TEST_F(ServeConfigTest, UnreadableFilesAreNamed) {
  EXPECT_EQ(error_of({"--config", dir_ + "/missing.conf"}),
            "cannot read " + dir_ + "/missing.conf: No such file or directory");
  EXPECT_EQ(error_of({"--config", dir_}), "cannot read " + dir_ + ": Is a directory");
  const std::string conf = write("c.conf", "token-file = /nonexistent/token\n");
  EXPECT_EQ(error_of({"--config", conf}),
            conf + ":1: token-file: cannot read /nonexistent/token: No such file or directory");
}

TEST_F(ServeConfigTest, TokenFilesAreBoundedRegularFiles) {
  EXPECT_EQ(error_of({"--token-file", "/dev/zero"}),
            "--token-file: cannot read /dev/zero: not a regular file");
  const std::string big = write("big", std::string(5000, 'a'));
  EXPECT_EQ(error_of({"--token-file", big}),
            "--token-file: cannot read " + big + ": larger than 4096 bytes");
}

// Whether T keeps a solve bound of its own.
template <class T>
concept HasSolveSeconds = requires(T l) {
  l.max_solve_seconds;
};
template <class T>
concept HasSolveIterations = requires(T l) {
  l.max_solve_iterations;
};

TEST_F(ServeConfigTest, LimitKeysAreReadAndChecked) {
  const ServeConfig c =
      parse({"--max-connections", "10", "--max-horizon", "30", "--max-run-work", "5000",
             "--solve-time-limit", "0.5", "--solve-iteration-limit", "50"});
  EXPECT_EQ(c.http.max_connections, 10);
  EXPECT_EQ(c.service.max_horizon, 30);
  EXPECT_EQ(c.service.max_run_work, 5000);
  EXPECT_EQ(c.service.solve_time_limit, 0.5);
  EXPECT_EQ(c.service.solve_iteration_limit, 50);
  // These are the campaigns' solve bounds too: their limits keep no second copy to set.
  static_assert(!HasSolveSeconds<server::CampaignLimits> &&
                !HasSolveIterations<server::CampaignLimits>);
  static_assert(HasSolveSeconds<campaign::Campaign>);  // where the queue puts them
  EXPECT_NE(error_of({"--max-horizon", "501"}).find("from 2 to 500"), std::string::npos);
  EXPECT_NE(error_of({"--solve-time-limit", "0"}).find("0.001 to 3600"), std::string::npos);
  EXPECT_NE(error_of({"--max-connections", "0"}).find("from 1"), std::string::npos);
}

TEST_F(ServeConfigTest, RequestTimeoutIsReadAndChecked) {
  EXPECT_EQ(parse({}).http.header_timeout_s, 10);
  EXPECT_EQ(parse({"--request-timeout", "3"}).http.header_timeout_s, 3);
  const std::string conf = write("c.conf", "request-timeout = 30\n");
  EXPECT_EQ(parse({"--config", conf}).http.header_timeout_s, 30);
  EXPECT_EQ(error_of({"--request-timeout", "0"}),
            "--request-timeout: must be a number from 1 to 3600");
}

TEST_F(ServeConfigTest, TokenRules) {
  const std::string short_token = write("short", "tooshort\n");
  EXPECT_EQ(error_of({"--token-file", short_token}),
            "--token-file: the token in " + short_token + " must be at least 16 characters");
  const std::string conf = write("c.conf", "listen = 0.0.0.0:8080\n");
  EXPECT_EQ(error_of({"--config", conf}),
            conf +
                ":1: listen: refusing to listen on 0.0.0.0 without --token-file (only loopback is "
                "open)");
  EXPECT_NE(error_of({"--listen", "[::]:8080"}).find("refusing"), std::string::npos);
  EXPECT_EQ(parse({"--listen", "[::1]:8080"}).address.to_string(), "::1");
}

TEST_F(ServeConfigTest, CommandLineErrors) {
  EXPECT_EQ(error_of({"--bogus"}), "unknown option --bogus");
  EXPECT_EQ(error_of({"--no-listen"}), "unknown option --no-listen");
  EXPECT_EQ(error_of({"--listen"}), "--listen needs a value");
  EXPECT_EQ(error_of({"--max-sessions", "many"}),
            "--max-sessions: must be a number from 1 to 100000");
  EXPECT_EQ(error_of({"stray"}), "unexpected argument 'stray'");
  EXPECT_EQ(error_of({"--config", "a", "--config", "b"}), "--config: given twice");
  EXPECT_EQ(error_of({"--no-demo=1"}), "--no-demo takes no value");
  EXPECT_EQ(error_of({"--token-file", ""}), "--token-file: needs a file");
  EXPECT_TRUE(parse({"--demo"}).demo);
  EXPECT_TRUE(parse({"--demo=true"}).demo);
  EXPECT_FALSE(parse({"--demo", "--no-demo"}).demo) << "the last one wins";
}

// ---- The option table against the documents that list it -----------------------------------

std::string read_source(const std::string& rel) {
  std::ifstream in(std::string(TUBEGUARD_SOURCE_DIR) + "/" + rel);
  return {std::istreambuf_iterator<char>(in), {}};
}

// Runs of blank space as one space, so that a list may wrap anywhere.
std::string squeezed(const std::string& s) {
  std::string out;
  for (char ch : s) {
    const bool blank = ch == ' ' || ch == '\n' || ch == '\t' || ch == '/';
    if (blank && (out.empty() || out.back() == ' ')) continue;
    out += blank ? ' ' : ch;
  }
  return out;
}

// The comma-separated names between `from` and `to` in `text`, with any "(...)" dropped.
std::vector<std::string> listed(const std::string& text, const std::string& from,
                                const std::string& to) {
  const auto a = text.find(from);
  const auto b = a == std::string::npos ? a : text.find(to, a + from.size());
  if (b == std::string::npos) return {};
  std::string list = text.substr(a + from.size(), b - a - from.size());
  for (auto open = list.find('('); open != std::string::npos; open = list.find('('))
    list.erase(open, list.find(')', open) - open + 1);
  std::vector<std::string> out;
  std::string word;
  for (char ch : list + ",") {
    if (ch == ',' || ch == ' ') {
      if (!word.empty() && word != "and") out.push_back(word);
      word.clear();
    } else {
      word += ch;
    }
  }
  return out;
}

std::vector<std::string> table_names() {
  std::vector<std::string> names;
  for (const auto& o : serve_options()) names.push_back(o.name);
  return names;
}

TEST(ServeOptionTable, TheHeaderListsEveryKeyInTheTablesOrder) {
  const std::string header = squeezed(read_source("app/serve_config.hpp"));
  EXPECT_EQ(listed(header, "the keys are the long option names (", "), '#'"), table_names());
}

TEST(ServeOptionTable, TheHelpListsEveryKeyInTheTablesOrder) {
  const std::string help = squeezed(read_source("app/help.txt"));
  EXPECT_EQ(listed(help, "long options without their dashes: ", ". A '#'"), table_names());
}

TEST(ServeOptionTable, TheHelpShowsEveryOptionWithItsDefault) {
  const std::string help = read_source("app/help.txt");
  const std::string usage = help.substr(0, help.find("\n\n", help.find("tubeguard serve [")));
  for (const auto& o : serve_options()) {
    const auto in_usage = usage.find("--" + o.name);
    EXPECT_TRUE(in_usage != std::string::npos &&
                std::string(" ]|").find(usage[in_usage + 2 + o.name.size()]) != std::string::npos)
        << o.name << " not in the usage";
    const auto at = help.find("\n  --" + o.name + " ");
    const auto at_nl = help.find("\n  --" + o.name + "\n");
    const auto begin = std::min(at, at_nl);
    ASSERT_NE(begin, std::string::npos) << o.name << " has no paragraph in the help";
    if (o.default_text.empty()) continue;
    const auto end = help.find("\n  -", begin + 1);
    const std::string paragraph = squeezed(help.substr(begin, end - begin));
    const auto d = paragraph.find("(default ");
    ASSERT_NE(d, std::string::npos) << o.name << ": " << paragraph;
    const auto v = d + 9;
    const auto stop = std::min(paragraph.find_first_of(";,)", v), paragraph.find(": ", v));
    const std::string shown = paragraph.substr(v, stop - v);
    EXPECT_EQ(shown, o.default_text) << o.name << ": " << paragraph;
  }
}

// ---- Log lines --------------------------------------------------------------------------------

const auto kTime =
    std::chrono::system_clock::time_point(std::chrono::milliseconds(1'700'000'000'123));

TEST(LogFormat, TextPutsTheSessionFirstAndQuotesOnlyWhenNeeded) {
  const nlohmann::json fields = {
      {"k", 5}, {"session", "abc"}, {"name", "two words"}, {"ok", true}, {"pace", "max"}};
  EXPECT_EQ(log::format_line(log::Format::text, log::Level::warning, "alarm raised", fields, kTime),
            "warning: alarm raised session=abc k=5 name=\"two words\" ok=true pace=max");
  EXPECT_EQ(log::format_line(log::Format::text, log::Level::info, "a\nb", {}, kTime),
            "info: a\\nb");
}

TEST(LogFormat, JsonIsOneObjectWithTsLevelMsgAndSession) {
  const nlohmann::json fields = {{"session", "abc"}, {"error", "bad \xff byte\nand a newline"}};
  const std::string line =
      log::format_line(log::Format::json, log::Level::error, "session failed", fields, kTime);
  EXPECT_EQ(line.find('\n'), std::string::npos) << line;
  EXPECT_EQ(line.rfind("{\"ts\":\"2023-11-14T22:13:20.123Z\",\"level\":\"error\",", 0), 0u) << line;
  const auto j = nlohmann::json::parse(line);
  EXPECT_EQ(j["msg"], "session failed");
  EXPECT_EQ(j["session"], "abc");
  EXPECT_EQ(j["level"], "error");
  EXPECT_TRUE(j["error"].is_string()) << "invalid UTF-8 is replaced, not thrown on";
}

TEST(LogFormat, LevelsAndFormatsParse) {
  log::Level l{};
  EXPECT_TRUE(log::parse_level("debug", l));
  EXPECT_EQ(l, log::Level::debug);
  EXPECT_FALSE(log::parse_level("warn", l));
  log::Format f{};
  EXPECT_TRUE(log::parse_format("json", f));
  EXPECT_EQ(f, log::Format::json);
  EXPECT_FALSE(log::parse_format("JSON", f));
}

}  // namespace
}  // namespace tubeguard::app
