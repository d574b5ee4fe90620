// Figure -> triangles (CPU) -> OSMesa core-profile context with a 4x multisampled framebuffer
// -> resolved RGB pixels. Every primitive is a triangle with a colour, so a figure is two draw
// programs (solid, glyph) and a few scissored batches, whatever its size.
#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "render/layout.hpp"
#include "render/render.hpp"
#include "render/text.hpp"

namespace tubeguard::render {
namespace {

double now_ms() {
  return std::chrono::duration<double, std::milli>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// ---- colours and themes ---------------------------------------------------------------------

constexpr Color rgb(unsigned hex, float a = 1.0f) {
  return {((hex >> 16) & 0xff) / 255.0f, ((hex >> 8) & 0xff) / 255.0f, (hex & 0xff) / 255.0f, a};
}

struct Palette {
  Color background, plot, grid, frame, text, muted, span, alarm, change, legend_bg;
  std::array<Color, kPaletteSize> series;
};

// `over` composited on `under`: fills are drawn opaque, so that only glyphs need blending
// (blending doubles llvmpipe's cost per fragment).
constexpr Color over(Color c, Color under) {
  return {c.r * c.a + under.r * (1 - c.a), c.g * c.a + under.g * (1 - c.a),
          c.b * c.a + under.b * (1 - c.a), 1.0f};
}

Palette palette(Theme theme) {
  // Okabe-Ito, ordered so the first few are distinct for every kind of colour vision.
  std::array<Color, kPaletteSize> s = {rgb(0x0072B2), rgb(0xE69F00), rgb(0x009E73), rgb(0xD55E00),
                                       rgb(0xCC79A7), rgb(0x56B4E9), rgb(0xF0E442), rgb(0x666666)};
  if (theme == Theme::dark) {
    s[0] = rgb(0x4EA5E0);  // the dark blue vanishes on a dark background
    s[7] = rgb(0xAAAAAA);
    return {rgb(0x16181C),
            rgb(0x1D2026),
            rgb(0x30343C),
            rgb(0x7A808A),
            rgb(0xE4E6EA),
            rgb(0xA0A6B0),
            over(rgb(0xD55E00, 0.14f), rgb(0x1D2026)),
            rgb(0xFF6A3D),
            rgb(0xA0A6B0),
            rgb(0x1D2026),
            s};
  }
  return {rgb(0xFFFFFF),
          rgb(0xFFFFFF),
          rgb(0xE6E6E6),
          rgb(0x4D4D4D),
          rgb(0x1A1A1A),
          rgb(0x5A5A5A),
          over(rgb(0xD55E00, 0.11f), rgb(0xFFFFFF)),
          rgb(0xC0392B),
          rgb(0x7F7F7F),
          rgb(0xFFFFFF),
          s};
}

// ---- geometry -------------------------------------------------------------------------------

struct Rect {
  float x0, y0, x1, y1;  // pixels, y down
  float w() const { return x1 - x0; }
  float h() const { return y1 - y0; }
  bool intersects(const Rect& o) const { return x0 < o.x1 && o.x0 < x1 && y0 < o.y1 && o.y0 < y1; }
};

struct Vertex {
  float x, y, u, v;  // u < 0: solid colour
  float r, g, b, a;
};

enum class Align { left, center, right };
enum class VAlign { top, middle, baseline, bottom };

class Canvas {
 public:
  struct Batch {
    bool clipped, glyph;
    Rect clip;
    std::size_t first, count;
  };

  Canvas(GlyphAtlas& atlas, float scale) : atlas_(atlas), scale_(scale) {}

  void clip(const Rect& r) { clip_ = r, clipped_ = true; }
  void unclip() { clipped_ = false; }

  void rect(const Rect& r, Color c) {
    quad({r.x0, r.y0}, {r.x1, r.y0}, {r.x1, r.y1}, {r.x0, r.y1}, c);
  }
  void frame(const Rect& r, Color c, float w) {
    rect({r.x0, r.y0, r.x1, r.y0 + w}, c);
    rect({r.x0, r.y1 - w, r.x1, r.y1}, c);
    rect({r.x0, r.y0 + w, r.x0 + w, r.y1 - w}, c);
    rect({r.x1 - w, r.y0 + w, r.x1, r.y1 - w}, c);
  }

  // A polyline of width w (pixels) with square caps, which also close the gaps at joints.
  void polyline(const Point* p, std::size_t n, Color c, float w, Dash dash) {
    if (n == 1) {
      rect({p[0].x - w, p[0].y - w, p[0].x + w, p[0].y + w}, c);
      return;
    }
    const float on = dash == Dash::dashed ? 4.0f * w + 2.0f : w;
    const float off = dash == Dash::dashed ? 2.5f * w + 1.5f : 1.6f * w + 1.0f;
    double phase = 0.0;  // distance into the current on+off period
    for (std::size_t i = 1; i < n; ++i) {
      const double dx = p[i].x - p[i - 1].x, dy = p[i].y - p[i - 1].y;
      const double len = std::sqrt(dx * dx + dy * dy);
      if (len < 1e-4) continue;
      if (dash == Dash::solid) {
        segment(p[i - 1], p[i], static_cast<float>(len), c, w, true);
        continue;
      }
      if (len > 1e5) continue;  // far off the image: a dashed line there is never seen
      double s = 0.0;
      while (s < len) {
        const bool drawing = phase < on;
        // At least a hundredth of a pixel a pass, so rounding can never stall the walk.
        const double left = std::max(drawing ? on - phase : on + off - phase, 0.01);
        const double e = std::min(len, s + left);
        if (drawing) {
          const Point a{static_cast<float>(p[i - 1].x + dx * s / len),
                        static_cast<float>(p[i - 1].y + dy * s / len)};
          const Point b{static_cast<float>(p[i - 1].x + dx * e / len),
                        static_cast<float>(p[i - 1].y + dy * e / len)};
          segment(a, b, static_cast<float>(e - s), c, w, false);
        }
        phase += e - s;
        if (phase >= on + off) phase = std::fmod(phase, double(on + off));
        s = e;
      }
    }
  }
  // Columns of a dense series, joined into one band w thicker than their extent; dashes are
  // measured along x (along the curve, noise would make them vanishingly short).
  void band(const Column* col, std::size_t n, Color c, float w, Dash dash) {
    if (n == 0) return;
    const float hw = w / 2;
    if (n == 1) {
      rect({col[0].x - hw, col[0].lo - hw, col[0].x + hw, col[0].hi + hw}, c);
      return;
    }
    const float on = dash == Dash::dashed ? 4.0f * w + 2.0f : w;
    const float period = on + (dash == Dash::dashed ? 2.5f * w + 1.5f : 1.6f * w + 1.0f);
    for (std::size_t i = 1; i < n; ++i) {
      const Column& a = col[i - 1];
      const Column& b = col[i];
      if (dash != Dash::solid && std::fmod(a.x - col[0].x, period) >= on) continue;
      const float ax = i == 1 ? a.x - hw : a.x, bx = i + 1 == n ? b.x + hw : b.x;
      quad({ax, a.lo - hw}, {bx, b.lo - hw}, {bx, b.hi + hw}, {ax, a.hi + hw}, c);
    }
  }

  void hline(float x0, float x1, float y, Color c, float w, Dash d) {
    const Point p[2] = {{x0, y}, {x1, y}};
    polyline(p, 2, c, w, d);
  }
  void vline(float x, float y0, float y1, Color c, float w, Dash d) {
    const Point p[2] = {{x, y0}, {x, y1}};
    polyline(p, 2, c, w, d);
  }

  float text_width(std::string_view s, float size) { return atlas_.width(px(size), s); }
  float ascent(float size) { return atlas_.ascender(px(size)); }

  // Text at (x, y); vertical text reads bottom to top and is aligned along its baseline the
  // same way.
  Rect text(float x, float y, std::string_view s, float size, Color c, Align h = Align::left,
            VAlign v = VAlign::baseline, bool vertical = false) {
    const int ps = px(size);
    const std::u32string cps = decode_utf8(s);
    float width = 0;
    for (char32_t cp : cps) width += atlas_.glyph(ps, cp).advance;
    const float asc = atlas_.ascender(ps), cap = 0.72f * ps;
    float along = h == Align::left ? 0 : h == Align::center ? -width / 2 : -width;
    float across = v == VAlign::baseline ? 0
                   : v == VAlign::top    ? asc
                   : v == VAlign::middle ? cap / 2
                                         : -0.22f * ps;
    // Pen position on the baseline; snapped so glyph texels land on pixels.
    float pen_x = vertical ? std::round(x + across) : std::round(x + along);
    float pen_y = vertical ? std::round(y - along) : std::round(y + across);
    for (char32_t cp : cps) {
      const Glyph& g = atlas_.glyph(ps, cp);
      if (g.w > 0) {
        const float u0 = g.x / float(GlyphAtlas::kSize), v0 = g.y / float(GlyphAtlas::kSize);
        const float u1 = (g.x + g.w) / float(GlyphAtlas::kSize);
        const float v1 = (g.y + g.h) / float(GlyphAtlas::kSize);
        if (!vertical) {
          const float gx = pen_x + g.left, gy = pen_y - g.top;
          glyph_quad({gx, gy}, {gx + g.w, gy}, {gx + g.w, gy + g.h}, {gx, gy + g.h}, u0, v0, u1, v1,
                     c);
        } else {
          // Rotated a quarter turn counter-clockwise: glyph right -> screen up.
          const float gx = pen_x - g.top, gy = pen_y - g.left;
          glyph_quad({gx, gy}, {gx, gy - g.w}, {gx + g.h, gy - g.w}, {gx + g.h, gy}, u0, v0, u1, v1,
                     c);
        }
      }
      (vertical ? pen_y : pen_x) += vertical ? -std::round(g.advance) : std::round(g.advance);
    }
    const float top = (vertical ? x + across : y + across) - asc;
    if (!vertical) {
      const float x0 = std::round(x + along);
      return {x0, top, x0 + width, top + asc + 0.25f * ps};
    }
    const float y1 = std::round(y - along);
    return {top, y1 - width, top + asc + 0.25f * ps, y1};
  }

  const std::vector<Vertex>& vertices() const { return vertices_; }
  const std::vector<Batch>& batches() const { return batches_; }

 private:
  int px(float size) const { return std::max(4, static_cast<int>(std::lround(size * scale_))); }

  void segment(Point a, Point b, float len, Color c, float w, bool caps) {
    const float ux = (b.x - a.x) / len, uy = (b.y - a.y) / len;
    const float hw = w / 2, ex = caps ? ux * hw : 0, ey = caps ? uy * hw : 0;
    const float nx = -uy * hw, ny = ux * hw;
    quad({a.x - ex + nx, a.y - ey + ny}, {b.x + ex + nx, b.y + ey + ny},
         {b.x + ex - nx, b.y + ey - ny}, {a.x - ex - nx, a.y - ey - ny}, c);
  }
  void quad(Point a, Point b, Point c, Point d, Color col) {
    push({a.x, a.y, -1, -1, col.r, col.g, col.b, col.a});
    push({b.x, b.y, -1, -1, col.r, col.g, col.b, col.a});
    push({c.x, c.y, -1, -1, col.r, col.g, col.b, col.a});
    push({a.x, a.y, -1, -1, col.r, col.g, col.b, col.a});
    push({c.x, c.y, -1, -1, col.r, col.g, col.b, col.a});
    push({d.x, d.y, -1, -1, col.r, col.g, col.b, col.a});
  }
  void glyph_quad(Point a, Point b, Point c, Point d, float u0, float v0, float u1, float v1,
                  Color col) {
    push({a.x, a.y, u0, v0, col.r, col.g, col.b, col.a});
    push({b.x, b.y, u1, v0, col.r, col.g, col.b, col.a});
    push({c.x, c.y, u1, v1, col.r, col.g, col.b, col.a});
    push({a.x, a.y, u0, v0, col.r, col.g, col.b, col.a});
    push({c.x, c.y, u1, v1, col.r, col.g, col.b, col.a});
    push({d.x, d.y, u0, v1, col.r, col.g, col.b, col.a});
  }
  void push(const Vertex& v) {
    const bool glyph = v.u >= 0;
    if (batches_.empty() || batches_.back().clipped != clipped_ || batches_.back().glyph != glyph ||
        (clipped_ && std::memcmp(&batches_.back().clip, &clip_, sizeof clip_) != 0))
      batches_.push_back({clipped_, glyph, clip_, vertices_.size(), 0});
    vertices_.push_back(v);
    ++batches_.back().count;
  }

  GlyphAtlas& atlas_;
  float scale_;
  std::vector<Vertex> vertices_;
  std::vector<Batch> batches_;
  Rect clip_{};
  bool clipped_ = false;
};

// ---- the plot -------------------------------------------------------------------------------

struct Axis {
  double lo, hi;
  float p0, p1;  // pixels of lo and hi
  double a() const { return (p1 - p0) / (hi - lo); }
  double b() const { return p0 - a() * lo; }
  float map(double v) const { return static_cast<float>(a() * v + b()); }
};

std::pair<double, double> data_range(const Panel& panel, const std::vector<int>& sources,
                                     const std::vector<Panel>& panels, double x0, double x1,
                                     bool with_hlines) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  auto scan = [&](const Panel& p) {
    for (const Series& s : p.series) {
      const std::size_t n = std::min(s.x.size(), s.y.size());
      const std::size_t i0 = std::lower_bound(s.x.begin(), s.x.begin() + n, x0) - s.x.begin();
      for (std::size_t i = i0; i < n && s.x[i] <= x1; ++i)
        if (std::isfinite(s.y[i])) lo = std::min(lo, s.y[i]), hi = std::max(hi, s.y[i]);
    }
  };
  if (sources.empty()) {
    scan(panel);
  } else {
    for (int i : sources) scan(panels[i]);
  }
  if (with_hlines)
    for (const HLine& h : panel.hlines)
      if (std::isfinite(h.y)) lo = std::min(lo, h.y), hi = std::max(hi, h.y);
  if (!std::isfinite(lo)) return {0.0, 1.0};
  if (hi - lo < 1e-12 * std::max(1.0, std::fabs(hi))) {
    const double d = std::max(std::fabs(hi) * 0.1, 0.5);
    return {lo - d, hi + d};
  }
  const double pad = 0.05 * (hi - lo);
  return {lo - pad, hi + pad};
}

std::pair<double, double> x_extent(const Figure& f) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const Panel& p : f.panels)
    for (const Series& s : p.series) {
      const std::size_t n = std::min(s.x.size(), s.y.size());
      for (std::size_t i = 0; i < n; ++i)
        if (std::isfinite(s.x[i])) {
          lo = std::min(lo, s.x[i]);
          break;
        }
      for (std::size_t i = n; i-- > 0;)
        if (std::isfinite(s.x[i])) {
          hi = std::max(hi, s.x[i]);
          break;
        }
    }
  if (!std::isfinite(lo)) return {0.0, 1.0};
  if (hi <= lo) return {lo - 1.0, hi + 1.0};
  return {lo, hi};
}

struct Style {
  float s;  // scale
  float title = 21, label = 15, tick = 13, legend = 13, note = 12;
  float pad() const { return 12 * s; }
};

class Plotter {
 public:
  Plotter(const Figure& f, Canvas& c) : f_(f), c_(c), pal_(palette(f.theme)) {
    st_.s = static_cast<float>(f.scale);
  }

  void draw() {
    const float s = st_.s, W = float(f_.width), H = float(f_.height);
    // The background is the clear colour: a full-image fill costs llvmpipe ~10 ms at 4x.

    const auto [x0, x1] = f_.xlim ? *f_.xlim : x_extent(f_);
    x0_ = x0, x1_ = x1;
    const int n = static_cast<int>(f_.panels.size());

    // Vertical layout first (y ticks depend on panel height), then the left margin from the
    // widest y tick label of any panel so that all panels line up.
    float top = st_.pad() + (f_.title.empty() ? 0 : st_.title * s * 1.5f);
    const float marker_row = f_.markers.empty() ? 0 : st_.note * s * 1.5f;
    top += marker_row;
    const float bottom = H - st_.pad() - st_.tick * s * 1.5f - st_.label * s * 1.6f;
    const float gap = 20 * s;
    const float ph = std::max(8.0f, (bottom - top - gap * (n - 1)) / n);
    std::vector<Axis> ys(n);
    std::vector<Ticks> yt(n);
    float label_w = 0;
    for (int i = 0; i < n; ++i) {
      const Panel& p = f_.panels[i];
      const auto r = p.ylim ? *p.ylim : data_range(p, {}, f_.panels, x0, x1, true);
      const float py0 = top + i * (ph + gap);
      ys[i] = {r.first, r.second, py0 + ph, py0};
      yt[i] = nice_ticks(r.first, r.second, std::clamp(int(ph / (42 * s)), 2, 8));
      for (double v : yt[i].values)
        if (v >= r.first - 1e-12 && v <= r.second + 1e-12)
          label_w = std::max(label_w, c_.text_width(tick_label(v, yt[i].decimals), st_.tick));
    }
    const float left = st_.pad() + st_.label * s * 1.6f + label_w + 8 * s;
    const float right = W - 18 * s;
    Axis xa{x0, x1, left, std::max(left + 8, right)};
    const Ticks xt = nice_ticks(x0, x1, std::clamp(int((right - left) / (110 * s)), 2, 12));

    if (!f_.title.empty())
      c_.text(W / 2, st_.pad(), f_.title, st_.title, pal_.text, Align::center, VAlign::top);

    std::vector<Rect> areas(n);
    for (int i = 0; i < n; ++i) {
      areas[i] = {left, ys[i].p1, xa.p1, ys[i].p0};
      panel(f_.panels[i], areas[i], xa, ys[i], xt, yt[i], i == n - 1, i == 0);
    }
    if (f_.inset && f_.inset->host < n) inset(*f_.inset, areas[f_.inset->host], xa, ys);
    for (int i = 0; i < n; ++i) legend(f_.panels[i], areas[i], xa, ys[i]);
    c_.text(left + (xa.p1 - left) / 2, H - st_.pad(), f_.xlabel, st_.label, pal_.text,
            Align::center, VAlign::bottom);
  }

 private:
  void panel(const Panel& p, const Rect& a, const Axis& xa, const Axis& ya, const Ticks& xt,
             const Ticks& yt, bool bottom, bool top) {
    const float s = st_.s, fw = std::max(1.0f, std::round(1.0f * s));
    if (std::memcmp(&pal_.plot, &pal_.background, sizeof(Color)) != 0) c_.rect(a, pal_.plot);
    c_.clip(a);
    for (const Span& sp : f_.spans) {
      const float sx0 = xa.map(std::max(sp.x0, x0_)), sx1 = xa.map(std::min(sp.x1, x1_));
      if (sx1 > sx0) c_.rect({sx0, a.y0, sx1, a.y1}, pal_.span);
    }
    for (double v : yt.values) {
      const float y = std::round(ya.map(v)) + 0.5f;
      if (y > a.y0 && y < a.y1) c_.hline(a.x0, a.x1, y, pal_.grid, fw, Dash::solid);
    }
    for (double v : xt.values) {
      const float x = std::round(xa.map(v)) + 0.5f;
      if (x > a.x0 && x < a.x1) c_.vline(x, a.y0, a.y1, pal_.grid, fw, Dash::solid);
    }
    for (const HLine& h : p.hlines) {
      if (!std::isfinite(h.y)) continue;
      c_.hline(a.x0, a.x1, ya.map(h.y), color(h.color), h.width * s, h.dash);
    }
    for (const Series& se : p.series) series(se, xa, ya, 1.0f);
    // Ticks that touch merge into one mark: thousands of alarms cost a few rectangles.
    std::vector<float> ticks;
    for (const Marker& m : f_.markers)
      if (m.kind == Marker::Kind::tick && m.x >= x0_ && m.x <= x1_) ticks.push_back(xa.map(m.x));
    std::sort(ticks.begin(), ticks.end());
    const float tw = 0.625f * s;
    for (std::size_t i = 0; i < ticks.size();) {
      const float from = ticks[i];
      float to = from;
      while (++i < ticks.size() && ticks[i] - to <= 2 * tw + 1.0f) to = ticks[i];
      c_.rect({from - tw, a.y0, to + tw, a.y0 + 7 * s}, pal_.alarm);
    }
    for (const Marker& m : f_.markers) {
      if (m.x < x0_ || m.x > x1_ || m.kind == Marker::Kind::tick) continue;
      const bool alarm = m.kind == Marker::Kind::alarm;
      c_.vline(xa.map(m.x), a.y0, a.y1, alarm ? pal_.alarm : pal_.change,
               (alarm ? 1.5f : 1.25f) * s, alarm ? Dash::solid : Dash::dashed);
    }
    c_.unclip();
    c_.frame(a, pal_.frame, fw);

    // Ticks and labels outside the frame.
    for (double v : yt.values) {
      if (v < ya.lo - 1e-12 || v > ya.hi + 1e-12) continue;
      const float y = std::round(ya.map(v)) + 0.5f;
      c_.hline(a.x0 - 5 * s, a.x0, y, pal_.frame, fw, Dash::solid);
      c_.text(a.x0 - 8 * s, y, tick_label(v, yt.decimals), st_.tick, pal_.text, Align::right,
              VAlign::middle);
    }
    for (double v : xt.values) {
      if (v < xa.lo - 1e-12 || v > xa.hi + 1e-12) continue;
      const float x = std::round(xa.map(v)) + 0.5f;
      c_.vline(x, a.y1, a.y1 + 5 * s, pal_.frame, fw, Dash::solid);
      if (bottom)
        c_.text(x, a.y1 + 8 * s, tick_label(v, xt.decimals), st_.tick, pal_.text, Align::center,
                VAlign::top);
    }
    const auto [ylabel, ysize] = fit(p.ylabel, st_.label, a.h() - 4 * s);
    c_.text(st_.pad(), a.y0 + a.h() / 2, ylabel, ysize, pal_.text, Align::center, VAlign::top,
            true);
    if (top) marker_labels(a, xa);
  }

  // The text at `size`, or smaller (down to 8 pt), or cut short with an ellipsis, so that it
  // spans at most `room` pixels: an axis label never runs beside its neighbour panel.
  std::pair<std::string, float> fit(const std::string& text, float size, float room) {
    const float w = c_.text_width(text, size);
    if (w <= room) return {text, size};
    const float smaller = std::max(8.0f, size * room / w);
    if (c_.text_width(text, smaller) <= room) return {text, smaller};
    // Cut whole code points off the end (UTF-8 continuation bytes are 10xxxxxx).
    std::string cut = text;
    while (!cut.empty()) {
      while (!cut.empty() && (static_cast<unsigned char>(cut.back()) & 0xC0) == 0x80)
        cut.pop_back();
      if (!cut.empty()) cut.pop_back();  // the lead byte, or the ASCII character
      if (c_.text_width(cut + "\u2026", smaller) <= room) return {cut + "\u2026", smaller};
    }
    return {"", smaller};
  }

  // Labels above the top panel, left to right, skipping any that would overlap the previous.
  void marker_labels(const Rect& a, const Axis& xa) {
    float free_from = -1e9f;
    for (const Span& sp : f_.spans) {
      if (sp.label.empty() || sp.x1 <= x0_ || sp.x0 >= x1_) continue;
      const float x = xa.map(std::max(sp.x0, x0_)) + 4 * st_.s;
      if (c_.text_width(sp.label, st_.note) + 8 * st_.s < xa.map(std::min(sp.x1, x1_)) - x + 4)
        c_.text(x, a.y0 + 4 * st_.s, sp.label, st_.note, pal_.muted, Align::left, VAlign::top);
    }
    for (const Marker& m : f_.markers) {
      if (m.x < x0_ || m.x > x1_ || m.label.empty() || m.kind == Marker::Kind::tick) continue;
      const float x = xa.map(m.x), w = c_.text_width(m.label, st_.note);
      const float lx = std::min(x - w / 2, xa.p1 - w);
      if (lx < free_from) continue;
      const bool alarm = m.kind == Marker::Kind::alarm;
      c_.text(std::max(lx, 0.0f), a.y0 - 5 * st_.s, m.label, st_.note,
              alarm ? pal_.alarm : pal_.muted, Align::left, VAlign::bottom);
      free_from = lx + w + 10 * st_.s;
    }
  }

  void series(const Series& se, const Axis& xa, const Axis& ya, float width_factor) {
    const float w = se.width * st_.s * width_factor;
    // Dense: more than two samples a pixel column, where a band is the same picture for a
    // fraction of the triangles (llvmpipe's cost is per triangle).
    if (count_in(se.x, xa.lo, xa.hi) > 2 * static_cast<std::size_t>(std::fabs(xa.p1 - xa.p0))) {
      const Bands b = bands(se.x, se.y, xa.lo, xa.hi, xa.a(), xa.b(), ya.a(), ya.b());
      for (std::size_t r = 0; r < b.starts.size(); ++r) {
        const std::size_t first = b.starts[r];
        const std::size_t end = r + 1 < b.starts.size() ? b.starts[r + 1] : b.columns.size();
        c_.band(b.columns.data() + first, end - first, color(se.color), w, se.dash);
      }
      return;
    }
    const Runs runs = envelope(se.x, se.y, xa.lo, xa.hi, xa.a(), xa.b(), ya.a(), ya.b());
    for (std::size_t r = 0; r < runs.starts.size(); ++r) {
      const std::size_t b = runs.starts[r];
      const std::size_t e = r + 1 < runs.starts.size() ? runs.starts[r + 1] : runs.points.size();
      if (e > b) c_.polyline(runs.points.data() + b, e - b, color(se.color), w, se.dash);
    }
  }

  struct Entry {
    std::string label;
    Color color;
    float width;
    Dash dash;
  };

  std::vector<Entry> entries(const Panel& p) const {
    std::vector<Entry> e;
    for (const Series& s : p.series)
      if (!s.label.empty()) e.push_back({s.label, color(s.color), s.width, s.dash});
    for (const HLine& h : p.hlines)
      if (!h.label.empty()) e.push_back({h.label, color(h.color), h.width, h.dash});
    return e;
  }

  // How much of the panel's data a box would hide: the corner with the least wins, as
  // matplotlib's "best" legend placement does.
  int crowding(const Panel& p, const Rect& box, const Axis& xa, const Axis& ya) const {
    // Lines are sampled every few pixels across the box (interpolated between samples), so a
    // sparse series and a dense one weigh alike: by how much of their stroke would be hidden.
    constexpr float kStep = 3.0f;
    int count = 0;
    const double by0 = (box.y1 - ya.b()) / ya.a(), by1 = (box.y0 - ya.b()) / ya.a();
    for (const Series& s : p.series) {
      const std::size_t n = std::min(s.x.size(), s.y.size());
      if (n == 0) continue;
      for (float px = box.x0; px <= box.x1; px += kStep) {
        const double xv = (px - xa.b()) / xa.a();
        const std::size_t i = std::lower_bound(s.x.begin(), s.x.begin() + n, xv) - s.x.begin();
        if (i == 0 || i >= n) continue;
        const double x0 = s.x[i - 1], x1 = s.x[i], y0 = s.y[i - 1], y1 = s.y[i];
        const double yv = x1 > x0 ? y0 + (y1 - y0) * (xv - x0) / (x1 - x0) : y1;
        if (yv >= by0 && yv <= by1) ++count;
      }
    }
    for (const HLine& h : p.hlines)
      if (h.y >= by0 && h.y <= by1) count += static_cast<int>(box.w() / kStep);
    return count;
  }

  std::array<Rect, 4> corners(const Rect& a, float w, float h) const {
    const float m = 8 * st_.s;
    return {Rect{a.x1 - m - w, a.y0 + m, a.x1 - m, a.y0 + m + h},
            Rect{a.x0 + m, a.y0 + m, a.x0 + m + w, a.y0 + m + h},
            Rect{a.x1 - m - w, a.y1 - m - h, a.x1 - m, a.y1 - m},
            Rect{a.x0 + m, a.y1 - m - h, a.x0 + m + w, a.y1 - m}};
  }

  void legend(const Panel& p, const Rect& a, const Axis& xa, const Axis& ya) {
    if (!p.legend) return;
    const std::vector<Entry> es = entries(p);
    if (es.empty()) return;
    const float s = st_.s, row = st_.legend * s * 1.45f, sample = 26 * s, pad = 7 * s;
    float tw = 0;
    for (const Entry& e : es) tw = std::max(tw, c_.text_width(e.label, st_.legend));
    const float w = pad * 3 + sample + tw, h = pad * 2 + row * es.size();
    if (w > a.w() - 16 * s || h > a.h() - 16 * s) return;  // no room: a legend would hide all
    int best = 0, best_count = std::numeric_limits<int>::max();
    const auto cs = corners(a, w, h);
    for (int i = 0; i < 4; ++i) {
      if (inset_box_ && cs[i].intersects(*inset_box_)) continue;
      const int n = crowding(p, cs[i], xa, ya);
      if (n < best_count) best = i, best_count = n;
    }
    const Rect box = cs[best];
    c_.rect(box, pal_.legend_bg);
    c_.frame(box, pal_.grid, std::max(1.0f, std::round(s)));
    for (std::size_t i = 0; i < es.size(); ++i) {
      const float cy = box.y0 + pad + row * (i + 0.5f);
      c_.hline(box.x0 + pad, box.x0 + pad + sample, cy, es[i].color, es[i].width * s, es[i].dash);
      c_.text(box.x0 + pad * 2 + sample, cy, es[i].label, st_.legend, pal_.text, Align::left,
              VAlign::middle);
    }
  }

  void inset(const Inset& in, const Rect& host, const Axis& xa, const std::vector<Axis>& ys) {
    const float s = st_.s;
    const Panel& hp = f_.panels[in.host];
    auto [ylo, yhi] = data_range(hp, in.panels, f_.panels, in.x0, in.x1, false);
    yhi += 0.06 * (yhi - ylo);  // headroom: a series at its maximum stays off the frame
    const float w = std::round(host.w() * 0.36f), h = std::round(host.h() * 0.52f);
    // Too small to read: left out, as a legend without room is (the panel stays whole).
    if (w < 60 * s || h < 40 * s) return;
    // Room for its own tick labels on the left and below.
    const float lm = 44 * s, bm = 18 * s;
    const auto cs = corners(host, w + lm, h + bm);
    int best = 1, best_count = std::numeric_limits<int>::max();
    for (int i : {1, 0, 3, 2}) {
      const int n = crowding(hp, cs[i], xa, ys[in.host]);
      if (n < best_count) best = i, best_count = n;
    }
    const Rect outer = cs[best];
    inset_box_ = outer;
    const Rect a{outer.x0 + lm, outer.y0, outer.x1, outer.y1 - bm};
    const Axis ix{in.x0, in.x1, a.x0, a.x1};
    const Axis iy{ylo, yhi, a.y1, a.y0};

    // The window on the host, boxed.
    const Axis& hy = ys[in.host];
    const float wx0 = xa.map(in.x0), wx1 = xa.map(in.x1);
    const float wy0 = std::max(host.y0, hy.map(yhi)), wy1 = std::min(host.y1, hy.map(ylo));
    c_.clip(host);
    const Point box[5] = {{wx0, wy0}, {wx1, wy0}, {wx1, wy1}, {wx0, wy1}, {wx0, wy0}};
    c_.polyline(box, 5, pal_.frame, 1.25f * s, Dash::solid);
    c_.unclip();

    c_.rect({outer.x0 - 2 * s, outer.y0 - 2 * s, outer.x1 + 2 * s, outer.y1 + 2 * s},
            pal_.legend_bg);
    c_.rect(a, pal_.plot);
    const Ticks xt = nice_ticks(in.x0, in.x1, 4), yt = nice_ticks(ylo, yhi, 4);
    const float fw = std::max(1.0f, std::round(s));
    c_.clip(a);
    for (const Span& sp : f_.spans) {
      const float sx0 = ix.map(std::max(sp.x0, in.x0)), sx1 = ix.map(std::min(sp.x1, in.x1));
      if (sx1 > sx0) c_.rect({sx0, a.y0, sx1, a.y1}, pal_.span);
    }
    for (double v : yt.values)
      c_.hline(a.x0, a.x1, std::round(iy.map(v)) + 0.5f, pal_.grid, fw, Dash::solid);
    for (const HLine& hl : hp.hlines)
      if (hl.y > ylo && hl.y < yhi)
        c_.hline(a.x0, a.x1, iy.map(hl.y), color(hl.color), hl.width * s, hl.dash);
    if (in.panels.empty()) {
      for (const Series& se : hp.series) series(se, ix, iy, 0.8f);
    } else {
      for (int i : in.panels)
        for (const Series& se : f_.panels[i].series) series(se, ix, iy, 0.8f);
    }
    c_.unclip();
    c_.frame(a, pal_.frame, fw);
    for (double v : yt.values) {
      if (v < ylo || v > yhi) continue;
      c_.text(a.x0 - 5 * s, std::round(iy.map(v)) + 0.5f, tick_label(v, yt.decimals), st_.note,
              pal_.text, Align::right, VAlign::middle);
    }
    for (double v : xt.values) {
      if (v < in.x0 || v > in.x1) continue;
      c_.text(std::round(ix.map(v)) + 0.5f, a.y1 + 4 * s, tick_label(v, xt.decimals), st_.note,
              pal_.text, Align::center, VAlign::top);
    }
  }

  Color color(int index) const {
    const int i = ((index % kPaletteSize) + kPaletteSize) % kPaletteSize;
    return i == 7 ? pal_.muted : pal_.series[i];
  }

  const Figure& f_;
  Canvas& c_;
  Palette pal_;
  Style st_;
  double x0_ = 0, x1_ = 1;
  std::optional<Rect> inset_box_;
};

// ---- OpenGL ---------------------------------------------------------------------------------

const char* kVertex = R"(#version 330 core
layout(location = 0) in vec2 pos;
layout(location = 1) in vec2 uv;
layout(location = 2) in vec4 col;
uniform vec2 size;
out vec2 f_uv;
out vec4 f_col;
void main() {
  f_uv = uv;
  f_col = col;
  gl_Position = vec4(pos.x / size.x * 2.0 - 1.0, 1.0 - pos.y / size.y * 2.0, 0.0, 1.0);
}
)";

// Solid geometry has a program without texturing: llvmpipe would otherwise sample the atlas
// for every fragment of every fill, which dominated the drawing time.
const char* kSolidFragment = R"(#version 330 core
in vec2 f_uv;
in vec4 f_col;
out vec4 out_col;
void main() { out_col = f_col; }
)";

const char* kGlyphFragment = R"(#version 330 core
in vec2 f_uv;
in vec4 f_col;
uniform sampler2D atlas;
out vec4 out_col;
void main() { out_col = vec4(f_col.rgb, f_col.a * texture(atlas, f_uv).r); }
)";

GLuint compile(GLenum type, const char* src) {
  const GLuint sh = glCreateShader(type);
  glShaderSource(sh, 1, &src, nullptr);
  glCompileShader(sh);
  GLint ok = 0;
  glGetShaderiv(sh, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[1024] = {};
    glGetShaderInfoLog(sh, sizeof log, nullptr, log);
    throw std::runtime_error(std::string("render: shader: ") + log);
  }
  return sh;
}

GLuint link(const char* vertex, const char* fragment) {
  const GLuint vs = compile(GL_VERTEX_SHADER, vertex);
  const GLuint fs = compile(GL_FRAGMENT_SHADER, fragment);
  const GLuint program = glCreateProgram();
  glAttachShader(program, vs);
  glAttachShader(program, fs);
  glLinkProgram(program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (!ok) throw std::runtime_error("render: cannot link a shader program");
  return program;
}

}  // namespace

void validate(const Figure& f) {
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
  if (f.panels.empty()) throw RenderError("panels", "at least one panel is needed");
  if (f.panels.size() > 12) throw RenderError("panels", "at most 12 panels");
  if (f.height / f.scale < 60.0 * f.panels.size())
    throw RenderError("height", "too small for " + std::to_string(f.panels.size()) + " panels");
  if (f.xlim && !(std::isfinite(f.xlim->first) && std::isfinite(f.xlim->second) &&
                  f.xlim->first < f.xlim->second))
    throw RenderError("from", "the time window must be finite with from < to");
  for (std::size_t i = 0; i < f.panels.size(); ++i) {
    const Panel& p = f.panels[i];
    if (p.ylim && !(std::isfinite(p.ylim->first) && std::isfinite(p.ylim->second) &&
                    p.ylim->first < p.ylim->second))
      throw RenderError("panels[" + std::to_string(i) + "].ylim", "must be finite, lo < hi");
    for (const Series& s : p.series)
      if (s.x.size() != s.y.size())
        throw RenderError("panels[" + std::to_string(i) + "].series", "x and y differ in length");
  }
  if (f.inset) {
    const Inset& in = *f.inset;
    if (!(std::isfinite(in.x0) && std::isfinite(in.x1) && in.x0 < in.x1))
      throw RenderError("inset", "the window must be finite with t0 < t1");
    const int n = static_cast<int>(f.panels.size());
    if (in.host < 0 || in.host >= n) throw RenderError("inset", "host panel out of range");
    for (int i : in.panels)
      if (i < 0 || i >= n) throw RenderError("inset", "panel out of range");
  }
}

struct Renderer::Impl {
  OSMesaContext ctx = nullptr;
  std::vector<std::uint8_t> dummy = std::vector<std::uint8_t>(64 * 64 * 4);
  GlyphAtlas atlas{default_font_file()};
  GLuint solid = 0, glyph = 0, vao = 0, vbo = 0, texture = 0;
  GLuint msaa_fbo = 0, msaa_rb = 0, out_fbo = 0, out_rb = 0;
  int fb_w = 0, fb_h = 0, samples = 4;
  GLint solid_size = -1, glyph_size = -1, glyph_atlas = -1;
  std::vector<std::uint8_t> rgba;

  Impl() {
    static const int attribs[] = {OSMESA_FORMAT,
                                  OSMESA_RGBA,
                                  OSMESA_DEPTH_BITS,
                                  0,
                                  OSMESA_STENCIL_BITS,
                                  0,
                                  OSMESA_ACCUM_BITS,
                                  0,
                                  OSMESA_PROFILE,
                                  OSMESA_CORE_PROFILE,
                                  OSMESA_CONTEXT_MAJOR_VERSION,
                                  3,
                                  OSMESA_CONTEXT_MINOR_VERSION,
                                  3,
                                  0};
    ctx = OSMesaCreateContextAttribs(attribs, nullptr);
    if (!ctx) throw std::runtime_error("render: cannot create an OSMesa OpenGL 3.3 context");
    make_current();
    solid = link(kVertex, kSolidFragment);
    glyph = link(kVertex, kGlyphFragment);
    solid_size = glGetUniformLocation(solid, "size");
    glyph_size = glGetUniformLocation(glyph, "size");
    glyph_atlas = glGetUniformLocation(glyph, "atlas");

    glGenVertexArrays(1, &vao);
    glBindVertexArray(vao);
    glGenBuffers(1, &vbo);
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, sizeof(Vertex), nullptr);
    glVertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, sizeof(Vertex),
                          reinterpret_cast<void*>(offsetof(Vertex, u)));
    glVertexAttribPointer(2, 4, GL_FLOAT, GL_FALSE, sizeof(Vertex),
                          reinterpret_cast<void*>(offsetof(Vertex, r)));
    for (GLuint i = 0; i < 3; ++i) glEnableVertexAttribArray(i);

    glGenTextures(1, &texture);
    glBindTexture(GL_TEXTURE_2D, texture);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_R8, GlyphAtlas::kSize, GlyphAtlas::kSize, 0, GL_RED,
                 GL_UNSIGNED_BYTE, nullptr);
    GLint max_samples = 0;
    glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
    samples = std::clamp(max_samples, 1, 4);  // llvmpipe: 8x fails, 4x is the sweet spot
  }

  ~Impl() {
    if (!ctx) return;
    make_current();
    glDeleteFramebuffers(1, &msaa_fbo);
    glDeleteFramebuffers(1, &out_fbo);
    glDeleteRenderbuffers(1, &msaa_rb);
    glDeleteRenderbuffers(1, &out_rb);
    glDeleteTextures(1, &texture);
    glDeleteBuffers(1, &vbo);
    glDeleteVertexArrays(1, &vao);
    glDeleteProgram(solid);
    glDeleteProgram(glyph);
    OSMesaMakeCurrent(nullptr, nullptr, GL_UNSIGNED_BYTE, 0, 0);
    OSMesaDestroyContext(ctx);
  }

  void make_current() {
    if (!OSMesaMakeCurrent(ctx, dummy.data(), GL_UNSIGNED_BYTE, 64, 64))
      throw std::runtime_error("render: cannot make the OSMesa context current");
  }

  void framebuffers(int w, int h) {
    if (w == fb_w && h == fb_h) return;
    if (msaa_fbo) {
      glDeleteFramebuffers(1, &msaa_fbo);
      glDeleteFramebuffers(1, &out_fbo);
      glDeleteRenderbuffers(1, &msaa_rb);
      glDeleteRenderbuffers(1, &out_rb);
    }
    glGenRenderbuffers(1, &msaa_rb);
    glBindRenderbuffer(GL_RENDERBUFFER, msaa_rb);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_RGBA8, w, h);
    glGenFramebuffers(1, &msaa_fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, msaa_fbo);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, msaa_rb);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
      throw std::runtime_error("render: multisampled framebuffer incomplete");
    glGenRenderbuffers(1, &out_rb);
    glBindRenderbuffer(GL_RENDERBUFFER, out_rb);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, w, h);
    glGenFramebuffers(1, &out_fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, out_fbo);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, out_rb);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
      throw std::runtime_error("render: framebuffer incomplete");
    fb_w = w, fb_h = h;
  }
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

  r.make_current();
  const int W = figure.width, H = figure.height;
  r.framebuffers(W, H);
  glBindFramebuffer(GL_FRAMEBUFFER, r.msaa_fbo);
  glViewport(0, 0, W, H);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);  // on for glyph batches only: every fill is opaque
  // Alpha accumulates as coverage so the resolved image is opaque wherever the background is.
  glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
  const Color bg = palette(figure.theme).background;
  glClearColor(bg.r, bg.g, bg.b, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  glUseProgram(r.glyph);
  glUniform2f(r.glyph_size, float(W), float(H));
  glUniform1i(r.glyph_atlas, 0);
  glUseProgram(r.solid);
  glUniform2f(r.solid_size, float(W), float(H));
  bool glyph_program = false;
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, r.texture);
  if (r.atlas.dirty()) {
    glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, GlyphAtlas::kSize, GlyphAtlas::kSize, GL_RED,
                    GL_UNSIGNED_BYTE, r.atlas.pixels().data());
    r.atlas.clear_dirty();
  }
  glBindVertexArray(r.vao);
  glBindBuffer(GL_ARRAY_BUFFER, r.vbo);
  const auto& v = canvas.vertices();
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(v.size() * sizeof(Vertex)), v.data(),
               GL_STREAM_DRAW);
  for (const Canvas::Batch& b : canvas.batches()) {
    if (b.glyph != glyph_program) {
      glUseProgram(b.glyph ? r.glyph : r.solid);
      if (b.glyph) {
        glEnable(GL_BLEND);
      } else {
        glDisable(GL_BLEND);
      }
      glyph_program = b.glyph;
    }
    if (b.clipped) {
      glEnable(GL_SCISSOR_TEST);
      const int x0 = static_cast<int>(std::floor(b.clip.x0));
      const int y1 = static_cast<int>(std::ceil(b.clip.y1));
      const int w = static_cast<int>(std::ceil(b.clip.x1)) - x0;
      const int h = y1 - static_cast<int>(std::floor(b.clip.y0));
      glScissor(x0, H - y1, std::max(w, 0), std::max(h, 0));
    } else {
      glDisable(GL_SCISSOR_TEST);
    }
    glDrawArrays(GL_TRIANGLES, static_cast<GLint>(b.first), static_cast<GLsizei>(b.count));
  }
  glDisable(GL_SCISSOR_TEST);
  glFinish();
  const double t2 = now_ms();

  glBindFramebuffer(GL_READ_FRAMEBUFFER, r.msaa_fbo);
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, r.out_fbo);
  glBlitFramebuffer(0, 0, W, H, 0, 0, W, H, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, r.out_fbo);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  // Read as RGB straight into the image, then put the rows top down (GL's run bottom up).
  Image img;
  img.width = W;
  img.height = H;
  img.rgb.resize(std::size_t(W) * H * 3);
  glReadPixels(0, 0, W, H, GL_RGB, GL_UNSIGNED_BYTE, img.rgb.data());
  if (glGetError() != GL_NO_ERROR) throw std::runtime_error("render: OpenGL error");
  const std::size_t row = std::size_t(W) * 3;
  r.rgba.resize(row);
  for (int y = 0; y < H / 2; ++y) {
    std::uint8_t* a = img.rgb.data() + y * row;
    std::uint8_t* b = img.rgb.data() + (H - 1 - y) * row;
    std::memcpy(r.rgba.data(), a, row);
    std::memcpy(a, b, row);
    std::memcpy(b, r.rgba.data(), row);
  }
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
