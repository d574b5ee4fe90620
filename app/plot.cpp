// `tubeguard plot SAMPLES.csv -o FIG.png`: the report figure of a run from its samples.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>

#include "app/cli.hpp"
#include "app/options.hpp"
#include "render/render.hpp"

namespace tubeguard::app {

using report::report_figure;
using report::report_panels;
using report::ReportOptions;
using report::set_report_option;
namespace {

constexpr std::size_t kMaxCsv = 1u << 30;
// The plot options, as ReportOptions keys and (with "--") as flags.
constexpr const char* kPlotFlags[] = {"panels", "from",  "to",    "inset", "width",
                                      "height", "scale", "theme", "title"};

int usage(const std::string& message) {
  std::string panels;
  for (const std::string& p : report_panels()) panels += (panels.empty() ? "" : ",") + p;
  std::fprintf(stderr,
               "tubeguard plot: %s\n"
               "usage: tubeguard plot SAMPLES.csv -o FIG.png [--panels %s]\n"
               "         [--from T] [--to T] [--inset T0:T1] [--width PX] [--height PX] "
               "[--scale S]\n"
               "         [--theme light|dark] [--title TEXT]\n",
               message.c_str(), panels.c_str());
  return 2;
}

}  // namespace

bool take_plot_flag(int argc, char** argv, int& i, ReportOptions& options) {
  const std::string a = argv[i];
  bool known = false;
  for (const char* f : kPlotFlags) known = known || a == std::string("--") + f;
  if (!known) return false;
  if (i + 1 >= argc) throw render::RenderError(a, "needs a value");
  const std::string value = argv[++i];
  if (a == "--title") {
    options.title = value;
  } else {
    try {
      set_report_option(options, a.substr(2), value);
    } catch (const render::RenderError& e) {
      // Name the flag as the user typed it.
      throw render::RenderError("--" + e.field(), e.message());
    }
  }
  return true;
}

namespace {

// The figure drawn by `renderer` (made here when null) and written to `path`; an error message,
// or empty.
std::string write_plot_with(const api::Trace& trace, const ReportOptions& options,
                            const std::string& path, render::Renderer* renderer) {
  std::string png;
  try {
    const render::Figure figure = report_figure(trace, options);
    std::unique_ptr<render::Renderer> own;
    if (!renderer) renderer = (own = std::make_unique<render::Renderer>()).get();
    png = renderer->png(figure);
  } catch (const render::RenderError& e) {
    // Name the option as the command line spells it.
    for (const char* f : kPlotFlags)
      if (e.field() == f) return std::string("--") + e.what();
    return e.what();
  } catch (const std::exception& e) {
    return std::string("cannot render: ") + e.what();
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(png.data(), static_cast<std::streamsize>(png.size()));
  out.close();
  if (!out) return "cannot write " + path;
  return {};
}

// The samples file's text into `text`; false (the message printed) when it cannot be read.
bool read_samples(const std::string& input, std::string& text) {
  std::error_code size_error;
  if (std::filesystem::is_regular_file(input)) {
    const std::uintmax_t size = std::filesystem::file_size(input, size_error);
    if (size > kMaxCsv) {  // also when the size cannot be read (-1)
      std::fprintf(stderr, "tubeguard: %s: larger than 1 GiB\n", input.c_str());
      return false;
    }
    text.reserve(static_cast<std::size_t>(size));  // no copies as it grows
  }
  std::ifstream in(input, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "tubeguard: cannot open %s\n", input.c_str());
    return false;
  }
  // In 64 KiB blocks: read a character at a time, the file cost half as much as parsing it.
  std::string chunk(std::size_t{1} << 16, '\0');
  while (in.read(chunk.data(), static_cast<std::streamsize>(chunk.size())) || in.gcount() > 0) {
    text.append(chunk.data(), static_cast<std::size_t>(in.gcount()));
    if (text.size() > kMaxCsv) break;
  }
  if (text.size() > kMaxCsv) {
    std::fprintf(stderr, "tubeguard: %s: larger than 1 GiB\n", input.c_str());
    return false;
  }
  return true;
}

}  // namespace

std::string write_plot(const api::Trace& trace, const ReportOptions& options,
                       const std::string& path) {
  return write_plot_with(trace, options, path, nullptr);
}

int cli_plot(int argc, char** argv) {
  std::string input, output;
  ReportOptions options;
  const CliLine line{
      {{{"-o", "--output"},
        "a file name",
        [&output](const std::string& v) -> Problem {
          output = v;
          return std::nullopt;
        }}},
      [&options](int n, char** args, int& i) { return take_plot_flag(n, args, i, options); },
      [&input](const std::string& word) -> Problem {
        if (!input.empty()) return "only one samples file may be given";
        input = word;
        return std::nullopt;
      }};
  try {
    if (Problem p = parse_cli_line(argc, argv, line)) return usage(*p);
  } catch (const render::RenderError& e) {
    return usage(e.what());
  }
  if (input.empty()) return usage("no samples file given");
  if (output.empty()) return usage("no output file given (-o FIG.png)");

  // The renderer (its OpenGL context and compiled shaders) is made on a second thread while
  // this one reads the samples: on two cores the two take about as long as either.
  // Should that fail, write_plot_with makes one again, to report it as it always does.
  std::unique_ptr<render::Renderer> renderer;
  std::thread maker([&renderer] {
    try {
      renderer = std::make_unique<render::Renderer>();
    } catch (const std::exception&) {
    }
  });
  struct Join {
    std::thread& t;
    ~Join() {
      if (t.joinable()) t.join();
    }
  } join{maker};
  std::string text;
  if (!read_samples(input, text)) return 2;
  api::Trace trace;
  try {
    trace = api::parse_samples_csv(text);
  } catch (const api::CsvError& e) {
    std::fprintf(stderr, "tubeguard: %s: %s\n", input.c_str(), e.what());
    return 2;
  }
  maker.join();
  if (const std::string error = write_plot_with(trace, options, output, renderer.get());
      !error.empty()) {
    std::fprintf(stderr, "tubeguard: %s\n", error.c_str());
    return 2;
  }
  return 0;
}

}  // namespace tubeguard::app
