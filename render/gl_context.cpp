// A figure is one program, one blend state and a few scissored draws of indexed triangles,
// whatever its size: llvmpipe then builds one fragment and one setup variant, and anti-aliasing
// comes from the coverage each fragment computes, not from multisampling.
#define GL_GLEXT_PROTOTYPES 1
#include "render/gl_context.hpp"

#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <string>

namespace tubeguard::render {
namespace {

// Image y runs down and so do framebuffer rows here: row 0 is the top, read back as it is.
const char* kVertex = R"(#version 330 core
layout(location = 0) in vec2 pos;
layout(location = 1) in vec4 box;
layout(location = 2) in vec2 uv;
layout(location = 3) in vec4 col;
uniform vec4 transform;
out vec4 f_box;
out vec2 f_uv;
out vec4 f_col;
void main() {
  f_box = box;
  f_uv = uv;
  f_col = col;
  gl_Position = vec4(pos * transform.xy + transform.zw, 0.0, 1.0);
}
)";

// Coverage of the pixel by the shape's box (Vertex::bu..hv), one axis at a time, times the
// atlas texel: a glyph's coverage, or the atlas's opaque texel for shapes.
const char* kFragment = R"(#version 330 core
in vec4 f_box;
in vec2 f_uv;
in vec4 f_col;
uniform sampler2D atlas;
out vec4 out_col;
void main() {
  vec2 c = clamp(min(f_box.zw + 0.5 - abs(f_box.xy), 2.0 * f_box.zw), 0.0, 1.0);
  out_col = vec4(f_col.rgb, f_col.a * c.x * c.y * texture(atlas, f_uv).r);
}
)";

GLuint compile(GLenum type, const char* src) {
  const GLuint sh = glCreateShader(type);
  glShaderSource(sh, 1, &src, nullptr);
  glCompileShader(sh);
  GLint ok = 0;
  glGetShaderiv(sh, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[1024] = {};
    glGetShaderInfoLog(sh, sizeof log, nullptr, log);
    glDeleteShader(sh);
    throw std::runtime_error(std::string("render: shader: ") + log);
  }
  return sh;
}

GLuint link(const char* vertex, const char* fragment) {
  const GLuint vs = compile(GL_VERTEX_SHADER, vertex);
  GLuint fs = 0;
  try {
    fs = compile(GL_FRAGMENT_SHADER, fragment);
  } catch (...) {
    glDeleteShader(vs);
    throw;
  }
  const GLuint program = glCreateProgram();
  glAttachShader(program, vs);
  glAttachShader(program, fs);
  glLinkProgram(program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (!ok) {
    glDeleteProgram(program);
    throw std::runtime_error("render: cannot link a shader program");
  }
  return program;
}

// A byte offset into the bound vertex buffer, as the pointer glVertexAttribPointer takes.
const void* buffer_offset(std::size_t bytes) {
  // NOLINTNEXTLINE(performance-no-int-to-ptr): GL passes buffer offsets as pointers.
  return reinterpret_cast<const void*>(bytes);
}

}  // namespace

GlContext::GlContext() {
  static const int attribs[] = {OSMESA_FORMAT,
                                OSMESA_RGBA,
                                OSMESA_DEPTH_BITS,
                                0,
                                OSMESA_STENCIL_BITS,
                                0,
                                OSMESA_ACCUM_BITS,
                                0,
                                OSMESA_PROFILE,
                                OSMESA_CORE_PROFILE,
                                OSMESA_CONTEXT_MAJOR_VERSION,
                                3,
                                OSMESA_CONTEXT_MINOR_VERSION,
                                3,
                                0};
  ctx_ = OSMesaCreateContextAttribs(attribs, nullptr);
  if (!ctx_) throw std::runtime_error("render: cannot create an OSMesa OpenGL 3.3 context");
  // A constructor that throws runs no destructor: what was made so far is released here.
  try {
    setup();
    warm_up();
  } catch (...) {
    release();
    throw;
  }
  // Not left current: the context may be made on one thread and drawn with on another.
  OSMesaMakeCurrent(nullptr, nullptr, GL_UNSIGNED_BYTE, 0, 0);
}

// Must not throw: when the context cannot be made current its objects are not deleted one by
// one, and destroying the context frees them anyway.
GlContext::~GlContext() { release(); }

void GlContext::release() noexcept {
  if (!ctx_) return;
  if (OSMesaMakeCurrent(ctx_, dummy_.data(), GL_UNSIGNED_BYTE, 64, 64)) {
    delete_framebuffer();
    glDeleteTextures(1, &texture_);
    glDeleteBuffers(1, &vbo_);
    glDeleteBuffers(1, &ibo_);
    glDeleteVertexArrays(1, &vao_);
    glDeleteProgram(program_);
    OSMesaMakeCurrent(nullptr, nullptr, GL_UNSIGNED_BYTE, 0, 0);
  }
  OSMesaDestroyContext(ctx_);
  ctx_ = nullptr;
}

void GlContext::setup() {
  make_current();
  program_ = link(kVertex, kFragment);
  transform_ = glGetUniformLocation(program_, "transform");
  atlas_ = glGetUniformLocation(program_, "atlas");
  glUseProgram(program_);
  glUniform1i(atlas_, 0);

  glGenVertexArrays(1, &vao_);
  glBindVertexArray(vao_);
  glGenBuffers(1, &vbo_);
  glBindBuffer(GL_ARRAY_BUFFER, vbo_);
  glGenBuffers(1, &ibo_);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo_);  // part of the vertex array's state
  glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, sizeof(Vertex), nullptr);
  glVertexAttribPointer(1, 4, GL_FLOAT, GL_FALSE, sizeof(Vertex),
                        buffer_offset(offsetof(Vertex, bu)));
  glVertexAttribPointer(2, 2, GL_FLOAT, GL_FALSE, sizeof(Vertex),
                        buffer_offset(offsetof(Vertex, s)));
  glVertexAttribPointer(3, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(Vertex),
                        buffer_offset(offsetof(Vertex, r)));
  for (GLuint i = 0; i < 4; ++i) glEnableVertexAttribArray(i);

  glGenTextures(1, &texture_);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, texture_);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_R8, GlyphAtlas::kSize, GlyphAtlas::kSize, 0, GL_RED,
               GL_UNSIGNED_BYTE, nullptr);

  // The only state there is: everything blends by its coverage, everything is scissored
  // (to the whole image when unclipped), nothing is tested.
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_DITHER);
  glEnable(GL_BLEND);
  // Alpha accumulates as coverage so the image stays opaque wherever the background is.
  glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
  glEnable(GL_SCISSOR_TEST);
}

// One small triangle drawn in the state every figure is drawn in, so that llvmpipe compiles
// (or loads from its cache) the shader variants of that state now rather than during the first
// figure: a caller can make the renderer while it still reads its data.
void GlContext::warm_up() {
  constexpr int kSide = 64;
  begin(kSide, kSide, {1, 1, 1, 1});
  glBindVertexArray(vao_);
  glBindBuffer(GL_ARRAY_BUFFER, vbo_);
  const float solid = (GlyphAtlas::kSolidTexel + 0.5f) / GlyphAtlas::kSize;
  const Vertex v[3] = {{8, 8, -2, -2, 1, 1, solid, solid, 0, 0, 0, 255},
                       {12, 8, 2, -2, 1, 1, solid, solid, 0, 0, 0, 255},
                       {12, 12, 2, 2, 1, 1, solid, solid, 0, 0, 0, 255}};
  const std::uint32_t ix[3] = {0, 1, 2};
  glBufferData(GL_ARRAY_BUFFER, sizeof v, v, GL_STREAM_DRAW);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, sizeof ix, ix, GL_STREAM_DRAW);
  glDrawElements(GL_TRIANGLES, 3, GL_UNSIGNED_INT, nullptr);
  glFinish();
  if (glGetError() != GL_NO_ERROR) throw std::runtime_error("render: OpenGL error");
}

void GlContext::make_current() {
  if (!OSMesaMakeCurrent(ctx_, dummy_.data(), GL_UNSIGNED_BYTE, 64, 64))
    throw std::runtime_error("render: cannot make the OSMesa context current");
}

void GlContext::framebuffer(int w, int h) {
  if (w == fb_w_ && h == fb_h_) return;
  delete_framebuffer();
  fb_w_ = fb_h_ = 0;  // until it is complete
  glGenRenderbuffers(1, &rb_);
  glBindRenderbuffer(GL_RENDERBUFFER, rb_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, w, h);
  glGenFramebuffers(1, &fbo_);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, rb_);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    throw std::runtime_error("render: framebuffer incomplete");
  fb_w_ = w, fb_h_ = h;
}

// Deleting the name 0 is ignored, so this is safe before any framebuffer exists.
void GlContext::delete_framebuffer() noexcept {
  glDeleteFramebuffers(1, &fbo_);
  glDeleteRenderbuffers(1, &rb_);
  fbo_ = rb_ = 0;
}

void GlContext::draw(const Canvas& canvas, GlyphAtlas& atlas, int w, int h, Color background) {
  begin(w, h, background);
  upload(atlas);
  glBindVertexArray(vao_);
  glBindBuffer(GL_ARRAY_BUFFER, vbo_);
  const auto& v = canvas.vertices();
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(v.size() * sizeof(Vertex)), v.data(),
               GL_STREAM_DRAW);
  const auto& ix = canvas.indices();
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(ix.size() * sizeof(std::uint32_t)),
               ix.data(), GL_STREAM_DRAW);
  batches(canvas, w, h);
  glFinish();
}

// The context current, the framebuffer w x h and cleared, the pixel transform set.
void GlContext::begin(int w, int h, Color background) {
  make_current();
  framebuffer(w, h);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glViewport(0, 0, w, h);
  glScissor(0, 0, w, h);
  glClearColor(background.r, background.g, background.b, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  glUseProgram(program_);
  glUniform4f(transform_, 2.0f / float(w), 2.0f / float(h), -1.0f, -1.0f);
}

// The atlas texture, re-sent only when glyphs were added since.
void GlContext::upload(GlyphAtlas& atlas) {
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, texture_);
  if (!atlas.dirty()) return;
  glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, GlyphAtlas::kSize, GlyphAtlas::kSize, GL_RED,
                  GL_UNSIGNED_BYTE, atlas.pixels().data());
  atlas.clear_dirty();
}

// One draw per scissor rectangle; the scissor is always on, so no batch changes other state.
void GlContext::batches(const Canvas& canvas, int w, int h) {
  for (const Canvas::Batch& b : canvas.batches()) {
    if (b.clipped) {
      const int x0 = static_cast<int>(std::floor(b.clip.x0));
      const int y0 = static_cast<int>(std::floor(b.clip.y0));
      const int cw = static_cast<int>(std::ceil(b.clip.x1)) - x0;
      const int ch = static_cast<int>(std::ceil(b.clip.y1)) - y0;
      glScissor(x0, y0, std::max(cw, 0), std::max(ch, 0));
    } else {
      glScissor(0, 0, w, h);
    }
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(b.count), GL_UNSIGNED_INT,
                   buffer_offset(b.first * sizeof(std::uint32_t)));
  }
}

Image GlContext::read(int w, int h) {
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
  Image img;
  img.width = w;
  img.height = h;
  img.rgb.resize(std::size_t(w) * h * 3);
  // RGBA is the renderbuffer's own layout, which OpenGL copies without converting. A band of
  // rows at a time through a small buffer, so that the image is the only full-size copy: every
  // page a process touches first costs it a fault, about as much as the copy itself.
  const int band = std::max(1, (256 << 10) / (w * 4));
  band_.resize(std::size_t(w) * band * 4);
  for (int y0 = 0; y0 < h; y0 += band) {
    const int rows = std::min(band, h - y0);
    glReadPixels(0, y0, w, rows, GL_RGBA, GL_UNSIGNED_BYTE, band_.data());
    const std::uint8_t* src = band_.data();
    std::uint8_t* dst = img.rgb.data() + std::size_t(y0) * w * 3;
    for (std::size_t i = 0, n = std::size_t(w) * rows; i < n; ++i, src += 4, dst += 3)
      dst[0] = src[0], dst[1] = src[1], dst[2] = src[2];
  }
  if (glGetError() != GL_NO_ERROR) throw std::runtime_error("render: OpenGL error");
  return img;
}

}  // namespace tubeguard::render
