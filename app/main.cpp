// The single tubeguard binary.
#include <cstdio>
#include <cstring>
#include <string_view>

#include "api/version.hpp"
#include "app/cli.hpp"
#include "app/help.hpp"
#include "app/process_tuning.hpp"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs(tubeguard::app::help_text(), stderr);
    return 2;
  }
  const std::string_view cmd = argv[1];
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    std::fputs(tubeguard::app::help_text(), stdout);
    return 0;
  }
  if (cmd == "--version") {
    std::puts("tubeguard " TUBEGUARD_VERSION);
    return 0;
  }
  tubeguard::app::tune_process();
  if (cmd == "run") return tubeguard::app::cli_run(argc - 1, argv + 1);
  if (cmd == "serve") return tubeguard::app::cli_serve(argc - 1, argv + 1);
  if (cmd == "plot") return tubeguard::app::cli_plot(argc - 1, argv + 1);
  if (cmd == "campaign") return tubeguard::app::cli_campaign(argc - 1, argv + 1);
  if (cmd == "model") return tubeguard::app::cli_model(argc - 1, argv + 1);
  if (cmd == "replay") return tubeguard::app::cli_replay(argc - 1, argv + 1);
  std::fprintf(stderr, "tubeguard: unknown command '%s' (see tubeguard --help)\n", argv[1]);
  return 2;
}
