#include "render/canvas.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace tubeguard::render {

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
  for (std::size_t i = 1; i < n; ++i) {
    const Column& a = col[i - 1];
    const Column& b = col[i];
    if (dash != Dash::solid && std::fmod(a.x - col[0].x, period) >= on) continue;
    const float ax = i == 1 ? a.x - hw : a.x, bx = i + 1 == n ? b.x + hw : b.x;
    quad({ax, a.lo - hw}, {bx, b.lo - hw}, {bx, b.hi + hw}, {ax, a.hi + hw}, c);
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
  const float ux = (b.x - a.x) / len, uy = (b.y - a.y) / len;
  const float hw = w / 2, ex = caps ? ux * hw : 0, ey = caps ? uy * hw : 0;
  const float nx = -uy * hw, ny = ux * hw;
  quad({a.x - ex + nx, a.y - ey + ny}, {b.x + ex + nx, b.y + ey + ny},
       {b.x + ex - nx, b.y + ey - ny}, {a.x - ex - nx, a.y - ey - ny}, c);
}

void Canvas::quad(Point a, Point b, Point c, Point d, Color col) {
  push({a.x, a.y, -1, -1, col.r, col.g, col.b, col.a});
  push({b.x, b.y, -1, -1, col.r, col.g, col.b, col.a});
  push({c.x, c.y, -1, -1, col.r, col.g, col.b, col.a});
  push({a.x, a.y, -1, -1, col.r, col.g, col.b, col.a});
  push({c.x, c.y, -1, -1, col.r, col.g, col.b, col.a});
  push({d.x, d.y, -1, -1, col.r, col.g, col.b, col.a});
}

void Canvas::glyph_quad(Point a, Point b, Point c, Point d, float u0, float v0, float u1, float v1,
                        Color col) {
  push({a.x, a.y, u0, v0, col.r, col.g, col.b, col.a});
  push({b.x, b.y, u1, v0, col.r, col.g, col.b, col.a});
  push({c.x, c.y, u1, v1, col.r, col.g, col.b, col.a});
  push({a.x, a.y, u0, v0, col.r, col.g, col.b, col.a});
  push({c.x, c.y, u1, v1, col.r, col.g, col.b, col.a});
  push({d.x, d.y, u0, v1, col.r, col.g, col.b, col.a});
}

// A new batch whenever the program or the scissor rectangle changes.
void Canvas::push(const Vertex& v) {
  const bool glyph = v.u >= 0;
  if (batches_.empty() || batches_.back().clipped != clipped_ || batches_.back().glyph != glyph ||
      (clipped_ && batches_.back().clip != clip_))
    batches_.push_back({clipped_, glyph, clip_, vertices_.size(), 0});
  vertices_.push_back(v);
  ++batches_.back().count;
}

}  // namespace tubeguard::render
