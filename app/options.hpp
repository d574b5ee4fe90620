// The command line of every subcommand but `serve` (whose options are also configuration keys,
// serve_config.hpp) as one table of its options.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace tubeguard::app {

// The reason an argument is wrong, if it is.
using Problem = std::optional<std::string>;

struct CliOption {
  std::vector<std::string> names;  // as typed: "--out", "-o"
  // Takes a value: "NAME needs", then this, when there is none ("a value", "a file name");
  // nullptr: a flag.
  const char* needs;
  std::function<Problem(const std::string& value)> take;  // the value, "" for a flag
};

struct CliLine {
  std::vector<CliOption> options;
  // Every argument that is no option of the table, before anything else is said of it: true
  // when it took argv[i] (advancing i past a value of its own); may throw.
  std::function<bool(int argc, char** argv, int& i)> other;
  // An argument not starting with '-' ("-" alone included).
  std::function<Problem(const std::string& word)> word;
};

// argv[1..] through `line`: "unknown option X" for a '-' argument nothing took.
Problem parse_cli_line(int argc, char** argv, const CliLine& line);

}  // namespace tubeguard::app
