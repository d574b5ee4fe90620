#include "app/options.hpp"

namespace tubeguard::app {

// NOLINTNEXTLINE(readability-function-cognitive-complexity)
Problem parse_cli_line(int argc, char** argv, const CliLine& line) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const CliOption* option = nullptr;
    for (const CliOption& o : line.options)
      for (const std::string& name : o.names)
        if (a == name) option = &o;
    if (option) {
      if (!option->needs) {
        if (Problem p = option->take("")) return p;
        continue;
      }
      if (i + 1 >= argc) return a + " needs " + option->needs;
      if (Problem p = option->take(argv[++i])) return p;
      continue;
    }
    if (line.other && line.other(argc, argv, i)) continue;
    if (a.size() > 1 && a[0] == '-') return "unknown option " + a;
    if (Problem p = line.word(a)) return p;
  }
  return std::nullopt;
}

}  // namespace tubeguard::app
