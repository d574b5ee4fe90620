// Figure -> triangles with their edge coverage (CPU, plot.cpp and canvas.cpp) -> OSMesa
// core-profile context (gl_context.cpp) -> RGB pixels.
#include <chrono>
#include <cmath>
#include <string>

#include "render/canvas.hpp"
#include "render/gl_context.hpp"
#include "render/plot.hpp"
#include "render/render.hpp"
#include "render/text.hpp"

namespace tubeguard::render {
namespace {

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

void validate_panels(const Figure& f) {
  if (f.panels.empty()) throw RenderError("panels", "at least one panel is needed");
  if (f.panels.size() > 12) throw RenderError("panels", "at most 12 panels");
  if (f.height / f.scale < 60.0 * f.panels.size())
    throw RenderError("height", "too small for " + std::to_string(f.panels.size()) + " panels");
  if (f.xlim && !finite_range(f.xlim->first, f.xlim->second))
    throw RenderError("from", "the time window must be finite with from < to");
  for (std::size_t i = 0; i < f.panels.size(); ++i) {
    const Panel& p = f.panels[i];
    if (p.ylim && !finite_range(p.ylim->first, p.ylim->second))
      throw RenderError("panels[" + std::to_string(i) + "].ylim", "must be finite, lo < hi");
    for (const Series& s : p.series)
      if (s.x.size() != s.y.size())
        throw RenderError("panels[" + std::to_string(i) + "].series", "x and y differ in length");
  }
}

void validate_inset(const Inset& in, int n_panels) {
  if (!finite_range(in.x0, in.x1))
    throw RenderError("inset", "the window must be finite with t0 < t1");
  if (in.host < 0 || in.host >= n_panels) throw RenderError("inset", "host panel out of range");
  for (int i : in.panels)
    if (i < 0 || i >= n_panels) throw RenderError("inset", "panel out of range");
}

}  // namespace

void validate(const Figure& f) {
  validate_size(f);
  validate_panels(f);
  if (f.inset) validate_inset(*f.inset, static_cast<int>(f.panels.size()));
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
