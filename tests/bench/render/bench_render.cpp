// Speed of the report figure: the paper's three panels (levels, residual, cusum: the defaults of
// report::report_figure) from a samples CSV, to PNG through one render::Renderer. The CSV is
// parsed once and the renderer created once, neither timed; each repeat then builds the figure
// from the trace and renders and encodes it, as `tubeguard plot` does after reading its input.
// The first image is reported on its own as "cold" (glyph atlas, framebuffers, driver warm-up).
//
//   bench_render SAMPLES.csv [--repeat N] [--out FIG.png] [--title TEXT] [--width PX]
//                [--height PX] [--drop WHAT,...]
//
// --drop removes parts of the built figure before it is rendered, to see what they cost (a
// diagnostic; the figure is then no longer the report's): ticks (the repeated-alarm markers),
// markers (all markers), spans, series, hlines, legends, text (title and axis labels).
// "cpu" columns are the process's CPU time (all threads: llvmpipe rasterizes on several),
// less sensitive than wall time to other load on shared cores.
// The last line, starting "summary", is one key=value list for scripts (tests/bench/render/run.sh).
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "api/result.hpp"
#include "api/trace.hpp"
#include "campaign/clock.hpp"
#include "render/render.hpp"
#include "report/figure.hpp"

using namespace tubeguard;

namespace {

using api::percentile;
using campaign::now_ms;

double cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

int usage(const char* argv0) {
  std::fprintf(stderr,
               "usage: %s SAMPLES.csv [--repeat N] [--out FIG.png] [--title TEXT] [--width PX] "
               "[--height PX]\n"
               "         [--drop ticks,markers,spans,series,hlines,legends,text]\n",
               argv0);
  return 2;
}

struct Measure {
  double build = 0, total = 0, cpu = 0;
  render::RenderTimings t;
  std::size_t bytes = 0;
};

// One image end to end from the parsed trace: figure, layout, draw, readback, encode.
bool has(const std::string& list, const char* what) {
  const std::string w = std::string(",") + what + ",";
  return ("," + list + ",").find(w) != std::string::npos;
}

void drop(render::Figure& f, const std::string& what) {
  if (has(what, "markers")) f.markers.clear();
  if (has(what, "ticks"))
    std::erase_if(f.markers,
                  [](const render::Marker& m) { return m.kind == render::Marker::Kind::tick; });
  if (has(what, "spans")) f.spans.clear();
  if (has(what, "text")) f.title.clear(), f.xlabel.clear();
  for (render::Panel& p : f.panels) {
    if (has(what, "series")) p.series.clear();
    if (has(what, "hlines")) p.hlines.clear();
    if (has(what, "legends")) p.legend = false;
    if (has(what, "text")) p.ylabel.clear();
  }
}

Measure once(render::Renderer& renderer, const api::Trace& trace,
             const report::ReportOptions& options, const std::string& dropped, std::string& png) {
  Measure m;
  const double c0 = cpu_ms();
  const double t0 = now_ms();
  render::Figure figure = report::report_figure(trace, options);
  if (!dropped.empty()) drop(figure, dropped);
  const double t1 = now_ms();
  png = renderer.png(figure, &m.t);
  const double t2 = now_ms();
  m.cpu = cpu_ms() - c0;
  m.build = t1 - t0;
  m.total = t2 - t0;
  m.bytes = png.size();
  return m;
}

void row(const char* name, const std::vector<double>& v) {
  std::printf("%-14s median %8.2f  p90 %8.2f  min %8.2f\n", name, percentile(v, 0.5),
              percentile(v, 0.9), *std::min_element(v.begin(), v.end()));
}

}  // namespace

int main(int argc, char** argv) {
  const char* input = nullptr;
  const char* out_path = nullptr;
  long repeat = 20;
  std::string dropped;
  report::ReportOptions options;
  options.title = "paper Fig. 4: tube MPC, sensor attack, noise";
  for (int i = 1; i < argc; ++i) {
    const bool has_value = i + 1 < argc;
    if (!std::strcmp(argv[i], "--repeat") && has_value) {
      repeat = std::atol(argv[++i]);
    } else if (!std::strcmp(argv[i], "--out") && has_value) {
      out_path = argv[++i];
    } else if (!std::strcmp(argv[i], "--title") && has_value) {
      options.title = argv[++i];
    } else if (!std::strcmp(argv[i], "--width") && has_value) {
      options.width = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--height") && has_value) {
      options.height = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--drop") && has_value) {
      dropped = argv[++i];
    } else if (argv[i][0] == '-' || input) {
      return usage(argv[0]);
    } else {
      input = argv[i];
    }
  }
  if (!input || repeat < 1) return usage(argv[0]);

  std::ifstream in(input, std::ios::binary);
  if (!in) {
    std::perror(input);
    return 1;
  }
  const double r0 = now_ms();
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  api::Trace trace;
  try {
    trace = api::parse_samples_csv(text);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", input, e.what());
    return 1;
  }
  const double parse_ms = now_ms() - r0;

  try {
    const double c0 = now_ms();
    render::Renderer renderer;
    const double context_ms = now_ms() - c0;

    std::string png;
    const Measure cold = once(renderer, trace, options, dropped, png);
    std::vector<double> total, cpu, build, layout, draw, readback, encode, other;
    for (long k = 0; k < repeat; ++k) {
      const Measure m = once(renderer, trace, options, dropped, png);
      total.push_back(m.total);
      cpu.push_back(m.cpu);
      build.push_back(m.build);
      layout.push_back(m.t.layout_ms);
      draw.push_back(m.t.draw_ms);
      readback.push_back(m.t.readback_ms);
      encode.push_back(m.t.encode_ms);
      // validate(), copying the text chunks, ...: whatever the four stages do not cover.
      other.push_back(m.total - m.build - m.t.layout_ms - m.t.draw_ms - m.t.readback_ms -
                      m.t.encode_ms);
    }

    std::printf("input           %s: %zu samples, %zu bytes (read+parse %.1f ms, not timed)\n",
                input, trace.size(), text.size(), parse_ms);
    std::printf("figure          %dx%d, panels levels,residual,cusum, title \"%s\"%s%s\n",
                options.width, options.height, options.title.c_str(),
                dropped.empty() ? "" : ", dropped: ", dropped.c_str());
    {
      const render::Figure f = report::report_figure(trace, options);
      std::size_t points = 0, ticks = 0;
      for (const render::Panel& p : f.panels)
        for (const render::Series& s : p.series) points += s.x.size();
      for (const render::Marker& m : f.markers) ticks += m.kind == render::Marker::Kind::tick;
      std::printf("content         %zu series points, %zu spans, %zu markers (%zu ticks)\n", points,
                  f.spans.size(), f.markers.size(), ticks);
    }
    std::printf("renderer        created in %.1f ms (not timed)\n", context_ms);
    std::printf(
        "cold image      total %.2f ms (build %.2f, layout %.2f, draw %.2f, readback "
        "%.2f, encode %.2f)\n",
        cold.total, cold.build, cold.t.layout_ms, cold.t.draw_ms, cold.t.readback_ms,
        cold.t.encode_ms);
    std::printf("warm images     %ld repeats, ms per image:\n", repeat);
    row("  total", total);
    row("  total cpu", cpu);
    row("  build", build);
    row("  layout", layout);
    row("  draw", draw);
    row("  readback", readback);
    row("  encode", encode);
    row("  other", other);
    std::printf("png             %zu bytes\n", png.size());
    std::printf(
        "summary samples=%zu repeat=%ld total_median_ms=%.3f total_p90_ms=%.3f total_min_ms=%.3f "
        "cpu_median_ms=%.3f "
        "build_ms=%.3f layout_ms=%.3f draw_ms=%.3f readback_ms=%.3f encode_ms=%.3f "
        "cold_ms=%.3f png_bytes=%zu\n",
        trace.size(), repeat, percentile(total, 0.5), percentile(total, 0.9),
        *std::min_element(total.begin(), total.end()), percentile(cpu, 0.5), percentile(build, 0.5),
        percentile(layout, 0.5), percentile(draw, 0.5), percentile(readback, 0.5),
        percentile(encode, 0.5), cold.total, png.size());

    if (out_path) {
      std::ofstream out(out_path, std::ios::binary | std::ios::trunc);
      out.write(png.data(), static_cast<std::streamsize>(png.size()));
      out.close();
      if (!out) {
        std::fprintf(stderr, "cannot write %s\n", out_path);
        return 1;
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_render: %s\n", e.what());
    return 1;
  }
  return 0;
}
