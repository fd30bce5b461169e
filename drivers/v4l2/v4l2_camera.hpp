// hal::VideoCamera over V4L2 (Linux video capture, e.g. a UVC webcam at /dev/video0).
//
// open(): VIDIOC_QUERYCAP (video capture + streaming I/O required), then the first of the configured
// modes that VIDIOC_S_FMT accepts unchanged (YUYV or GREY, 640x480 or 320x240), VIDIOC_S_PARM for the
// frame rate (a device that refuses keeps its own), VIDIOC_REQBUFS. Streaming is memory-mapped (MMAP,
// the default: VIDIOC_QUERYBUF + mmap) or USERPTR into buffers inside this object. All buffers are
// reserved by the object itself or mapped at open(); waitFrame() allocates nothing.
//
// waitFrame(): waits at most the given time (poll), dequeues, copies the luma plane out (YUYV -> Y,
// GREY as is), re-queues the buffer, and carries the buffer's timestamp (CLOCK_MONOTONIC when the device
// says so; the dequeue time otherwise, counted) and sequence number (gaps counted) into the frame.
// Faults:
//   * no frame for watchdog_ns while streaming: the dequeue watchdog restarts the stream (STREAMOFF,
//     re-queue, STREAMON), counted;
//   * ENODEV (unplugged): everything is released and the device is re-opened on later calls, after a
//     backoff that doubles from backoff_min_ns up to backoff_max_ns; Disconnected until then;
//   * an error-flagged or short buffer is dropped (BadData, counted) and re-queued;
//   * other ioctl errors: IoError, counted; the call after may succeed (a buffer that an EIO dequeue
//     swallowed comes back with the watchdog's restart, which re-queues every buffer).
// errno values are mapped to fw::Status here and nowhere above.
#pragma once

#include <cstddef>
#include <cstdint>

#include "drivers/v4l2/v4l2_io.hpp"
#include "firmware/config/capacities.hpp"
#include "hal/clock.hpp"
#include "hal/video_camera.hpp"

namespace drv::v4l2 {

enum class IoMethod : uint8_t { Mmap = 0, UserPtr = 1 };

inline constexpr uint32_t kMaxBuffers = cfg::kMaxV4l2Buffers;  // firmware/config/capacities.hpp
inline constexpr uint32_t kMaxModes = cfg::kMaxV4l2Modes;
inline constexpr size_t kMaxBufferBytes = size_t{hal::kMaxVideoWidth} * hal::kMaxVideoHeight * 2;  // YUYV

struct V4l2Config {
  char device[64] = "/dev/video0";
  IoMethod io = IoMethod::Mmap;
  //! Tried in order; the first the device takes unchanged wins.
  hal::VideoMode modes[kMaxModes] = {
      {640, 480, 30, hal::VideoPixelFormat::Yuyv },
      {640, 480, 30, hal::VideoPixelFormat::Grey8},
      {320, 240, 30, hal::VideoPixelFormat::Yuyv },
      {320, 240, 30, hal::VideoPixelFormat::Grey8}
  };
  uint32_t mode_count = 4;
  uint32_t buffers = 4;                    //!< 2..kMaxBuffers
  int64_t watchdog_ns = 1'000'000'000;     //!< no frame this long while streaming: restart the stream
  int64_t backoff_min_ns = 100'000'000;    //!< first re-open attempt after a disconnect
  int64_t backoff_max_ns = 5'000'000'000;  //!< cap of the doubling backoff
};

class V4l2Camera final : public hal::VideoCamera {
 public:
  //! `io` and `clock` must outlive the camera. Invalid config values are clamped.
  V4l2Camera(V4l2Io& io, hal::Clock& clock, const V4l2Config& config);
  ~V4l2Camera() override;
  V4l2Camera(const V4l2Camera&) = delete;
  V4l2Camera& operator=(const V4l2Camera&) = delete;

  fw::Status open() override;
  void close() override;
  fw::Status startStream() override;
  void stopStream() override;
  hal::VideoDeviceInfo info() const override { return info_; }
  hal::VideoCameraCounters counters() const override { return counters_; }
  fw::Status waitFrame(hal::VideoFrame& out, int64_t timeout_ns) override;

  bool streaming() const override { return state_ == State::Streaming; }
  bool disconnected() const override { return state_ == State::Gone; }
  int64_t currentBackoffNs() const { return backoff_ns_; }
  uint32_t bufferCount() const { return nbuf_; }

 private:
  enum class State : uint8_t { Closed, Open, Streaming, Gone };
  fw::Status openDevice();
  fw::Status negotiate();
  fw::Status requestBuffers();
  fw::Status queueBuffer(uint32_t index);
  fw::Status streamOn();
  void releaseBuffers();
  void closeFd();
  void lose();  // device gone: release everything, schedule a re-open
  fw::Status restartStream();
  fw::Status mapErrno(int neg_errno, bool count_ioctl);
  uint8_t* bufferData(uint32_t index);

  V4l2Io& io_;
  hal::Clock& clock_;
  V4l2Config cfg_;
  State state_ = State::Closed;
  bool want_stream_ = false;
  int fd_ = -1;
  uint32_t nbuf_ = 0;
  uint32_t bytesperline_ = 0, sizeimage_ = 0;
  uint32_t fourcc_ = 0;
  hal::VideoDeviceInfo info_{};
  hal::VideoCameraCounters counters_{};
  void* mapped_[kMaxBuffers] = {};
  size_t mapped_len_[kMaxBuffers] = {};
  int64_t last_frame_ns_ = 0;
  int64_t next_retry_ns_ = 0;
  int64_t backoff_ns_ = 0;
  uint32_t last_sequence_ = 0;
  bool have_sequence_ = false;
  alignas(4096) uint8_t user_[kMaxBuffers][kMaxBufferBytes];
};

}  // namespace drv::v4l2
