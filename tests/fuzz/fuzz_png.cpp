// PNG files through decode_png: a file is decoded or refused with std::runtime_error (its
// documented error), and what it decodes to encodes and decodes back to the same pixels.
#include <cstdint>
#include <stdexcept>

#include "render/render.hpp"
#include "tests/fuzz/fuzz.hpp"

using namespace tubeguard;
using fuzz::require;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  render::DecodedPng d;
  try {
    d = render::decode_png(fuzz::text_of(data, size));
  } catch (const std::runtime_error&) {
    return 0;
  }
  const render::Image& img = d.image;
  require(img.width > 0 && img.height > 0, "a decoded image has pixels");
  require(img.rgb.size() == std::size_t(img.width) * img.height * 3, "3 bytes a pixel");
  // Round trip, for images small enough to keep the target fast.
  if (std::size_t(img.width) * img.height <= (1u << 18)) {
    const render::DecodedPng again = render::decode_png(render::encode_png(img));
    require(again.image.width == img.width && again.image.height == img.height,
            "the round trip keeps the size");
    require(again.image.rgb == img.rgb, "the round trip keeps the pixels");
  }
  return 0;
}
