// One OSMesa OpenGL 3.3 core-profile context: the two programs (solid, glyph), the vertex
// buffer, the glyph texture, and a 4x multisampled framebuffer resolved into a plain one.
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
  // The last drawing, resolved, as RGB rows top to bottom.
  Image read(int w, int h);

 private:
  void setup();
  void release() noexcept;
  void make_current();
  void framebuffers(int w, int h);
  void delete_framebuffers() noexcept;
  void begin(int w, int h, Color background);
  void upload(GlyphAtlas& atlas);
  void batches(const Canvas& canvas, int h);

  osmesa_context* ctx_ = nullptr;
  std::vector<std::uint8_t> dummy_ = std::vector<std::uint8_t>(std::size_t{64} * 64 * 4);
  unsigned solid_ = 0, glyph_ = 0, vao_ = 0, vbo_ = 0, texture_ = 0;
  unsigned msaa_fbo_ = 0, msaa_rb_ = 0, out_fbo_ = 0, out_rb_ = 0;
  int fb_w_ = 0, fb_h_ = 0, samples_ = 4;
  int solid_size_ = -1, glyph_size_ = -1, glyph_atlas_ = -1;
  std::vector<std::uint8_t> row_;  // scratch for flipping rows
};

}  // namespace tubeguard::render
