// The webcam as the firmware sees it. No V4L2 types above this line.
#pragma once

#include <cstdint>

#include "firmware/base/status.hpp"
#include "hal/video_frame.hpp"

namespace hal {

struct VideoMode {
  uint32_t width = 0, height = 0;
  uint32_t fps = 0;
  VideoPixelFormat format = VideoPixelFormat::Yuyv;
};

struct VideoDeviceInfo {
  char driver[16] = {};
  char card[32] = {};
  char bus[32] = {};
  VideoMode mode{};  //!< the negotiated mode (valid after open())
};

//! Counters a maintainer reads (monotonic since construction).
struct VideoCameraCounters {
  uint64_t frames = 0;             //!< frames delivered
  uint64_t timeouts = 0;           //!< bounded waits that ran out
  uint64_t watchdog_restarts = 0;  //!< stream restarts after no frame for the watchdog period
  uint64_t disconnects = 0;        //!< device went away (ENODEV and the like)
  uint64_t reconnects = 0;         //!< successful re-opens after a disconnect
  uint64_t reconnect_failures = 0;
  uint64_t bad_frames = 0;     //!< short or error-flagged buffers dropped
  uint64_t ioctl_errors = 0;   //!< unexpected ioctl failures
  uint64_t sequence_gaps = 0;  //!< frames the device dropped (sequence jumps)
  uint64_t non_monotonic_timestamps = 0;
};

class VideoCamera {
 public:
  virtual ~VideoCamera() = default;
  //! Slow (open the device, negotiate a mode, reserve buffers); start-up or the camera thread only.
  virtual fw::Status open() = 0;
  virtual void close() = 0;
  virtual fw::Status startStream() = 0;
  virtual void stopStream() = 0;
  virtual VideoDeviceInfo info() const = 0;
  virtual VideoCameraCounters counters() const = 0;
  //! Waits at most `timeout_ns` for the next frame and copies it into `out`. Timeout when none came,
  //! Disconnected while the device is gone (the driver keeps trying to get it back, with capped backoff).
  virtual fw::Status waitFrame(VideoFrame& out, int64_t timeout_ns) = 0;
  //! Open and streaming (a camera that cannot tell says true).
  virtual bool streaming() const { return true; }
  //! The device is gone and the driver is trying to get it back.
  virtual bool disconnected() const { return false; }
};

}  // namespace hal
