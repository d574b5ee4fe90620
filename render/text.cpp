#include "render/text.hpp"

#include <ft2build.h>
#include FT_FREETYPE_H

#include <algorithm>
#include <cstddef>
#include <cstdlib>
#include <stdexcept>

namespace tubeguard::render {

namespace {

// The number of continuation bytes after lead byte c; -1: c cannot start a sequence.
int continuation_bytes(unsigned char c) {
  if (c < 0x80) return 0;
  if ((c >> 5) == 6) return 1;
  if ((c >> 4) == 14) return 2;
  if ((c >> 3) == 30) return 3;
  return -1;
}

struct Decoded {
  char32_t cp;
  std::size_t size;
};

// The code point of the sequence at s[i], or U+FFFD over one byte if it is malformed. Not
// api::utf8_sequence: render may include only render/, and a label's pixels stay as they are.
Decoded decode_at(std::string_view s, std::size_t i) {
  static constexpr unsigned char kLeadBits[] = {0xff, 0x1f, 0x0f, 0x07};
  const auto c = static_cast<unsigned char>(s[i]);
  const int n = continuation_bytes(c);
  if (n < 0 || i + n >= s.size()) return {0xFFFD, 1};
  char32_t cp = c & kLeadBits[n];
  for (int j = 1; j <= n; ++j) {
    const auto d = static_cast<unsigned char>(s[i + j]);
    if ((d >> 6) != 2) return {0xFFFD, 1};
    cp = (cp << 6) | (d & 0x3f);
  }
  if (cp > 0x10FFFF) return {0xFFFD, 1};
  return {cp, static_cast<std::size_t>(n) + 1};
}

}  // namespace

std::u32string decode_utf8(std::string_view s) {
  std::u32string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size();) {
    const Decoded d = decode_at(s, i);
    out.push_back(d.cp);
    i += d.size;
  }
  return out;
}

std::string default_font_file() {
  if (const char* f = std::getenv("TUBEGUARD_FONT"); f && *f) return f;
  return "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
}

GlyphAtlas::GlyphAtlas(const std::string& font_file) : pixels_(std::size_t{kSize} * kSize, 0) {
  FT_Library lib = nullptr;
  if (FT_Init_FreeType(&lib)) throw std::runtime_error("freetype: cannot initialise");
  library_ = lib;
  FT_Face face = nullptr;
  if (FT_New_Face(lib, font_file.c_str(), 0, &face)) {
    FT_Done_FreeType(lib);
    throw std::runtime_error("cannot load font " + font_file +
                             " (install fonts-dejavu-core or set TUBEGUARD_FONT)");
  }
  face_ = face;
  pixels_[std::size_t{kSolidTexel} * kSize + kSolidTexel] = 255;
}

GlyphAtlas::~GlyphAtlas() {
  FT_Done_Face(static_cast<FT_Face>(face_));
  FT_Done_FreeType(static_cast<FT_Library>(library_));
}

void GlyphAtlas::set_size(int pixel_size) {
  if (pixel_size == current_size_) return;
  FT_Set_Pixel_Sizes(static_cast<FT_Face>(face_), 0, static_cast<FT_UInt>(pixel_size));
  current_size_ = pixel_size;
}

float GlyphAtlas::ascender(int pixel_size) {
  set_size(pixel_size);
  return static_cast<float>(static_cast<FT_Face>(face_)->size->metrics.ascender) / 64.0f;
}

const Glyph& GlyphAtlas::glyph(int pixel_size, char32_t code) {
  const auto key = std::make_pair(pixel_size, code);
  if (auto it = glyphs_.find(key); it != glyphs_.end()) return it->second;
  set_size(pixel_size);
  auto* face = static_cast<FT_Face>(face_);
  Glyph g;
  FT_UInt index = FT_Get_Char_Index(face, code);
  if (index == 0) index = FT_Get_Char_Index(face, 0xFFFD);
  // Light hinting keeps the font's shapes and snaps only vertically: crisp baselines, even
  // spacing.
  if (FT_Load_Glyph(face, index, FT_LOAD_TARGET_LIGHT) == 0 &&
      FT_Render_Glyph(face->glyph, FT_RENDER_MODE_NORMAL) == 0) {
    const FT_Bitmap& bm = face->glyph->bitmap;
    g.w = static_cast<int>(bm.width);
    g.h = static_cast<int>(bm.rows);
    g.left = face->glyph->bitmap_left;
    g.top = face->glyph->bitmap_top;
    g.advance = static_cast<float>(face->glyph->advance.x) / 64.0f;
    if (pen_x_ + g.w + 1 > kSize) {
      pen_x_ = 1;
      pen_y_ += row_h_ + 1;
      row_h_ = 0;
    }
    if (g.w > 0 && g.h > 0 && pen_y_ + g.h + 1 <= kSize) {
      g.x = pen_x_;
      g.y = pen_y_;
      for (int r = 0; r < g.h; ++r)
        for (int c = 0; c < g.w; ++c)
          pixels_[std::size_t(g.y + r) * kSize + g.x + c] = bm.buffer[r * bm.pitch + c];
      pen_x_ += g.w + 1;
      row_h_ = std::max(row_h_, g.h);
      dirty_ = true;
    } else {
      g.w = g.h = 0;  // atlas full (never with the sizes a figure uses): draw nothing
    }
  }
  return glyphs_.emplace(key, g).first->second;
}

float GlyphAtlas::width(int pixel_size, std::string_view utf8) {
  float w = 0;
  for (char32_t c : decode_utf8(utf8)) w += glyph(pixel_size, c).advance;
  return w;
}

}  // namespace tubeguard::render
