// One OSMesa OpenGL 3.3 core-profile context: one program for everything (shapes with analytic
// edge coverage, glyphs through the atlas), one blend and scissor state, the vertex and index
// buffers, the glyph texture, and a single-sampled framebuffer that is read back as RGBA.
// Internal to render/; GL types appear here as the plain integers they are.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "render/canvas.hpp"
#include "render/render.hpp"
#include "render/text.hpp"

struct osmesa_context;

namespace tubeguard::render {

class GlContext {
 public:
  GlContext();  // throws std::runtime_error
  ~GlContext();
  GlContext(const GlContext&) = delete;
  GlContext& operator=(const GlContext&) = delete;

  // The canvas's batches drawn on a w x h image cleared to `background`; returns when done.
  void draw(const Canvas& canvas, GlyphAtlas& atlas, int w, int h, Color background);
  // The last drawing as RGB rows top to bottom.
  Image read(int w, int h);

 private:
  void setup();
  void warm_up();
  void release() noexcept;
  void make_current();
  void framebuffer(int w, int h);
  void delete_framebuffer() noexcept;
  void begin(int w, int h, Color background);
  void upload(GlyphAtlas& atlas);
  void batches(const Canvas& canvas, int w, int h);

  osmesa_context* ctx_ = nullptr;
  // OSMesa's own buffers are shared by every context of the same format and size, so the
  // drawing goes to a framebuffer of this context's; the buffer OSMesa is given stays tiny.
  std::vector<std::uint8_t> dummy_ = std::vector<std::uint8_t>(std::size_t{64} * 64 * 4);
  unsigned program_ = 0, vao_ = 0, vbo_ = 0, ibo_ = 0, texture_ = 0, fbo_ = 0, rb_ = 0;
  int fb_w_ = 0, fb_h_ = 0;
  int transform_ = -1, atlas_ = -1;
  std::vector<std::uint8_t> band_;  // rows read back, RGBA
};

}  // namespace tubeguard::render
