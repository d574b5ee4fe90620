#include "render/canvas.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace tubeguard::render {
namespace {

// Half an extent that no pixel comes near: that axis of a box is always fully covered.
constexpr float kNoEdge = 1e6f;
// The centre of the atlas's opaque texel.
constexpr float kSolidUv = (GlyphAtlas::kSolidTexel + 0.5f) / GlyphAtlas::kSize;

std::uint8_t unorm8(float c) {
  return static_cast<std::uint8_t>(std::lround(std::clamp(c, 0.0f, 1.0f) * 255.0f));
}

Vertex solid(float x, float y, float bu, float bv, float hu, float hv, Color c) {
  return {x,        y,        bu,          bv,          hu,          hv,
          kSolidUv, kSolidUv, unorm8(c.r), unorm8(c.g), unorm8(c.b), unorm8(c.a)};
}

}  // namespace

void Canvas::polyline(const Point* p, std::size_t n, Color c, float w, Dash dash) {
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
    dashed(p[i - 1], p[i], len, c, w, on, off, phase);
  }
}

// The dashes of the segment a-b, continuing the pattern at `phase` and advancing it.
void Canvas::dashed(Point a, Point b, double len, Color c, float w, float on, float off,
                    double& phase) {
  const double dx = b.x - a.x, dy = b.y - a.y;
  double s = 0.0;
  while (s < len) {
    const bool drawing = phase < on;
    // At least a hundredth of a pixel a pass, so rounding can never stall the walk.
    const double left = std::max(drawing ? on - phase : on + off - phase, 0.01);
    const double e = std::min(len, s + left);
    if (drawing) {
      const Point from{static_cast<float>(a.x + dx * s / len),
                       static_cast<float>(a.y + dy * s / len)};
      const Point to{static_cast<float>(a.x + dx * e / len),
                     static_cast<float>(a.y + dy * e / len)};
      segment(from, to, static_cast<float>(e - s), c, w, false);
    }
    phase += e - s;
    if (phase >= on + off) phase = std::fmod(phase, double(on + off));
    s = e;
  }
}

void Canvas::band(const Column* col, std::size_t n, Color c, float w, Dash dash) {
  if (n == 0) return;
  const float hw = w / 2;
  if (n == 1) {
    rect({col[0].x - hw, col[0].lo - hw, col[0].x + hw, col[0].hi + hw}, c);
    return;
  }
  const float on = dash == Dash::dashed ? 4.0f * w + 2.0f : w;
  const float period = on + (dash == Dash::dashed ? 2.5f * w + 1.5f : 1.6f * w + 1.0f);
  // Two vertices a column, shared by the quads on either side. Coverage falls off vertically
  // only: pixels are sampled at the column centres, where the extent is the column's own; the
  // quads between columns abut exactly, without edges of their own.
  std::uint32_t prev_top = 0, prev_bottom = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Column& k = col[i];
    const float x = i == 0 ? k.x - hw : i + 1 == n ? k.x + hw : k.x;
    const float cy = (k.lo + k.hi) / 2, hh = (k.hi - k.lo) / 2 + hw, e = hh + 0.5f;
    const std::uint32_t top = push(solid(x, cy - e, 0, -e, kNoEdge, hh, c));
    const std::uint32_t bottom = push(solid(x, cy + e, 0, e, kNoEdge, hh, c));
    if (i > 0 && (dash == Dash::solid || std::fmod(col[i - 1].x - col[0].x, period) < on))
      triangles(prev_top, top, bottom, prev_bottom);
    prev_top = top, prev_bottom = bottom;
  }
}

// One rectangle a pixel row, as wide as the shape at the middle of the part of the row it
// covers and as tall as that part: the box coverage of each rectangle is then the shape's area
// coverage in its row, and rows never overlap (no seams, no double blending).
void Canvas::mark(Point c, float half, Shape shape, Color col) {
  if (shape == Shape::none || !(half > 0)) return;
  if (shape == Shape::square) {
    rect({c.x - half, c.y - half, c.x + half, c.y + half}, col);
    return;
  }
  // The shape's top and bottom (from c, y down) and its half width at a height dy.
  float top = -half, bottom = half;
  // The triangle as tall as the others, its centroid (a third up from the base) on c.
  if (shape == Shape::triangle) top = -4.0f / 3 * half, bottom = 2.0f / 3 * half;
  const float base = (bottom - top) / std::sqrt(3.0f);  // half the base: equilateral
  auto half_width = [&](float dy) {
    switch (shape) {
      case Shape::circle:
        return std::sqrt(std::max(0.0f, half * half - dy * dy));
      case Shape::diamond:
        return std::max(0.0f, half - std::fabs(dy));
      default:
        return base * (dy - top) / (bottom - top);  // the triangle, apex up
    }
  };
  const float y_top = c.y + top, y_bottom = c.y + bottom;
  for (float row = std::floor(y_top); row < y_bottom; row += 1.0f) {
    const float y0 = std::max(row, y_top), y1 = std::min(row + 1.0f, y_bottom);
    if (y1 <= y0) continue;
    const float hw = half_width((y0 + y1) / 2 - c.y);
    if (hw > 0) rect({c.x - hw, y0, c.x + hw, y1}, col);
  }
}

Rect Canvas::text(float x, float y, std::string_view s, float size, Color c, Align h, VAlign v,
                  bool vertical) {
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
    if (g.w > 0) put_glyph(g, pen_x, pen_y, vertical, c);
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

int Canvas::px(float size) const {
  return std::max(4, static_cast<int>(std::lround(size * scale_)));
}

void Canvas::put_glyph(const Glyph& g, float pen_x, float pen_y, bool vertical, Color c) {
  const float u0 = g.x / float(GlyphAtlas::kSize), v0 = g.y / float(GlyphAtlas::kSize);
  const float u1 = (g.x + g.w) / float(GlyphAtlas::kSize);
  const float v1 = (g.y + g.h) / float(GlyphAtlas::kSize);
  if (!vertical) {
    const float gx = pen_x + g.left, gy = pen_y - g.top;
    glyph_quad({gx, gy}, {gx + g.w, gy}, {gx + g.w, gy + g.h}, {gx, gy + g.h}, u0, v0, u1, v1, c);
  } else {
    // Rotated a quarter turn counter-clockwise: glyph right -> screen up.
    const float gx = pen_x - g.top, gy = pen_y - g.left;
    glyph_quad({gx, gy}, {gx, gy - g.w}, {gx + g.h, gy - g.w}, {gx + g.h, gy}, u0, v0, u1, v1, c);
  }
}

void Canvas::segment(Point a, Point b, float len, Color c, float w, bool caps) {
  const float hw = w / 2;
  box({(a.x + b.x) / 2, (a.y + b.y) / 2}, {(b.x - a.x) / len, (b.y - a.y) / len},
      len / 2 + (caps ? hw : 0.0f), hw, c);
}

// Half a pixel of margin is enough at any angle: coverage is measured in the box's own frame.
void Canvas::box(Point centre, Point along, float hu, float hv, Color col) {
  const float eu = hu + 0.5f, ev = hv + 0.5f;
  const Point across{-along.y, along.x};
  std::uint32_t corner[4];
  static constexpr float kSides[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
  for (int i = 0; i < 4; ++i) {
    const float u = kSides[i][0] * eu, v = kSides[i][1] * ev;
    corner[i] = push(solid(centre.x + u * along.x + v * across.x,
                           centre.y + u * along.y + v * across.y, u, v, hu, hv, col));
  }
  triangles(corner[0], corner[1], corner[2], corner[3]);
}

void Canvas::glyph_quad(Point a, Point b, Point c, Point d, float u0, float v0, float u1, float v1,
                        Color col) {
  const std::uint8_t r = unorm8(col.r), g = unorm8(col.g), bl = unorm8(col.b), al = unorm8(col.a);
  const std::uint32_t first = push({a.x, a.y, 0, 0, kNoEdge, kNoEdge, u0, v0, r, g, bl, al});
  push({b.x, b.y, 0, 0, kNoEdge, kNoEdge, u1, v0, r, g, bl, al});
  push({c.x, c.y, 0, 0, kNoEdge, kNoEdge, u1, v1, r, g, bl, al});
  push({d.x, d.y, 0, 0, kNoEdge, kNoEdge, u0, v1, r, g, bl, al});
  triangles(first, first + 1, first + 2, first + 3);
}

// A new batch whenever the scissor rectangle changes.
void Canvas::triangles(std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d) {
  if (batches_.empty() || batches_.back().clipped != clipped_ ||
      (clipped_ && batches_.back().clip != clip_))
    batches_.push_back({clipped_, clip_, indices_.size(), 0});
  for (const std::uint32_t i : {a, b, c, a, c, d}) indices_.push_back(i);
  batches_.back().count += 6;
}

}  // namespace tubeguard::render
