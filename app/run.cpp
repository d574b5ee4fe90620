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

int usage(const char* message) {
  std::fprintf(stderr,
               "tubeguard run: %s\n"
               "usage: tubeguard run FILE [--samples OUT.csv] [--result OUT.json] [--png FIG.png]\n"
               "         [--quiet] [plot options of tubeguard plot]\n",
               message);
  return 2;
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

struct RunArgs {
  std::string file, samples_path, result_path, png_path;
  bool quiet = false, plot_flags = false;
  ReportOptions plot;
};

// One argument that is no plot flag: the reason it is wrong, if it is.
std::optional<std::string> take_arg(int argc, char** argv, int& i, RunArgs& r) {
  const std::string a = argv[i];
  if (a == "--samples" || a == "--result" || a == "--png") {
    if (i + 1 >= argc) return a + " needs a file name";
    (a == "--samples" ? r.samples_path : a == "--result" ? r.result_path : r.png_path) = argv[++i];
  } else if (a == "--quiet" || a == "-q") {
    r.quiet = true;
  } else if (a.size() > 1 && a[0] == '-') {
    return "unknown option " + a;
  } else if (r.file.empty()) {
    r.file = a;
  } else {
    return "only one scenario file may be given";
  }
  return std::nullopt;
}

// The reason the command line is wrong, if it is.
std::optional<std::string> parse_args(int argc, char** argv, RunArgs& r) {
  for (int i = 1; i < argc; ++i) {
    try {
      if (take_plot_flag(argc, argv, i, r.plot)) {
        r.plot_flags = true;
        continue;
      }
    } catch (const render::RenderError& e) {
      return e.what();
    }
    if (auto error = take_arg(argc, argv, i, r)) return error;
  }
  if (r.file.empty()) return "no scenario file given";
  if (r.plot_flags && r.png_path.empty()) return "plot options need --png FIG.png";
  return std::nullopt;
}

// The scenario in `file`, or nothing once the reason is on stderr.
std::optional<api::Scenario> load_scenario(const std::string& file) {
  std::string error;
  const auto text = read_document(file, error);
  if (!text) {
    std::fprintf(stderr, "tubeguard: %s\n", error.c_str());
    return std::nullopt;
  }
  std::optional<api::Scenario> scenario;
  try {
    scenario = api::parse_scenario_text(*text);
  } catch (const api::ScenarioError& e) {
    std::fprintf(stderr, "tubeguard: %s: %s\n", file.c_str(), e.what());
    return std::nullopt;
  }
  for (const auto& w : scenario->warnings)
    std::fprintf(stderr, "tubeguard: warning: %s\n", w.c_str());
  return scenario;
}

// Where the samples go during the run: the CSV file, and the trace the figure is drawn from.
class SampleSink {
 public:
  SampleSink(bool keep_trace, std::vector<std::string> detectors)
      : keep_trace_(keep_trace), detectors_(std::move(detectors)) {
    trace_.detector_names = detectors_;
  }
  bool open(const std::string& path) {
    csv_.open(path, std::ios::binary | std::ios::trunc);
    return static_cast<bool>(csv_);
  }
  bool wanted() const { return csv_.is_open() || keep_trace_; }
  void add(const engine::Sample& s) {
    if (keep_trace_) trace_.add(s);
    if (!csv_.is_open()) return;
    if (!header_) {
      csv_ << api::csv_header({static_cast<int>(s.x.size()), static_cast<int>(s.y.size()),
                               static_cast<int>(s.u.size())},
                              detectors_);
      header_ = true;
    }
    row_.clear();
    api::csv_row(s, row_);
    csv_ << row_;
  }
  // False if the CSV file was not written in full.
  bool close() {
    if (!csv_.is_open()) return true;
    csv_.close();
    return static_cast<bool>(csv_);
  }
  const api::Trace& trace() const { return trace_; }

 private:
  bool keep_trace_;
  std::vector<std::string> detectors_;
  std::ofstream csv_;
  std::string row_;
  bool header_ = false;
  api::Trace trace_;
};

// The files written after the run: false once a failure is on stderr.
bool write_files(const RunArgs& args, SampleSink& sink, const std::string& result,
                 const api::Scenario& scenario) {
  if (!sink.close()) {
    std::fprintf(stderr, "tubeguard: writing %s failed\n", args.samples_path.c_str());
    return false;
  }
  if (!args.result_path.empty()) {
    std::ofstream r(args.result_path, std::ios::binary | std::ios::trunc);
    r << result;
    if (!r) {
      std::fprintf(stderr, "tubeguard: cannot write %s\n", args.result_path.c_str());
      return false;
    }
  }
  if (!args.png_path.empty()) {
    const std::string error =
        write_plot(sink.trace(), with_scenario(args.plot, scenario), args.png_path);
    if (!error.empty()) {
      std::fprintf(stderr, "tubeguard: %s\n", error.c_str());
      return false;
    }
  }
  return true;
}

}  // namespace

std::optional<std::string> read_document(const std::string& file, std::string& error) {
  constexpr std::size_t kMaxDocument = 64u << 20;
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

int cli_run(int argc, char** argv) {
  RunArgs args;
  if (const auto message = parse_args(argc, argv, args)) return usage(message->c_str());
  const std::optional<api::Scenario> scenario = load_scenario(args.file);
  if (!scenario) return 2;
  SampleSink sink(!args.png_path.empty(), api::detector_names(scenario->run));
  if (!args.samples_path.empty() && !sink.open(args.samples_path)) {
    std::fprintf(stderr, "tubeguard: cannot write %s\n", args.samples_path.c_str());
    return 2;
  }

  Progress progress(!args.quiet && isatty(STDERR_FILENO));
  api::RunHooks hooks;
  hooks.clock = now_ms;
  hooks.progress = [&](long done, long total) { progress.update(done, total); };
  if (sink.wanted()) hooks.sample = [&](const engine::Sample& s) { sink.add(s); };
  const api::RunResult result = api::run_scenario(*scenario, hooks);
  const std::string out = result.document.dump(2) + "\n";
  std::fwrite(out.data(), 1, out.size(), stdout);
  std::fflush(stdout);
  if (!write_files(args, sink, out, *scenario)) return 2;
  return result.outcome.ok ? 0 : 1;
}

}  // namespace tubeguard::app
