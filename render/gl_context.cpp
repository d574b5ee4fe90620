// Every primitive is a triangle with a colour, so a figure is two draw programs (solid, glyph)
// and a few scissored batches, whatever its size.
#define GL_GLEXT_PROTOTYPES 1
#include "render/gl_context.hpp"

#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <stdexcept>
#include <string>

namespace tubeguard::render {
namespace {

const char* kVertex = R"(#version 330 core
layout(location = 0) in vec2 pos;
layout(location = 1) in vec2 uv;
layout(location = 2) in vec4 col;
uniform vec2 size;
out vec2 f_uv;
out vec4 f_col;
void main() {
  f_uv = uv;
  f_col = col;
  gl_Position = vec4(pos.x / size.x * 2.0 - 1.0, 1.0 - pos.y / size.y * 2.0, 0.0, 1.0);
}
)";

// Solid geometry has a program without texturing: llvmpipe would otherwise sample the atlas
// for every fragment of every fill, which dominated the drawing time.
const char* kSolidFragment = R"(#version 330 core
in vec2 f_uv;
in vec4 f_col;
out vec4 out_col;
void main() { out_col = f_col; }
)";

const char* kGlyphFragment = R"(#version 330 core
in vec2 f_uv;
in vec4 f_col;
uniform sampler2D atlas;
out vec4 out_col;
void main() { out_col = vec4(f_col.rgb, f_col.a * texture(atlas, f_uv).r); }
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

GLuint renderbuffer(int samples, int w, int h) {
  GLuint rb = 0;
  glGenRenderbuffers(1, &rb);
  glBindRenderbuffer(GL_RENDERBUFFER, rb);
  if (samples > 0) {
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_RGBA8, w, h);
  } else {
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, w, h);
  }
  return rb;
}

// A framebuffer with `rb` as its colour, left bound.
GLuint framebuffer(GLuint rb, const char* what) {
  GLuint fbo = 0;
  glGenFramebuffers(1, &fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, rb);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    throw std::runtime_error(std::string("render: ") + what + " incomplete");
  return fbo;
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
  } catch (...) {
    release();
    throw;
  }
}

// Must not throw: when the context cannot be made current its objects are not deleted one by
// one, and destroying the context frees them anyway.
GlContext::~GlContext() { release(); }

void GlContext::release() noexcept {
  if (!ctx_) return;
  if (OSMesaMakeCurrent(ctx_, dummy_.data(), GL_UNSIGNED_BYTE, 64, 64)) {
    delete_framebuffers();
    glDeleteTextures(1, &texture_);
    glDeleteBuffers(1, &vbo_);
    glDeleteVertexArrays(1, &vao_);
    glDeleteProgram(solid_);
    glDeleteProgram(glyph_);
    OSMesaMakeCurrent(nullptr, nullptr, GL_UNSIGNED_BYTE, 0, 0);
  }
  OSMesaDestroyContext(ctx_);
  ctx_ = nullptr;
}

void GlContext::setup() {
  make_current();
  solid_ = link(kVertex, kSolidFragment);
  glyph_ = link(kVertex, kGlyphFragment);
  solid_size_ = glGetUniformLocation(solid_, "size");
  glyph_size_ = glGetUniformLocation(glyph_, "size");
  glyph_atlas_ = glGetUniformLocation(glyph_, "atlas");

  glGenVertexArrays(1, &vao_);
  glBindVertexArray(vao_);
  glGenBuffers(1, &vbo_);
  glBindBuffer(GL_ARRAY_BUFFER, vbo_);
  glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, sizeof(Vertex), nullptr);
  glVertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, sizeof(Vertex),
                        buffer_offset(offsetof(Vertex, u)));
  glVertexAttribPointer(2, 4, GL_FLOAT, GL_FALSE, sizeof(Vertex),
                        buffer_offset(offsetof(Vertex, r)));
  for (GLuint i = 0; i < 3; ++i) glEnableVertexAttribArray(i);

  glGenTextures(1, &texture_);
  glBindTexture(GL_TEXTURE_2D, texture_);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_R8, GlyphAtlas::kSize, GlyphAtlas::kSize, 0, GL_RED,
               GL_UNSIGNED_BYTE, nullptr);
  GLint max_samples = 0;
  glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
  samples_ = std::clamp(max_samples, 1, 4);  // llvmpipe: 8x fails, 4x is the sweet spot
}

void GlContext::make_current() {
  if (!OSMesaMakeCurrent(ctx_, dummy_.data(), GL_UNSIGNED_BYTE, 64, 64))
    throw std::runtime_error("render: cannot make the OSMesa context current");
}

void GlContext::framebuffers(int w, int h) {
  if (w == fb_w_ && h == fb_h_) return;
  delete_framebuffers();
  fb_w_ = fb_h_ = 0;  // until both are complete
  msaa_rb_ = renderbuffer(samples_, w, h);
  msaa_fbo_ = framebuffer(msaa_rb_, "multisampled framebuffer");
  out_rb_ = renderbuffer(0, w, h);
  out_fbo_ = framebuffer(out_rb_, "framebuffer");
  fb_w_ = w, fb_h_ = h;
}

// Deleting the name 0 is ignored, so this is safe before any framebuffer exists.
void GlContext::delete_framebuffers() noexcept {
  glDeleteFramebuffers(1, &msaa_fbo_);
  glDeleteFramebuffers(1, &out_fbo_);
  glDeleteRenderbuffers(1, &msaa_rb_);
  glDeleteRenderbuffers(1, &out_rb_);
  msaa_fbo_ = out_fbo_ = msaa_rb_ = out_rb_ = 0;
}

void GlContext::draw(const Canvas& canvas, GlyphAtlas& atlas, int w, int h, Color background) {
  begin(w, h, background);
  upload(atlas);
  glBindVertexArray(vao_);
  glBindBuffer(GL_ARRAY_BUFFER, vbo_);
  const auto& v = canvas.vertices();
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(v.size() * sizeof(Vertex)), v.data(),
               GL_STREAM_DRAW);
  batches(canvas, h);
  glFinish();
}

// The context current, the framebuffer w x h and cleared, the programs' uniforms set.
void GlContext::begin(int w, int h, Color background) {
  make_current();
  framebuffers(w, h);
  glBindFramebuffer(GL_FRAMEBUFFER, msaa_fbo_);
  glViewport(0, 0, w, h);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);  // on for glyph batches only: every fill is opaque
  // Alpha accumulates as coverage so the resolved image is opaque wherever the background is.
  glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
  glClearColor(background.r, background.g, background.b, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  glUseProgram(glyph_);
  glUniform2f(glyph_size_, float(w), float(h));
  glUniform1i(glyph_atlas_, 0);
  glUseProgram(solid_);
  glUniform2f(solid_size_, float(w), float(h));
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

// Starts with the solid program bound (begin()); switches program and blending per batch.
void GlContext::batches(const Canvas& canvas, int h) {
  bool glyph_program = false;
  for (const Canvas::Batch& b : canvas.batches()) {
    if (b.glyph != glyph_program) {
      glUseProgram(b.glyph ? glyph_ : solid_);
      if (b.glyph) {
        glEnable(GL_BLEND);
      } else {
        glDisable(GL_BLEND);
      }
      glyph_program = b.glyph;
    }
    if (b.clipped) {
      glEnable(GL_SCISSOR_TEST);
      const int x0 = static_cast<int>(std::floor(b.clip.x0));
      const int y1 = static_cast<int>(std::ceil(b.clip.y1));
      const int cw = static_cast<int>(std::ceil(b.clip.x1)) - x0;
      const int ch = y1 - static_cast<int>(std::floor(b.clip.y0));
      glScissor(x0, h - y1, std::max(cw, 0), std::max(ch, 0));
    } else {
      glDisable(GL_SCISSOR_TEST);
    }
    glDrawArrays(GL_TRIANGLES, static_cast<GLint>(b.first), static_cast<GLsizei>(b.count));
  }
  glDisable(GL_SCISSOR_TEST);
}

Image GlContext::read(int w, int h) {
  glBindFramebuffer(GL_READ_FRAMEBUFFER, msaa_fbo_);
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, out_fbo_);
  glBlitFramebuffer(0, 0, w, h, 0, 0, w, h, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, out_fbo_);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  // Read as RGB straight into the image, then put the rows top down (GL's run bottom up).
  Image img;
  img.width = w;
  img.height = h;
  img.rgb.resize(std::size_t(w) * h * 3);
  glReadPixels(0, 0, w, h, GL_RGB, GL_UNSIGNED_BYTE, img.rgb.data());
  if (glGetError() != GL_NO_ERROR) throw std::runtime_error("render: OpenGL error");
  const std::size_t row = std::size_t(w) * 3;
  row_.resize(row);
  for (int y = 0; y < h / 2; ++y) {
    std::uint8_t* a = img.rgb.data() + y * row;
    std::uint8_t* b = img.rgb.data() + (h - 1 - y) * row;
    std::memcpy(row_.data(), a, row);
    std::memcpy(a, b, row);
    std::memcpy(b, row_.data(), row);
  }
  return img;
}

}  // namespace tubeguard::render
