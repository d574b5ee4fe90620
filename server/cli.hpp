// Subcommands of the tubeguard binary. Each returns the process exit status:
// 0 success, 1 an expectation failed, 2 bad usage or a bad document.
#pragma once

namespace tubeguard::server {

int cli_run(int argc, char** argv);    // argv[0] is "run"
int cli_serve(int argc, char** argv);  // argv[0] is "serve"

}  // namespace tubeguard::server
