#include <png.h>
#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>

#include "render/render.hpp"

namespace tubeguard::render {
namespace {

[[noreturn]] void on_error(png_structp png, png_const_charp message) {
  // libpng needs the handler not to return; an exception unwinds through C frames that hold
  // no resources of ours (the caller's guard frees the structs).
  (void)png;
  throw std::runtime_error(std::string("png: ") + message);
}

void on_warning(png_structp, png_const_charp) {}

struct WriteGuard {
  png_structp png = nullptr;
  png_infop info = nullptr;
  ~WriteGuard() { png_destroy_write_struct(&png, &info); }
};

struct ReadGuard {
  png_structp png = nullptr;
  png_infop info = nullptr;
  ~ReadGuard() { png_destroy_read_struct(&png, &info, nullptr); }
};

}  // namespace

std::string encode_png(const Image& image, const std::vector<PngText>& text) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != std::size_t(image.width) * image.height * 3)
    throw std::runtime_error("png: image has no pixels");
  std::string out;
  out.reserve(std::size_t(image.width) * image.height / 8);
  WriteGuard g;
  g.png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, on_error, on_warning);
  if (!g.png) throw std::runtime_error("png: out of memory");
  g.info = png_create_info_struct(g.png);
  if (!g.info) throw std::runtime_error("png: out of memory");
  png_set_write_fn(
      g.png, &out,
      [](png_structp p, png_bytep data, png_size_t n) {
        static_cast<std::string*>(png_get_io_ptr(p))->append(reinterpret_cast<char*>(data), n);
      },
      nullptr);
  // Plots are flat colour with thin anti-aliased edges, which zlib's fastest level matches well
  // unfiltered: repeated pixels three bytes back, repeated rows a row back. Filtering cost more
  // than it saved. A smaller hash table (memory level 4) matches as well here and is cheaper to
  // slide along: for a 1600 x 1200 figure, 40 % fewer instructions and a file 40 % smaller
  // than the Sub filter with run-length matching.
  png_set_filter(g.png, PNG_FILTER_TYPE_BASE, PNG_FILTER_NONE);
  png_set_compression_strategy(g.png, Z_DEFAULT_STRATEGY);
  png_set_compression_level(g.png, 1);
  png_set_compression_mem_level(g.png, 4);
  png_set_IHDR(g.png, g.info, image.width, image.height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_BASE, PNG_FILTER_TYPE_BASE);
  std::vector<png_text> chunks(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    // tEXt is Latin-1; UTF-8 text (a scenario named "ε-sweep") goes in an iTXt chunk.
    bool ascii = true;
    for (unsigned char c : text[i].value) ascii = ascii && c < 0x80;
    chunks[i].compression = ascii ? PNG_TEXT_COMPRESSION_NONE : PNG_ITXT_COMPRESSION_NONE;
    chunks[i].lang = nullptr;
    chunks[i].lang_key = nullptr;
    chunks[i].key = const_cast<char*>(text[i].key.c_str());
    chunks[i].text = const_cast<char*>(text[i].value.c_str());
    chunks[i].text_length = ascii ? text[i].value.size() : 0;
    chunks[i].itxt_length = ascii ? 0 : text[i].value.size();
  }
  if (!chunks.empty()) png_set_text(g.png, g.info, chunks.data(), static_cast<int>(chunks.size()));
  png_write_info(g.png, g.info);
  for (int y = 0; y < image.height; ++y)
    png_write_row(g.png, const_cast<png_bytep>(image.pixel(0, y)));
  png_write_end(g.png, nullptr);
  return out;
}

DecodedPng decode_png(std::string_view bytes) {
  if (bytes.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(bytes.data()), 0, 8))
    throw std::runtime_error("png: not a PNG file");
  ReadGuard g;
  g.png = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, on_error, on_warning);
  if (!g.png) throw std::runtime_error("png: out of memory");
  g.info = png_create_info_struct(g.png);
  if (!g.info) throw std::runtime_error("png: out of memory");
  // Every chunk must fit in the file: libpng allocates (and clears) what a chunk's length field
  // says before it reads the chunk, up to 2 GiB for a corrupt one (its own length check is only
  // a warning). Decompressed text is bounded likewise.
  for (std::size_t at = 8; at < bytes.size();) {
    const auto* p = reinterpret_cast<const unsigned char*>(bytes.data()) + at;
    const std::size_t room = bytes.size() - at;
    if (room < 12) throw std::runtime_error("png: truncated file");
    const std::size_t length = std::size_t(p[0]) << 24 | p[1] << 16 | p[2] << 8 | p[3];
    if (length > room - 12) throw std::runtime_error("png: truncated file");
    if (std::memcmp(p + 4, "IEND", 4) == 0) break;
    at += 12 + length;
  }
  png_set_chunk_malloc_max(g.png, std::max<std::size_t>(bytes.size(), 1 << 20));
  std::string_view rest = bytes;
  png_set_read_fn(g.png, &rest, [](png_structp p, png_bytep data, png_size_t n) {
    auto* r = static_cast<std::string_view*>(png_get_io_ptr(p));
    if (r->size() < n) png_error(p, "truncated file");
    std::memcpy(data, r->data(), n);
    r->remove_prefix(n);
  });
  png_read_info(g.png, g.info);
  const int depth = png_get_bit_depth(g.png, g.info);
  const int type = png_get_color_type(g.png, g.info);
  if (depth != 8 || (type != PNG_COLOR_TYPE_RGB && type != PNG_COLOR_TYPE_RGBA))
    throw std::runtime_error("png: only 8-bit RGB/RGBA is read");
  if (type == PNG_COLOR_TYPE_RGBA) png_set_strip_alpha(g.png);
  const int passes = png_set_interlace_handling(g.png);
  png_read_update_info(g.png, g.info);
  DecodedPng d;
  d.image.width = static_cast<int>(png_get_image_width(g.png, g.info));
  d.image.height = static_cast<int>(png_get_image_height(g.png, g.info));
  if (d.image.width > kMaxSide || d.image.height > kMaxSide)
    throw std::runtime_error("png: image too large");
  // Deflate compresses at most 1032:1, so a file too short for its pixels is truncated: refused
  // before the pixels are allocated, not after.
  if (std::size_t(d.image.width) * d.image.height * 3 > bytes.size() * 1032)
    throw std::runtime_error("png: truncated file");
  d.image.rgb.resize(std::size_t(d.image.width) * d.image.height * 3);
  for (int pass = 0; pass < passes; ++pass)  // Adam7 fills the rows in over 7 passes
    for (int y = 0; y < d.image.height; ++y)
      png_read_row(g.png, const_cast<png_bytep>(d.image.pixel(0, y)), nullptr);
  png_read_end(g.png, g.info);
  png_textp chunks = nullptr;
  const int n = png_get_text(g.png, g.info, &chunks, nullptr);
  for (int i = 0; i < n; ++i) d.text.push_back({chunks[i].key, std::string(chunks[i].text)});
  return d;
}

}  // namespace tubeguard::render
