#include "render/egl_headless.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GLES3/gl3.h>

#include <cstdio>
#include <cstring>

namespace render {

struct HeadlessSurface::Egl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  bool initialised = false;
};

HeadlessSurface::HeadlessSurface() : egl_(std::make_unique<Egl>()) {}
HeadlessSurface::~HeadlessSurface() { close(); }

bool HeadlessSurface::isOpen() const { return egl_->context != EGL_NO_CONTEXT; }

namespace {

bool hasExtension(const char* list, const char* name) {
  if (list == nullptr) return false;
  const std::size_t n = std::strlen(name);
  for (const char* p = list; (p = std::strstr(p, name)) != nullptr; p += n) {
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == 0)) return true;
  }
  return false;
}

}  // namespace

fw::Status HeadlessSurface::open(const HeadlessConfig& cfg, fw::ErrorText* err) {
  close();
  if (cfg.width == 0 || cfg.height == 0 || cfg.width > kMaxSurfaceSide || cfg.height > kMaxSurfaceSide) {
    return fail(err, fw::Status::InvalidArg, "headless surface: size %ux%u is outside 1..%u per side", cfg.width,
                cfg.height, kMaxSurfaceSide);
  }
  const char* client_ext = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!hasExtension(client_ext, "EGL_EXT_platform_base")) {
    return fail(err, fw::Status::Unsupported, "EGL: no EGL_EXT_platform_base (client extensions: %.120s)",
                client_ext ? client_ext : "none");
  }
  if (cfg.egl_platform == EGL_PLATFORM_SURFACELESS_MESA && !hasExtension(client_ext, "EGL_MESA_platform_surfaceless")) {
    return fail(err, fw::Status::Unsupported,
                "EGL: the surfaceless Mesa platform is not offered (is libegl-mesa0 installed?)");
  }
  auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
  if (get_display == nullptr) return fail(err, fw::Status::Unsupported, "EGL: no eglGetPlatformDisplayEXT");
  egl_->display = get_display(static_cast<EGLenum>(cfg.egl_platform), EGL_DEFAULT_DISPLAY, nullptr);
  if (egl_->display == EGL_NO_DISPLAY) {
    const EGLint e = eglGetError();
    return fail(err, fw::Status::Unsupported, "EGL: no display for platform 0x%04X: %s", cfg.egl_platform,
                eglErrorName(e));
  }
  EGLint major = 0, minor = 0;
  if (eglInitialize(egl_->display, &major, &minor) != EGL_TRUE) {
    const EGLint e = eglGetError();
    egl_->display = EGL_NO_DISPLAY;
    return fail(err, fw::Status::NotReady,
                "EGL: eglInitialize on platform 0x%04X failed: %s (no usable Mesa driver: check libgl1-mesa-dri "
                "and LIBGL_DRIVERS_PATH)",
                cfg.egl_platform, eglErrorName(e));
  }
  egl_->initialised = true;
  const char* dpy_ext = eglQueryString(egl_->display, EGL_EXTENSIONS);
  if (!hasExtension(dpy_ext, "EGL_KHR_surfaceless_context")) {
    close();
    return fail(err, fw::Status::Unsupported, "EGL %d.%d: no EGL_KHR_surfaceless_context", major, minor);
  }
  if (eglBindAPI(EGL_OPENGL_ES_API) != EGL_TRUE) {
    const EGLint e = eglGetError();
    close();
    return fail(err, fw::Status::Unsupported, "EGL: eglBindAPI(OpenGL ES) failed: %s", eglErrorName(e));
  }
  const EGLint config_attribs[] = {EGL_SURFACE_TYPE,
                                   EGL_PBUFFER_BIT,
                                   EGL_RENDERABLE_TYPE,
                                   EGL_OPENGL_ES3_BIT,
                                   EGL_RED_SIZE,
                                   8,
                                   EGL_GREEN_SIZE,
                                   8,
                                   EGL_BLUE_SIZE,
                                   8,
                                   EGL_NONE};
  EGLConfig config = nullptr;
  EGLint n_configs = 0;
  if (eglChooseConfig(egl_->display, config_attribs, &config, 1, &n_configs) != EGL_TRUE || n_configs < 1) {
    const EGLint e = eglGetError();
    close();
    return fail(err, fw::Status::Unsupported, "EGL: no RGB888 OpenGL ES 3 config: %s", eglErrorName(e));
  }
  const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 0, EGL_NONE};
  egl_->context = eglCreateContext(egl_->display, config, EGL_NO_CONTEXT, context_attribs);
  if (egl_->context == EGL_NO_CONTEXT) {
    const EGLint e = eglGetError();
    close();
    return fail(err, fw::Status::Unsupported, "EGL: cannot create an OpenGL ES 3.0 context: %s", eglErrorName(e));
  }
  if (eglMakeCurrent(egl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, egl_->context) != EGL_TRUE) {
    const EGLint e = eglGetError();
    close();
    return fail(err, fw::Status::NotReady, "EGL: eglMakeCurrent (surfaceless) failed: %s", eglErrorName(e));
  }
  const char* rn = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  std::snprintf(renderer_name_, sizeof renderer_name_, "%s", rn ? rn : "");

  width_ = cfg.width;
  height_ = cfg.height;
  while (glGetError() != GL_NO_ERROR) {
  }
  glGenRenderbuffers(1, &colour_rb_);
  glBindRenderbuffer(GL_RENDERBUFFER, colour_rb_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, static_cast<GLsizei>(width_), static_cast<GLsizei>(height_));
  glGenRenderbuffers(1, &depth_rb_);
  glBindRenderbuffer(GL_RENDERBUFFER, depth_rb_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, static_cast<GLsizei>(width_),
                        static_cast<GLsizei>(height_));
  glGenFramebuffers(1, &fbo_);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour_rb_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_rb_);
  const GLenum fb_status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  const GLenum gl_err = glGetError();
  if (fb_status != GL_FRAMEBUFFER_COMPLETE || gl_err != GL_NO_ERROR) {
    close();
    return fail(err, fw::Status::IoError, "GL: offscreen framebuffer %ux%u incomplete (status 0x%04X, %s)", cfg.width,
                cfg.height, fb_status, glErrorName(gl_err));
  }
  rgba_ = std::make_unique<uint8_t[]>(std::size_t{width_} * height_ * 4);
  return fw::Status::Ok;
}

void HeadlessSurface::close() {
  if (egl_->context != EGL_NO_CONTEXT) {
    if (fbo_) glDeleteFramebuffers(1, &fbo_);
    if (colour_rb_) glDeleteRenderbuffers(1, &colour_rb_);
    if (depth_rb_) glDeleteRenderbuffers(1, &depth_rb_);
    eglMakeCurrent(egl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(egl_->display, egl_->context);
    egl_->context = EGL_NO_CONTEXT;
  }
  fbo_ = colour_rb_ = depth_rb_ = 0;
  if (egl_->initialised) {
    eglTerminate(egl_->display);
    eglReleaseThread();
    egl_->initialised = false;
  }
  egl_->display = EGL_NO_DISPLAY;
  width_ = height_ = 0;
  rgba_.reset();
  renderer_name_[0] = 0;
}

fw::Status HeadlessSurface::present(PresentStats* stats, fw::ErrorText* /*err*/) {
  if (stats != nullptr) *stats = PresentStats{};
  if (!isOpen()) return fw::Status::NotReady;
  glFlush();
  return fw::Status::Ok;
}

fw::Status HeadlessSurface::readRgb(uint8_t* rgb, std::size_t bytes, fw::ErrorText* err) {
  if (!isOpen()) return fail(err, fw::Status::NotReady, "headless surface: not open");
  const std::size_t w = width_, h = height_;
  if (rgb == nullptr || bytes < 3 * w * h) {
    return fail(err, fw::Status::InvalidArg, "headless surface: readback buffer of %zu bytes, %zu needed", bytes,
                3 * w * h);
  }
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, static_cast<GLsizei>(w), static_cast<GLsizei>(h), GL_RGBA, GL_UNSIGNED_BYTE, rgba_.get());
  const GLenum e = glGetError();
  if (e != GL_NO_ERROR) return fail(err, fw::Status::IoError, "GL: glReadPixels failed: %s", glErrorName(e));
  // GL rows run bottom to top; images run top to bottom.
  for (std::size_t y = 0; y < h; ++y) {
    const uint8_t* src = rgba_.get() + (h - 1 - y) * w * 4;
    uint8_t* dst = rgb + y * w * 3;
    for (std::size_t x = 0; x < w; ++x) {
      dst[3 * x + 0] = src[4 * x + 0];
      dst[3 * x + 1] = src[4 * x + 1];
      dst[3 * x + 2] = src[4 * x + 2];
    }
  }
  return fw::Status::Ok;
}

}  // namespace render
