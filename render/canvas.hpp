// The CPU side of drawing: every primitive becomes indexed, coloured triangles that carry their
// own edge coverage, batched by scissor rectangle, for the OpenGL side to draw in a few calls.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

#include "render/figure.hpp"
#include "render/layout.hpp"
#include "render/text.hpp"

namespace tubeguard::render {

struct Rect {
  float x0, y0, x1, y1;  // pixels, y down
  float w() const { return x1 - x0; }
  float h() const { return y1 - y0; }
  bool intersects(const Rect& o) const { return x0 < o.x1 && o.x0 < x1 && y0 < o.y1 && o.y0 < y1; }
  bool operator==(const Rect&) const = default;
};

// A shape is a box in a frame of its own (along a stroke and across it, or x and y): bu, bv
// are the vertex's coordinates from the box's centre in pixels, hu, hv the box's half extents.
// The pixel's coverage is worked out from them per axis (a one-pixel box filter), so a shape's
// triangles reach a little past its edges. Glyphs take their coverage from the atlas texels
// s, t instead; shapes point s, t at the atlas's opaque texel.
struct Vertex {
  float x, y;  // pixels, y down
  float bu, bv, hu, hv;
  float s, t;
  std::uint8_t r, g, b, a;
};

enum class Align { left, center, right };
enum class VAlign { top, middle, baseline, bottom };

class Canvas {
 public:
  struct Batch {
    bool clipped;
    Rect clip;
    std::size_t first, count;  // in indices()
  };

  Canvas(GlyphAtlas& atlas, float scale) : atlas_(atlas), scale_(scale) {}

  void clip(const Rect& r) { clip_ = r, clipped_ = true; }
  void unclip() { clipped_ = false; }

  void rect(const Rect& r, Color c) {
    box({(r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2}, {1, 0}, r.w() / 2, r.h() / 2, c);
  }
  // The sides overlap at the corners: abutting, their partly covered edge pixels would blend
  // into a lighter seam.
  void frame(const Rect& r, Color c, float w) {
    rect({r.x0, r.y0, r.x1, r.y0 + w}, c);
    rect({r.x0, r.y1 - w, r.x1, r.y1}, c);
    rect({r.x0, r.y0, r.x0 + w, r.y1}, c);
    rect({r.x1 - w, r.y0, r.x1, r.y1}, c);
  }

  // A polyline of width w (pixels) with square caps, which also close the gaps at joints.
  void polyline(const Point* p, std::size_t n, Color c, float w, Dash dash);
  // Columns of a dense series, joined into one band w thicker than their extent; dashes are
  // measured along x (along the curve, noise would make them vanishingly short).
  void band(const Column* col, std::size_t n, Color c, float w, Dash dash);

  // A filled marker of half size `half` centred on c (Shape::none draws nothing).
  void mark(Point c, float half, Shape shape, Color col);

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
  // same way. Returns the box it covers.
  Rect text(float x, float y, std::string_view s, float size, Color c, Align h = Align::left,
            VAlign v = VAlign::baseline, bool vertical = false);

  const std::vector<Vertex>& vertices() const { return vertices_; }
  const std::vector<std::uint32_t>& indices() const { return indices_; }
  const std::vector<Batch>& batches() const { return batches_; }

 private:
  int px(float size) const;
  void dashed(Point a, Point b, double len, Color c, float w, float on, float off, double& phase);
  void put_glyph(const Glyph& g, float pen_x, float pen_y, bool vertical, Color c);
  void segment(Point a, Point b, float len, Color c, float w, bool caps);
  // The box of half extents hu (along the unit vector `along`) and hv (across it) centred on
  // `centre`; its triangles reach half a pixel further, as far as partly covered pixels go.
  void box(Point centre, Point along, float hu, float hv, Color col);
  void glyph_quad(Point a, Point b, Point c, Point d, float u0, float v0, float u1, float v1,
                  Color col);
  // Triangles a b c and a c d, in the batch of the current scissor rectangle.
  void triangles(std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d);
  std::uint32_t push(const Vertex& v) {
    vertices_.push_back(v);
    return static_cast<std::uint32_t>(vertices_.size() - 1);
  }

  GlyphAtlas& atlas_;
  float scale_;
  std::vector<Vertex> vertices_;
  std::vector<std::uint32_t> indices_;
  std::vector<Batch> batches_;
  Rect clip_{};
  bool clipped_ = false;
};

}  // namespace tubeguard::render
