// HeadlessSurface: an OpenGL ES 3 context on Mesa's surfaceless EGL platform (EGL_MESA_platform_surfaceless;
// llvmpipe when there is no GPU), drawing into an offscreen framebuffer object (RGBA8 colour, 24-bit depth)
// that glReadPixels reads back. No display, no /dev/dri. Everything is created in open(); readRgb() uses a
// buffer reserved there, so the per-frame path makes no heap allocation in this code.
#pragma once

#include <cstdint>
#include <memory>

#include "firmware/base/error_text.hpp"
#include "render/surface.hpp"

namespace render {

struct HeadlessConfig {
  uint32_t width = 800;
  uint32_t height = 480;
  //! The EGL platform enum passed to eglGetPlatformDisplayEXT (EGL_PLATFORM_SURFACELESS_MESA = 0x31DD).
  //! Another value is accepted for a build whose Mesa offers e.g. EGL_PLATFORM_DEVICE_EXT (0x313F).
  int egl_platform = 0x31DD;
};

//! Largest side of an offscreen surface.
inline constexpr uint32_t kMaxSurfaceSide = 8192;

class HeadlessSurface final : public Surface {
 public:
  HeadlessSurface();
  ~HeadlessSurface() override;
  HeadlessSurface(const HeadlessSurface&) = delete;
  HeadlessSurface& operator=(const HeadlessSurface&) = delete;

  //! Creates the EGL display, context and FBO and makes the context current on this thread. On failure
  //! `err` says which step failed and the EGL/GL error, everything created so far is released, and the
  //! Status is Unsupported (no such platform/extension), NotReady (EGL/driver could not initialise),
  //! InvalidArg (bad size) or IoError (GL object creation failed).
  fw::Status open(const HeadlessConfig& cfg, fw::ErrorText* err);
  void close();
  bool isOpen() const;

  uint32_t width() const override { return width_; }
  uint32_t height() const override { return height_; }
  unsigned framebuffer() const override { return fbo_; }
  fw::Status present(PresentStats* stats, fw::ErrorText* err) override;
  fw::Status readRgb(uint8_t* rgb, std::size_t bytes, fw::ErrorText* err) override;

  //! The GL_RENDERER string (e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"), empty before open().
  const char* rendererName() const { return renderer_name_; }

 private:
  struct Egl;
  std::unique_ptr<Egl> egl_;
  uint32_t width_ = 0, height_ = 0;
  unsigned fbo_ = 0, colour_rb_ = 0, depth_rb_ = 0;
  std::unique_ptr<uint8_t[]> rgba_;  // readback buffer, reserved in open()
  char renderer_name_[96] = {};
};

}  // namespace render
