// The presentation seam. The renderer draws each finished frame into the framebuffer a Surface names and
// then calls present(); what happens next is the Surface's business:
//   - HeadlessSurface (egl_headless.hpp): Mesa's surfaceless EGL platform, an offscreen FBO, glReadPixels.
//     Hosts and CI (llvmpipe, no display, no /dev/dri).
//   - KmsSurface (kms_surface.hpp): DRM/KMS through GBM on the kiosk, page flips with bounded waits.
// Both make an OpenGL ES 3 context current on the calling thread when they open; the renderer's GL work
// runs on that thread only.
#pragma once

#include <cstddef>
#include <cstdint>

#include "firmware/base/error_text.hpp"
#include "firmware/base/status.hpp"
#include "render/error.hpp"

namespace render {

//! What present() reports about one frame.
struct PresentStats {
  int64_t wait_ns = 0;     //!< time spent in bounded waits (GPU fence, page-flip event)
  bool flipped = false;    //!< a page flip was queued (KMS)
  bool timed_out = false;  //!< a bounded wait ran out (the frame was dropped, nothing blocked)
};

//! What a surface has presented since it was opened (all zero for an offscreen surface). A display that
//! shows nothing says so here: frames drawn but never flipped are timeouts or errors, never silence.
struct PresentCounters {
  uint64_t flips = 0;            //!< frames put on the screen (the first mode-set counts as one)
  uint64_t flip_timeouts = 0;    //!< frames dropped because the previous flip was still pending
  uint64_t flip_errors = 0;      //!< page flips (or their framebuffers, buffer swaps) that failed
  uint64_t mode_set_errors = 0;  //!< mode-sets (drmModeSetCrtc) that failed
};

class Surface {
 public:
  virtual ~Surface() = default;
  virtual uint32_t width() const = 0;
  virtual uint32_t height() const = 0;
  //! The GL framebuffer object the frame is drawn into (0 for a window surface).
  virtual unsigned framebuffer() const = 0;
  //! Hands the finished frame on (page flip, or nothing for an offscreen surface).
  virtual fw::Status present(PresentStats* stats, fw::ErrorText* err) = 0;
  //! Reads the last drawn frame back as 8-bit RGB, rows top to bottom, `bytes` >= 3 * width * height.
  //! Unsupported where there is no readback (the kiosk's scan-out).
  virtual fw::Status readRgb(uint8_t* rgb, std::size_t bytes, fw::ErrorText* err) = 0;
  //! Presentation counters since open (KMS: flips, flip timeouts, flip and mode-set errors).
  virtual PresentCounters presentCounters() const { return PresentCounters{}; }
};

}  // namespace render
