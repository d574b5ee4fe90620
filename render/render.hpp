// Off-screen rendering of a Figure through OSMesa (OpenGL core profile, anti-aliased by
// coverage computed per fragment) and PNG encoding through libpng.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "render/figure.hpp"

namespace tubeguard::render {

// RGB, 8 bits a channel, rows top to bottom.
struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;
  const std::uint8_t* pixel(int x, int y) const { return &rgb[(std::size_t(y) * width + x) * 3]; }
};

struct RenderTimings {
  double layout_ms = 0, draw_ms = 0, readback_ms = 0, encode_ms = 0;
};

// One OpenGL context, its shaders compiled when it is made (which is most of the cost of a
// first figure: a caller can make it while it prepares its data). A Renderer is used by one
// thread at a time, not necessarily the one that made it; renderers on different threads are
// independent and draw identical images for identical figures.
class Renderer {
 public:
  Renderer();  // throws std::runtime_error when no OSMesa context or font is available
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  Image draw(const Figure& figure, RenderTimings* timings = nullptr);
  // draw + encode_png with the figure's text chunks.
  std::string png(const Figure& figure, RenderTimings* timings = nullptr);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

struct PngText {
  std::string key, value;
};
// Deterministic: no time chunk, fixed compression settings.
std::string encode_png(const Image& image, const std::vector<PngText>& text = {});

// For tests and tools: decodes an 8-bit RGB or RGBA PNG (alpha dropped); throws
// std::runtime_error on anything else or on a corrupt file.
struct DecodedPng {
  Image image;
  std::vector<PngText> text;
};
DecodedPng decode_png(std::string_view bytes);

}  // namespace tubeguard::render
