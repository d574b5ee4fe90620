// `tubeguard run FILE`: one scenario to completion, the result JSON on stdout.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <iterator>
#include <optional>
#include <sstream>
#include <string>

#include "api/csv.hpp"
#include "api/run.hpp"
#include "api/scenario.hpp"
#include "app/cli.hpp"
#include "render/figure.hpp"
#include "report/figure.hpp"

namespace tubeguard::app {

using report::ReportOptions;
namespace {

constexpr std::size_t kMaxDocument = 64u << 20;

int usage(const char* message) {
  std::fprintf(stderr,
               "tubeguard run: %s\n"
               "usage: tubeguard run FILE [--samples OUT.csv] [--result OUT.json] [--png FIG.png]\n"
               "         [--quiet] [plot options of tubeguard plot]\n",
               message);
  return 2;
}

std::optional<std::string> read_document(const std::string& file, std::string& error) {
  std::string text;
  if (file == "-") {
    text.assign(std::istreambuf_iterator<char>(std::cin), std::istreambuf_iterator<char>());
  } else {
    std::ifstream in(file, std::ios::binary);
    if (!in) {
      error = "cannot open " + file;
      return std::nullopt;
    }
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  if (text.size() > kMaxDocument) {
    error = file + ": document larger than 64 MiB";
    return std::nullopt;
  }
  return text;
}

double now_ms() {
  return std::chrono::duration<double, std::milli>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// A progress bar on stderr, for runs long enough to wait for, when a person is watching.
class Progress {
 public:
  explicit Progress(bool enabled) : enabled_(enabled), start_(now_ms()) {}
  void update(long done, long total) {
    if (!enabled_) return;
    const double t = now_ms();
    if (t - start_ < 1000.0 || (t - last_ < 100.0 && done != total)) return;
    last_ = t;
    constexpr int kWidth = 40;
    const int filled = static_cast<int>(kWidth * done / total);
    const double rate = done / ((t - start_) / 1000.0);
    std::fprintf(stderr, "\r[%.*s%*s] %ld/%ld steps, %.0f steps/s", filled,
                 "########################################", kWidth - filled, "", done, total,
                 rate);
    if (done == total) std::fputc('\n', stderr);
    shown_ = true;
  }
  ~Progress() {
    if (shown_) std::fflush(stderr);
  }

 private:
  bool enabled_;
  double start_, last_ = 0.0;
  bool shown_ = false;
};

// The plot flags over what the scenario implies: a --title replaces its name.
ReportOptions with_scenario(ReportOptions plot, const api::Scenario& scenario) {
  const ReportOptions implied = report::options_for(scenario);
  if (plot.title.empty()) plot.title = implied.title;
  plot.u_bounds = implied.u_bounds;
  plot.brim = implied.brim;
  return plot;
}

}  // namespace

int cli_run(int argc, char** argv) {
  std::string file, samples_path, result_path, png_path;
  bool quiet = false, plot_flags = false;
  ReportOptions plot;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    try {
      if (take_plot_flag(argc, argv, i, plot)) {
        plot_flags = true;
        continue;
      }
    } catch (const render::RenderError& e) {
      return usage(e.what());
    }
    if (a == "--samples" || a == "--result" || a == "--png") {
      if (i + 1 >= argc) return usage((a + " needs a file name").c_str());
      (a == "--samples" ? samples_path : a == "--result" ? result_path : png_path) = argv[++i];
    } else if (a == "--quiet" || a == "-q") {
      quiet = true;
    } else if (a.size() > 1 && a[0] == '-') {
      return usage(("unknown option " + a).c_str());
    } else if (file.empty()) {
      file = a;
    } else {
      return usage("only one scenario file may be given");
    }
  }
  if (file.empty()) return usage("no scenario file given");
  if (plot_flags && png_path.empty()) return usage("plot options need --png FIG.png");

  std::string error;
  const auto text = read_document(file, error);
  if (!text) {
    std::fprintf(stderr, "tubeguard: %s\n", error.c_str());
    return 2;
  }
  api::Scenario scenario;
  try {
    scenario = api::parse_scenario_text(*text);
  } catch (const api::ScenarioError& e) {
    std::fprintf(stderr, "tubeguard: %s: %s\n", file.c_str(), e.what());
    return 2;
  }
  for (const auto& w : scenario.warnings)
    std::fprintf(stderr, "tubeguard: warning: %s\n", w.c_str());

  std::ofstream samples;
  std::string row;
  if (!samples_path.empty()) {
    samples.open(samples_path, std::ios::binary | std::ios::trunc);
    if (!samples) {
      std::fprintf(stderr, "tubeguard: cannot write %s\n", samples_path.c_str());
      return 2;
    }
  }

  Progress progress(!quiet && isatty(STDERR_FILENO));
  api::RunHooks hooks;
  hooks.clock = now_ms;
  hooks.progress = [&](long done, long total) { progress.update(done, total); };
  bool header = false;
  api::Trace trace;
  if (samples.is_open() || !png_path.empty()) {
    hooks.sample = [&](const engine::Sample& s) {
      if (!png_path.empty()) trace.add(s);
      if (!samples.is_open()) return;
      if (!header) {
        samples << api::csv_header(static_cast<int>(s.x.size()), static_cast<int>(s.u.size()));
        header = true;
      }
      row.clear();
      api::csv_row(s, row);
      samples << row;
    };
  }
  const nlohmann::json result = api::run_scenario(scenario, hooks);
  const std::string out = result.dump(2) + "\n";
  std::fwrite(out.data(), 1, out.size(), stdout);
  std::fflush(stdout);

  if (samples.is_open()) {
    samples.close();
    if (!samples) {
      std::fprintf(stderr, "tubeguard: writing %s failed\n", samples_path.c_str());
      return 2;
    }
  }
  if (!result_path.empty()) {
    std::ofstream r(result_path, std::ios::binary | std::ios::trunc);
    r << out;
    if (!r) {
      std::fprintf(stderr, "tubeguard: cannot write %s\n", result_path.c_str());
      return 2;
    }
  }
  if (!png_path.empty()) {
    if (const std::string error = write_plot(trace, with_scenario(plot, scenario), png_path);
        !error.empty()) {
      std::fprintf(stderr, "tubeguard: %s\n", error.c_str());
      return 2;
    }
  }
  return result["ok"].get<bool>() ? 0 : 1;
}

}  // namespace tubeguard::app
