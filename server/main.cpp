// The single tubeguard binary.
#include <cstdio>
#include <cstring>
#include <string_view>

#include "server/cli.hpp"
#include "server/process_tuning.hpp"
#include "server/version.hpp"

namespace {

constexpr const char* kHelp =
    "tubeguard " TUBEGUARD_VERSION
    " - physics-based detection of false-data-injection attacks\n"
    "by a co-designed tube MPC and CUSUM detector.\n"
    "\n"
    "Usage:\n"
    "  tubeguard run FILE [--samples OUT.csv] [--result OUT.json] [--quiet]\n"
    "      Run the scenario FILE (JSON; '-' reads standard input) to completion and print\n"
    "      its result JSON on standard output. --samples writes the per-step samples as\n"
    "      CSV, --result also writes the result to a file, --quiet hides the progress bar.\n"
    "      Exit status: 0 all expectations met, 1 an expectation failed, 2 bad document.\n"
    "  tubeguard serve [--listen HOST:PORT] [--max-sessions N] [--max-samples N]\n"
    "                  [--token-file F] [--demo]\n"
    "      Serve the JSON API (see GET /v1/openapi.yaml) on HOST:PORT (default\n"
    "      127.0.0.1:8080). --demo starts the paper's sensor-attack session in real time;\n"
    "      --token-file requires 'Authorization: Bearer TOKEN' on every request but\n"
    "      /v1/health, and is needed to listen beyond loopback. --max-samples bounds the\n"
    "      samples kept per session (default 36000: an hour at 10 Hz; older ones are\n"
    "      dropped and counted).\n"
    "  tubeguard --version\n"
    "  tubeguard --help\n";

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs(kHelp, stderr);
    return 2;
  }
  const std::string_view cmd = argv[1];
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    std::fputs(kHelp, stdout);
    return 0;
  }
  if (cmd == "--version") {
    std::puts("tubeguard " TUBEGUARD_VERSION);
    return 0;
  }
  tubeguard::server::tune_process();
  if (cmd == "run") return tubeguard::server::cli_run(argc - 1, argv + 1);
  if (cmd == "serve") return tubeguard::server::cli_serve(argc - 1, argv + 1);
  if (cmd == "plot") return tubeguard::server::cli_plot(argc - 1, argv + 1);
  std::fprintf(stderr, "tubeguard: unknown command '%s' (see tubeguard --help)\n", argv[1]);
  return 2;
}
