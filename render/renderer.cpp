// Figure -> triangles with their edge coverage (CPU, plot.cpp and canvas.cpp) -> OSMesa
// core-profile context (gl_context.cpp) -> RGB pixels.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "render/canvas.hpp"
#include "render/gl_context.hpp"
#include "render/plot.hpp"
#include "render/render.hpp"
#include "render/text.hpp"

namespace tubeguard::render {
namespace {

// campaign::now_ms, which render may not include (render includes only render/).
double now_ms() {
  return std::chrono::duration<double, std::milli>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

bool finite_range(double lo, double hi) {
  return std::isfinite(lo) && std::isfinite(hi) && lo < hi;
}

void validate_size(const Figure& f) {
  auto side = [](const char* field, int v) {
    if (v < kMinSide || v > kMaxSide)
      throw RenderError(field, "must be from " + std::to_string(kMinSide) + " to " +
                                   std::to_string(kMaxSide) + " pixels, got " + std::to_string(v));
  };
  side("width", f.width);
  side("height", f.height);
  if (long(f.width) * f.height > kMaxPixels)
    throw RenderError("width",
                      "width x height must be at most " + std::to_string(kMaxPixels) + " pixels");
  if (!(f.scale >= kMinScale && f.scale <= kMaxScale))
    throw RenderError("scale", "must be from 0.5 to 4");
}

// On a log axis every finite value must be positive; NaN still breaks a line.
void positive(const std::vector<double>& v, const std::string& field) {
  for (double x : v)
    if (std::isfinite(x) && !(x > 0)) {
      char got[32];
      std::snprintf(got, sizeof got, "%g", x);
      throw RenderError(field, std::string("a log axis needs positive values, got ") + got);
    }
}

void validate_series(const Series& s, const std::string& field, bool xlog, bool ylog) {
  if (s.x.size() != s.y.size()) throw RenderError(field, "x and y differ in length");
  if (!s.y_lo.empty() || !s.y_hi.empty())
    if (s.y_lo.size() != s.x.size() || s.y_hi.size() != s.x.size())
      throw RenderError(field + ".y_lo", "error bars need y_lo and y_hi as long as x");
  if (s.marker != Shape::none && !(s.marker_size > 0 && s.marker_size <= 64))
    throw RenderError(field + ".marker_size", "must be above 0 and at most 64 points");
  if (xlog) positive(s.x, field + ".x");
  if (ylog) {
    positive(s.y, field + ".y");
    positive(s.y_lo, field + ".y_lo");
    positive(s.y_hi, field + ".y_hi");
  }
}

void validate_panel(const Panel& p, const std::string& field, bool xlog) {
  if (p.ylim && !finite_range(p.ylim->first, p.ylim->second))
    throw RenderError(field + ".ylim", "must be finite, lo < hi");
  if (p.ylog && p.ylim && !(p.ylim->first > 0))
    throw RenderError(field + ".ylim", "a log axis needs positive limits");
  // Series are named as a whole, as they always were, when x and y differ in length.
  for (const Series& s : p.series)
    if (s.x.size() != s.y.size()) throw RenderError(field + ".series", "x and y differ in length");
  for (std::size_t j = 0; j < p.series.size(); ++j)
    validate_series(p.series[j], field + ".series[" + std::to_string(j) + "]", xlog, p.ylog);
  if (p.ylog)
    for (std::size_t k = 0; k < p.hlines.size(); ++k)
      if (std::isfinite(p.hlines[k].y) && !(p.hlines[k].y > 0))
        throw RenderError(field + ".hlines[" + std::to_string(k) + "]",
                          "a log axis needs positive reference lines");
}

void validate_panels(const Figure& f) {
  if (f.panels.empty()) throw RenderError("panels", "at least one panel is needed");
  if (f.panels.size() > 12) throw RenderError("panels", "at most 12 panels");
  if (f.height / f.scale < 60.0 * f.panels.size())
    throw RenderError("height", "too small for " + std::to_string(f.panels.size()) + " panels");
  if (f.xlim && !finite_range(f.xlim->first, f.xlim->second))
    throw RenderError("from", "the time window must be finite with from < to");
  if (f.xlog && f.xlim && !(f.xlim->first > 0))
    throw RenderError("from", "a log x axis needs positive limits");
  for (std::size_t i = 0; i < f.panels.size(); ++i)
    validate_panel(f.panels[i], "panels[" + std::to_string(i) + "]", f.xlog);
}

void validate_inset(const Inset& in, const Figure& f) {
  const int n_panels = static_cast<int>(f.panels.size());
  if (!finite_range(in.x0, in.x1))
    throw RenderError("inset", "the window must be finite with t0 < t1");
  if (in.host < 0 || in.host >= n_panels) throw RenderError("inset", "host panel out of range");
  for (int i : in.panels)
    if (i < 0 || i >= n_panels) throw RenderError("inset", "panel out of range");
  // The inset's axes are linear: on a log axis it would show another picture than its window.
  if (f.xlog || f.panels[in.host].ylog) throw RenderError("inset", "not drawn on log axes");
  for (int i : in.panels)
    if (f.panels[i].ylog) throw RenderError("inset", "not drawn on log axes");
}

}  // namespace

void validate(const Figure& f) {
  validate_size(f);
  validate_panels(f);
  if (f.inset) validate_inset(*f.inset, f);
}

struct Renderer::Impl {
  GlyphAtlas atlas{default_font_file()};
  GlContext gl;
};

Renderer::Renderer() : impl_(std::make_unique<Impl>()) {}
Renderer::~Renderer() = default;

Image Renderer::draw(const Figure& figure, RenderTimings* timings) {
  validate(figure);
  Impl& r = *impl_;
  const double t0 = now_ms();
  Canvas canvas(r.atlas, static_cast<float>(figure.scale));
  Plotter(figure, canvas).draw();
  const double t1 = now_ms();
  r.gl.draw(canvas, r.atlas, figure.width, figure.height, palette(figure.theme).background);
  const double t2 = now_ms();
  Image img = r.gl.read(figure.width, figure.height);
  const double t3 = now_ms();
  if (timings) {
    timings->layout_ms = t1 - t0;
    timings->draw_ms = t2 - t1;
    timings->readback_ms = t3 - t2;
  }
  return img;
}

std::string Renderer::png(const Figure& figure, RenderTimings* timings) {
  const Image img = draw(figure, timings);
  const double t0 = now_ms();
  std::vector<PngText> text;
  for (const auto& [k, v] : figure.text) text.push_back({k, v});
  std::string out = encode_png(img, text);
  if (timings) timings->encode_ms = now_ms() - t0;
  return out;
}

}  // namespace tubeguard::render
