// Helpers for the pixel tests: colours with a tolerance, "ink of colour C over background B"
// for anti-aliased strokes, and the plot frame found in the image itself, so that expected
// positions follow the layout instead of copying its arithmetic.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <ostream>
#include <string>
#include <utility>

#include "render/figure.hpp"
#include "render/render.hpp"

namespace tubeguard::render::testing {

struct Rgb {
  int r = 0, g = 0, b = 0;
  bool operator==(const Rgb&) const = default;
};

inline std::ostream& operator<<(std::ostream& os, const Rgb& c) {
  static const char* hex = "0123456789ABCDEF";
  os << '#';
  for (int v : {c.r, c.g, c.b}) os << hex[(v >> 4) & 15] << hex[v & 15];
  return os;
}

constexpr Rgb Hex(unsigned h) {
  return {int((h >> 16) & 0xff), int((h >> 8) & 0xff), int(h & 0xff)};
}

// The light theme's palette (render/renderer.cpp).
inline constexpr Rgb kWhite = Hex(0xFFFFFF);
inline constexpr Rgb kDarkBackground = Hex(0x16181C);
inline constexpr Rgb kFrame = Hex(0x4D4D4D);
inline constexpr Rgb kText = Hex(0x1A1A1A);
inline constexpr Rgb kMuted = Hex(0x5A5A5A);
inline constexpr Rgb kAlarm = Hex(0xC0392B);
inline constexpr Rgb kBlue = Hex(0x0072B2);    // series palette index 0
inline constexpr Rgb kOrange = Hex(0xE69F00);  // index 1
inline constexpr Rgb kGreen = Hex(0x009E73);   // index 2

// #D55E00 at alpha 0.11 over white.
inline Rgb SpanOverWhite() {
  auto mix = [](int c) { return int(std::lround(0.11 * c + 0.89 * 255)); };
  const Rgb s = Hex(0xD55E00);
  return {mix(s.r), mix(s.g), mix(s.b)};
}

inline Rgb At(const Image& img, int x, int y) {
  const std::uint8_t* p = img.pixel(x, y);
  return {p[0], p[1], p[2]};
}

inline bool Near(Rgb a, Rgb b, int tolerance) {
  return std::abs(a.r - b.r) <= tolerance && std::abs(a.g - b.g) <= tolerance &&
         std::abs(a.b - b.b) <= tolerance;
}

// True when `p` is `ink` laid over `bg` with at least `min_cover` coverage: p lies (within a
// few levels) on the segment from bg to ink, at least min_cover of the way. Anti-aliased edges
// of a stroke thus count when mostly covered, other colours never do.
inline bool Inked(Rgb p, Rgb ink, Rgb bg = kWhite, double min_cover = 0.5) {
  const double dr = ink.r - bg.r, dg = ink.g - bg.g, db = ink.b - bg.b;
  const double len2 = dr * dr + dg * dg + db * db;
  if (len2 == 0) return p == ink;
  const double pr = p.r - bg.r, pg = p.g - bg.g, pb = p.b - bg.b;
  const double a = (pr * dr + pg * dg + pb * db) / len2;
  const double er = pr - a * dr, eg = pg - a * dg, eb = pb - a * db;
  return a >= min_cover && a <= 1.05 && std::sqrt(er * er + eg * eg + eb * eb) < 18.0;
}

// How much of `p` is `ink` over `bg`, 0 to 1, or 0 when p is some other colour: summed over
// the pixels across a stroke, its width.
inline double Coverage(Rgb p, Rgb ink, Rgb bg = kWhite) {
  const double dr = ink.r - bg.r, dg = ink.g - bg.g, db = ink.b - bg.b;
  const double pr = p.r - bg.r, pg = p.g - bg.g, pb = p.b - bg.b;
  const double a = (pr * dr + pg * dg + pb * db) / (dr * dr + dg * dg + db * db);
  const double er = pr - a * dr, eg = pg - a * dg, eb = pb - a * db;
  if (std::sqrt(er * er + eg * eg + eb * eb) >= 18.0) return 0.0;
  return std::clamp(a, 0.0, 1.0);
}

// Dark text (#1A1A1A, anti-aliased) or the frame: neutral and clearly darker than the grid.
inline bool DarkNeutral(Rgb p, int below = 200) {
  return std::max({p.r, p.g, p.b}) < below && std::abs(p.r - p.g) < 14 && std::abs(p.g - p.b) < 14;
}

// The plot area's frame as pixel indices of its outermost detected pixels, found by walking
// from (cx, cy) outwards to the first frame-dark pixel on each side; and the mapping of data
// to pixel coordinates (pixel index + 0.5 is a pixel's centre).
struct Frame {
  int left = -1, top = -1, right = -1, bottom = -1;
  double x_lo = 0, x_hi = 1, y_lo = 0, y_hi = 1;  // the data window

  bool found() const { return left >= 0 && top >= 0 && right >= 0 && bottom >= 0; }
  double px(double x) const { return left + (x - x_lo) / (x_hi - x_lo) * (right + 1 - left); }
  double py(double y) const { return bottom + 1 - (y - y_lo) / (y_hi - y_lo) * (bottom + 1 - top); }
  double width() const { return right + 1 - left; }
  double height() const { return bottom + 1 - top; }
};

inline std::ostream& operator<<(std::ostream& os, const Frame& f) {
  return os << "frame x " << f.left << ".." << f.right << ", y " << f.top << ".." << f.bottom;
}

inline Frame FindFrame(const Image& img, int cx, int cy) {
  Frame f;
  for (int x = cx; x >= 0 && f.left < 0; --x)
    if (DarkNeutral(At(img, x, cy))) f.left = x;
  for (int x = cx; x < img.width && f.right < 0; ++x)
    if (DarkNeutral(At(img, x, cy))) f.right = x;
  for (int y = cy; y >= 0 && f.top < 0; --y)
    if (DarkNeutral(At(img, cx, y))) f.top = y;
  for (int y = cy; y < img.height && f.bottom < 0; ++y)
    if (DarkNeutral(At(img, cx, y))) f.bottom = y;
  return f;
}

// The figure most pixel tests start from: one panel, fixed windows (x 0..10, y 0..1), light
// theme, no title, small.
inline Figure OnePanel(int width = 400, int height = 300) {
  Figure f;
  f.width = width;
  f.height = height;
  f.xlim = {0.0, 10.0};
  Panel p;
  p.ylabel = "level [m]";
  p.ylim = {0.0, 1.0};
  f.panels.push_back(std::move(p));
  return f;
}

// The same layout without the content that could hide the frame from FindFrame: series,
// reference lines and spans go; markers stay (they reserve the label row) but become ticks at
// the left edge; the title stays (it reserves its row).
inline Figure Blank(Figure f) {
  for (Panel& p : f.panels) {
    p.series.clear();
    p.hlines.clear();
  }
  f.spans.clear();
  for (Marker& m : f.markers) {
    m.kind = Marker::Kind::tick;
    m.x = f.xlim ? f.xlim->first : 0.0;
  }
  return f;
}

// One renderer for the whole test program: creating an OSMesa context costs more than most
// of the small renders here.
inline Renderer& SharedRenderer() {
  static Renderer renderer;
  return renderer;
}

// The frame of `f` (a one-panel figure with xlim and ylim), located on its blank twin.
inline Frame FrameOf(const Figure& f) {
  const Image img = SharedRenderer().draw(Blank(f));
  Frame fr = FindFrame(img, img.width / 2, img.height / 2);
  if (f.xlim) fr.x_lo = f.xlim->first, fr.x_hi = f.xlim->second;
  if (f.panels.at(0).ylim) fr.y_lo = f.panels[0].ylim->first, fr.y_hi = f.panels[0].ylim->second;
  return fr;
}

// Pixels of the rectangle [x0, x1] x [y0, y1] (inclusive, clamped to the image) for which
// `pred` holds.
template <class Pred>
int Count(const Image& img, int x0, int y0, int x1, int y1, Pred pred) {
  int n = 0;
  for (int y = std::max(0, y0); y <= std::min(img.height - 1, y1); ++y)
    for (int x = std::max(0, x0); x <= std::min(img.width - 1, x1); ++x) n += pred(At(img, x, y));
  return n;
}

}  // namespace tubeguard::render::testing
