// KmsSurface: the kiosk's presentation. DRM/KMS through GBM: picks a connected connector and a mode, creates
// a GBM scan-out surface and an EGL window surface (EGL_PLATFORM_GBM_KHR, OpenGL ES 3) on it, and presents
// each frame with eglSwapBuffers + drmModePageFlip. Every wait is bounded: before a new frame is queued the
// previous flip's completion event is awaited with poll() for at most KmsConfig::flip_wait_ns; when it has
// not arrived the new frame is dropped (Status::Timeout, counted) instead of blocking the render thread.
// The GPU side is bounded by the renderer's own fence wait (renderer.hpp).
//
// Not exercised on the development hosts (no DRM in their kernels): the tests cover the start-up failures
// that can be produced anywhere (missing device node, a node that is not a KMS device); the virtual kiosk
// (image/) runs it on a real DRM driver (virtio-gpu) and checks the screen. See render/README.md.
#pragma once

#include <cstdint>
#include <memory>

#include "firmware/base/error_text.hpp"
#include "render/surface.hpp"

namespace render {

struct KmsConfig {
  const char* device = "/dev/dri/card0";
  //! Wanted mode; 0 x 0 takes the connector's preferred mode. A size no mode has falls back to the
  //! preferred mode (reported in modeName()).
  uint32_t width = 800;
  uint32_t height = 480;
  uint32_t refresh_hz = 0;            //!< 0: any refresh rate
  int64_t flip_wait_ns = 34'000'000;  //!< bound on the wait for the previous page flip (two 60 Hz periods)
};

//! The KMS presenter's counters (surface.hpp): flips, flip timeouts, flip errors, mode-set errors.
using KmsCounters = PresentCounters;

class KmsSurface final : public Surface {
 public:
  KmsSurface();
  ~KmsSurface() override;
  KmsSurface(const KmsSurface&) = delete;
  KmsSurface& operator=(const KmsSurface&) = delete;

  //! Opens the DRM device, selects connector, CRTC and mode, creates GBM and EGL objects and makes the
  //! context current. Errors name the device and the failing step: Disconnected (no such device node, or
  //! no connected connector), Unsupported (not a KMS device, no GBM/EGL support), Busy (not DRM master),
  //! IoError (permissions, other errno).
  fw::Status open(const KmsConfig& cfg, fw::ErrorText* err);
  void close();

  uint32_t width() const override { return width_; }
  uint32_t height() const override { return height_; }
  unsigned framebuffer() const override { return 0; }
  fw::Status present(PresentStats* stats, fw::ErrorText* err) override;
  fw::Status readRgb(uint8_t* rgb, std::size_t bytes, fw::ErrorText* err) override;

  const char* modeName() const { return mode_name_; }
  const KmsCounters& counters() const { return counters_; }
  PresentCounters presentCounters() const override { return counters_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  uint32_t width_ = 0, height_ = 0;
  char mode_name_[48] = {};
  KmsCounters counters_{};
};

}  // namespace render
