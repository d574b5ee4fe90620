// Subcommands of the tubeguard binary. Each returns the process exit status:
// 0 success, 1 an expectation failed, 2 bad usage or a bad document.
#pragma once

#include <optional>
#include <string>

#include "report/figure.hpp"

namespace tubeguard::app {

int cli_run(int argc, char** argv);       // argv[0] is "run"
int cli_serve(int argc, char** argv);     // argv[0] is "serve"
int cli_plot(int argc, char** argv);      // argv[0] is "plot"
int cli_campaign(int argc, char** argv);  // argv[0] is "campaign"
int cli_model(int argc, char** argv);     // argv[0] is "model"
int cli_replay(int argc, char** argv);    // argv[0] is "replay"

// Takes the plot flag at argv[i] (--panels, --from, --to, --inset, --width, --height,
// --scale, --theme, --title) and its value, advancing i. Returns false when argv[i] is not a
// plot flag; throws render::RenderError (named by flag) for a bad value.
bool take_plot_flag(int argc, char** argv, int& i, report::ReportOptions& options);

// The text of a document file ('-': standard input), at most 64 MiB; nothing, with the reason
// in `error`, when it cannot be read.
std::optional<std::string> read_document(const std::string& file, std::string& error);

// Renders the figure and writes the PNG to `path`; returns an error message, empty on success.
std::string write_plot(const api::Trace& trace, const report::ReportOptions& options,
                       const std::string& path);

}  // namespace tubeguard::app
