// Glyphs rasterized by FreeType into one 8-bit coverage atlas, looked up by (size, code point).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace tubeguard::render {

struct Glyph {
  int x = 0, y = 0, w = 0, h = 0;  // in the atlas
  int left = 0, top = 0;           // bitmap offset from the pen position (top: above baseline)
  float advance = 0;
};

class GlyphAtlas {
 public:
  static constexpr int kSize = 1024;
  // Texel (0, 0) is full coverage, never a glyph's: shapes are drawn through it.
  static constexpr int kSolidTexel = 0;

  explicit GlyphAtlas(const std::string& font_file);  // throws std::runtime_error
  ~GlyphAtlas();
  GlyphAtlas(const GlyphAtlas&) = delete;
  GlyphAtlas& operator=(const GlyphAtlas&) = delete;

  const Glyph& glyph(int pixel_size, char32_t code);
  float ascender(int pixel_size);
  float width(int pixel_size, std::string_view utf8);
  // Coverage, kSize x kSize; `dirty()` says it changed since clear_dirty().
  const std::vector<std::uint8_t>& pixels() const { return pixels_; }
  bool dirty() const { return dirty_; }
  void clear_dirty() { dirty_ = false; }

 private:
  void set_size(int pixel_size);

  void* library_ = nullptr;  // FT_Library
  void* face_ = nullptr;     // FT_Face
  int current_size_ = 0;
  std::map<std::pair<int, char32_t>, Glyph> glyphs_;
  std::vector<std::uint8_t> pixels_;
  int pen_x_ = 1, pen_y_ = 1, row_h_ = 0;
  bool dirty_ = true;
};

// Decodes UTF-8; invalid bytes become U+FFFD.
std::u32string decode_utf8(std::string_view s);

// The font tubeguard draws with: TUBEGUARD_FONT if set, else DejaVu Sans from fonts-dejavu-core.
std::string default_font_file();

}  // namespace tubeguard::render
