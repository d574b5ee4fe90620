// Tests of the PNG codec (render/render.hpp): lossless round trips, text chunks, deterministic
// bytes, and corrupt or truncated input refused with std::runtime_error rather than a crash.
#include <png.h>

#include <gtest/gtest.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "render/render.hpp"

namespace tubeguard::render {
namespace {

const std::string kSignature("\x89PNG\r\n\x1a\n", 8);

// A gradient with some structure, of an awkward size (odd width: no row padding to hide in).
Image Gradient(int w = 67, int h = 41) {
  Image img;
  img.width = w;
  img.height = h;
  img.rgb.resize(std::size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      std::uint8_t* p = &img.rgb[(std::size_t(y) * w + x) * 3];
      p[0] = static_cast<std::uint8_t>(x * 255 / (w - 1));
      p[1] = static_cast<std::uint8_t>(y * 255 / (h - 1));
      p[2] = static_cast<std::uint8_t>((x * 7 + y * 13) & 0xff);
    }
  return img;
}

std::uint32_t BigEndian(const std::string& s, std::size_t at) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < 4; ++i) v = (v << 8) | static_cast<unsigned char>(s.at(at + i));
  return v;
}

// Offset of the first chunk of `type` (its length field), or npos.
std::size_t Chunk(const std::string& png, const char* type) {
  for (std::size_t at = 8; at + 8 <= png.size();) {
    if (png.compare(at + 4, 4, type) == 0) return at;
    at += 12 + BigEndian(png, at);
  }
  return std::string::npos;
}

// A PNG in another format than tubeguard writes, through libpng's simplified API.
std::string WriteWithLibpng(std::uint32_t format, int w, int h,
                            const std::vector<std::uint8_t>& pixels) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  image.width = static_cast<png_uint_32>(w);
  image.height = static_cast<png_uint_32>(h);
  image.format = format;
  png_alloc_size_t size = 0;
  if (!png_image_write_to_memory(&image, nullptr, &size, 0, pixels.data(), 0, nullptr)) return {};
  std::string out(size, '\0');
  if (!png_image_write_to_memory(&image, out.data(), &size, 0, pixels.data(), 0, nullptr))
    return {};
  out.resize(size);
  return out;
}

std::string ErrorOf(std::string_view bytes) {
  try {
    decode_png(bytes);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(Png, DecodingAnEncodedImageGivesItBack) {
  const Image img = Gradient();
  const DecodedPng d = decode_png(encode_png(img));
  EXPECT_EQ(d.image.width, img.width);
  EXPECT_EQ(d.image.height, img.height);
  EXPECT_TRUE(d.image.rgb == img.rgb) << "expected a lossless round trip";
  EXPECT_TRUE(d.text.empty()) << "expected no text chunks when none were given";
}

TEST(Png, StartsWithTheSignatureAndTheHeaderHoldsTheSize) {
  const std::string png = encode_png(Gradient(67, 41));
  ASSERT_GE(png.size(), 33u);
  EXPECT_EQ(png.substr(0, 8), kSignature);
  EXPECT_EQ(png.substr(12, 4), "IHDR") << "expected IHDR first";
  EXPECT_EQ(BigEndian(png, 16), 67u) << "expected the width in IHDR";
  EXPECT_EQ(BigEndian(png, 20), 41u) << "expected the height in IHDR";
  EXPECT_EQ(png[24], 8) << "expected 8 bits a channel";
  EXPECT_EQ(png[25], 2) << "expected colour type 2 (RGB)";
  EXPECT_EQ(png.substr(png.size() - 8, 4), "IEND") << "expected IEND last";
}

TEST(Png, TextChunksRoundTrip) {
  const std::vector<PngText> text = {
      {"Title", "Fig. 3 \xe2\x80\x94 tube"}, {"Software", "tubeguard 0.1.0"}, {"Scenario", ""}};
  const DecodedPng d = decode_png(encode_png(Gradient(), text));
  ASSERT_EQ(d.text.size(), text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    EXPECT_EQ(d.text[i].key, text[i].key);
    EXPECT_EQ(d.text[i].value, text[i].value) << "key " << text[i].key;
  }
}

TEST(Png, Utf8TextGoesInAnInternationalChunk) {
  // tEXt is Latin-1 by the PNG specification; UTF-8 belongs in iTXt.
  const std::string png = encode_png(Gradient(), {{"Title", "\xce\xb5-sweep"}, {"Software", "x"}});
  EXPECT_NE(png.find("iTXt"), std::string::npos) << "expected an iTXt chunk for UTF-8 text";
  EXPECT_NE(png.find("tEXt"), std::string::npos) << "expected plain ASCII to stay in tEXt";
}

TEST(Png, EncodingIsDeterministicAndCarriesNoTime) {
  const Image img = Gradient();
  const std::string a = encode_png(img, {{"Title", "x"}}), b = encode_png(img, {{"Title", "x"}});
  EXPECT_TRUE(a == b) << "expected identical bytes for identical input";
  EXPECT_EQ(Chunk(a, "tIME"), std::string::npos) << "expected no tIME chunk";
  EXPECT_NE(Chunk(a, "tEXt"), std::string::npos) << "expected the title as a tEXt chunk";
}

TEST(Png, ImageWithoutPixelsIsRefused) {
  Image empty;
  EXPECT_THROW(encode_png(empty), std::runtime_error);
  Image short_rgb = Gradient(10, 10);
  short_rgb.rgb.pop_back();
  EXPECT_THROW(encode_png(short_rgb), std::runtime_error)
      << "expected a pixel buffer of the wrong size to be refused";
}

TEST(Png, NotAPngIsRefused) {
  EXPECT_NE(ErrorOf(""), "");
  EXPECT_NE(ErrorOf("hello, world"), "");
  EXPECT_NE(ErrorOf(kSignature.substr(0, 7)), "") << "expected a partial signature refused";
  const std::string jpeg("\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01\x01\x00", 14);
  EXPECT_NE(ErrorOf(jpeg), "");
}

TEST(Png, TruncatedPngIsRefused) {
  const std::string png = encode_png(Gradient(), {{"Title", "truncated"}});
  for (std::size_t keep : {std::size_t(8), std::size_t(20), std::size_t(33), png.size() / 2,
                           png.size() - 13, png.size() - 1}) {
    const std::string error = ErrorOf(std::string_view(png).substr(0, keep));
    EXPECT_NE(error, "") << "expected the first " << keep << " of " << png.size()
                         << " bytes to be refused";
  }
}

TEST(Png, CorruptChunksAreRefused) {
  const std::string png = encode_png(Gradient());
  std::string bad_header = png;
  bad_header[17] ^= 0x40;  // IHDR width, CRC no longer matches
  EXPECT_NE(ErrorOf(bad_header), "") << "expected a corrupt IHDR to be refused";

  const std::size_t idat = Chunk(png, "IDAT");
  ASSERT_NE(idat, std::string::npos);
  std::string bad_data = png;
  bad_data[idat + 8 + BigEndian(png, idat) / 2] ^= 0x5a;
  EXPECT_NE(ErrorOf(bad_data), "") << "expected corrupt image data to be refused";

  std::string bad_length = png;
  bad_length[idat] = '\x7f';  // an IDAT claiming 2 GB
  EXPECT_NE(ErrorOf(bad_length), "");
}

TEST(Png, RgbaIsReadWithoutItsAlpha) {
  std::vector<std::uint8_t> rgba;
  for (int i = 0; i < 6; ++i) rgba.insert(rgba.end(), {std::uint8_t(10 * i), 20, 30, 128});
  const std::string png = WriteWithLibpng(PNG_FORMAT_RGBA, 3, 2, rgba);
  ASSERT_FALSE(png.empty()) << "libpng could not write the test image";
  const DecodedPng d = decode_png(png);
  EXPECT_EQ(d.image.width, 3);
  EXPECT_EQ(d.image.height, 2);
  const std::vector<std::uint8_t> rgb = {0,  20, 30, 10, 20, 30, 20, 20, 30,
                                         30, 20, 30, 40, 20, 30, 50, 20, 30};
  EXPECT_EQ(d.image.rgb, rgb);
}

TEST(Png, OtherFormatsAreRefused) {
  const std::string grey = WriteWithLibpng(PNG_FORMAT_GRAY, 4, 4, std::vector<std::uint8_t>(16, 7));
  ASSERT_FALSE(grey.empty());
  EXPECT_NE(ErrorOf(grey), "") << "expected a greyscale PNG to be refused";
  const std::vector<std::uint8_t> wide(4 * 4 * 3 * 2, 1);
  const std::string sixteen = WriteWithLibpng(PNG_FORMAT_RGB | PNG_FORMAT_FLAG_LINEAR, 4, 4, wide);
  ASSERT_FALSE(sixteen.empty());
  EXPECT_NE(ErrorOf(sixteen), "") << "expected a 16-bit PNG to be refused";
}

// An Adam7-interlaced RGB PNG of `img`, through libpng's full API.
std::string Interlaced(const Image& img) {
  std::string out;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  png_set_write_fn(
      png, &out,
      [](png_structp p, png_bytep data, png_size_t n) {
        static_cast<std::string*>(png_get_io_ptr(p))->append(reinterpret_cast<char*>(data), n);
      },
      nullptr);
  png_set_IHDR(png, info, img.width, img.height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_ADAM7,
               PNG_COMPRESSION_TYPE_BASE, PNG_FILTER_TYPE_BASE);
  png_write_info(png, info);
  std::vector<png_bytep> rows(img.height);
  for (int y = 0; y < img.height; ++y) rows[y] = const_cast<png_bytep>(img.pixel(0, y));
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return out;
}

// Bug: decode_png reads an interlaced PNG row by row without png_set_interlace_handling, so it
// returns scrambled pixels (and no error) for a valid 8-bit RGB file, which render.hpp says it
// decodes.
TEST(Png, InterlacedPngDecodesToTheSamePixels) {
  const Image img = Gradient(16, 16);
  DecodedPng d;
  try {
    d = decode_png(Interlaced(img));
  } catch (const std::runtime_error& e) {
    SUCCEED() << "refused: " << e.what();  // refusing it would be fine too
    return;
  }
  EXPECT_TRUE(d.image.rgb == img.rgb) << "expected the pixels that were written";
}

TEST(Png, ARandomByteFlipNeverCrashes) {
  // Whatever byte is damaged, decoding either throws std::runtime_error or gives an image of
  // the right size (a flipped bit in an ancillary chunk's text, say).
  const std::string png = encode_png(Gradient(31, 17), {{"Title", "flip"}});
  for (std::size_t at = 8; at < png.size(); at += 7) {
    std::string bad = png;
    bad[at] ^= 0x24;
    try {
      const DecodedPng d = decode_png(bad);
      EXPECT_EQ(d.image.rgb.size(), std::size_t(d.image.width) * d.image.height * 3) << at;
    } catch (const std::runtime_error&) {
    }
  }
}

}  // namespace
}  // namespace tubeguard::render
