// hal::TofCamera over a UVC depth camera (Intel RealSense D4xx / SR30x and the ToF modules that stream
// V4L2_PIX_FMT_Z16 through the kernel's uvcvideo driver), with the kernel headers only and the webcam
// driver's system-call seam (drivers/v4l2/v4l2_io.hpp).
//
//   connect   the camera's video nodes from sysfs by VID:PID (and serial), never by /dev/videoN order;
//             the node offering Z16 is the depth node, another node of the same USB device offering GREY,
//             Y16 or Y8I is the infrared node (the amplitude plane). The Z16 mode nearest to the
//             configured width x height @ fps is chosen (ENUM_FMT / ENUM_FRAMESIZES / ENUM_FRAMEINTERVALS)
//             and reported. A node with no Z16 mode but INZI (SR300/SR305: a 10-bit infrared plane and the
//             Z16 plane in one buffer) is the depth node and its own infrared stream. A camera with
//             neither is refused with the modes it has in the message.
//             MMAP streaming, buffers mapped at connect time.
//   stream    Z16 counts -> metres through depth_unit_mm, back-projected with the configured intrinsics
//             (fw::backProjectRow, the same arithmetic as `backreach detect` on a depth image) into x, y, z
//             and the radial distance; the infrared frame whose timestamp is within half a frame period
//             becomes the amplitude plane. Buffer timestamps (CLOCK_MONOTONIC) are the capture time.
//   faults    an error-flagged or short buffer is rejected and counted, never handed over; sequence gaps
//             count dropped frames; no frame for stall_timeout: the streams are restarted (counted); ENODEV
//             (unplugged): everything is released and the camera is looked for again in sysfs after a
//             backoff that doubles up to backoff_max (a replugged camera may come back as another videoN).
//
// Threads: step() and shutdown() on the I/O thread (UvcDepthCamera runs one); poll() on the consumer's
// thread; counters(), state(), info() from anywhere. Every buffer is reserved by the constructor or mapped
// at connect time; step() and poll() allocate nothing while streaming (a reconnect's sysfs scan opens a
// directory, on the I/O thread).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>

#include "drivers/uvc_depth/uvc_sysfs.hpp"
#include "drivers/v4l2/v4l2_io.hpp"
#include "drivers/v4l2/v4l2_modes.hpp"
#include "firmware/base/error_text.hpp"
#include "firmware/base/latest_slot.hpp"
#include "hal/clock.hpp"
#include "hal/tof_camera.hpp"

namespace drv::uvc {

// USB ids (librealsense's udev rules and product constants).
inline constexpr uint16_t kIntelVid = 0x8086;
inline constexpr uint16_t kSr300Pid = 0x0aa5;
inline constexpr uint16_t kSr305Pid = 0x0b48;
inline constexpr uint16_t kD415Pid = 0x0ad3;
inline constexpr uint16_t kD435Pid = 0x0b07;
inline constexpr uint16_t kD435iPid = 0x0b3a;
inline constexpr uint16_t kD455Pid = 0x0b5c;

inline constexpr uint32_t kMaxBuffers = 4;

enum class Infrared : uint8_t { Auto = 0, Off = 1 };

struct UvcDepthConfig {
  uint16_t vid = kIntelVid;
  uint16_t pid = kSr305Pid;
  char serial[32] = {};  //!< "": the first matching camera (by USB port path)
  //! Wanted mode; the frames are reserved for width x height at start-up (at most cfg::kMaxFramePixels), and
  //! the camera's Z16 mode nearest to it that fits is used.
  uint32_t width = 640, height = 480, fps = 30;
  float depth_unit_mm = 0.125f;     //!< one Z16 count: 1 mm on D4xx (depth scale 0.001), 1/8 mm on SR30x
  hal::TofIntrinsics intrinsics{};  //!< of the depth stream at the chosen mode (required: fx, fy > 0)
  Infrared infrared = Infrared::Auto;
  char sysfs_root[128] = "/sys";
  char dev_root[64] = "/dev";
  uint32_t buffers = 4;                      //!< 2..kMaxBuffers per stream
  int64_t stall_timeout_ns = 1'000'000'000;  //!< no depth frame this long while streaming: restart
  int64_t backoff_initial_ns = 100'000'000;  //!< first retry after a failure or an unplug
  int64_t backoff_max_ns = 2'000'000'000;    //!< cap of the doubling backoff (also the hotplug latency)
  uint32_t pump_timeout_ms = 20;             //!< longest wait for a depth frame in one step()
  uint32_t ir_wait_ms = 10;                  //!< longest extra wait for the infrared frame of a depth frame
};

//! InvalidArg when a value is out of range (why in `why`).
fw::Status validateConfig(const UvcDepthConfig& c, fw::ErrorText* why);

struct UvcCounters {
  uint64_t frames = 0;          //!< depth frames handed over
  uint64_t seq_gaps = 0;        //!< frames the camera dropped (V4L2 sequence jumps)
  uint64_t error_buffers = 0;   //!< buffers flagged V4L2_BUF_FLAG_ERROR (rejected)
  uint64_t short_buffers = 0;   //!< buffers with fewer bytes than the mode's image (rejected)
  uint64_t stalls = 0;          //!< stream restarts after no frame for stall_timeout
  uint64_t disconnects = 0;     //!< the camera went away (ENODEV)
  uint64_t reconnects = 0;      //!< successful connects after the first
  uint64_t open_failures = 0;   //!< failed connect attempts
  uint64_t ioctl_errors = 0;    //!< unexpected ioctl failures
  uint64_t non_monotonic = 0;   //!< buffers without a CLOCK_MONOTONIC timestamp (dequeue time used)
  uint64_t ir_frames = 0;       //!< infrared frames used as amplitude
  uint64_t ir_unmatched = 0;    //!< depth frames handed over without an infrared frame of their time
  uint64_t ir_bad_buffers = 0;  //!< infrared buffers rejected (error-flagged or short)
};

enum class UvcState : uint8_t { Idle, Connecting, Streaming, Backoff, Stopped };
const char* uvcStateName(UvcState s);

class UvcDepthStreamer {
 public:
  //! `io` and `clock` must outlive the streamer. The config must pass validateConfig().
  UvcDepthStreamer(v4l2::V4l2Io& io, hal::Clock& clock, const UvcDepthConfig& config);
  ~UvcDepthStreamer();
  UvcDepthStreamer(const UvcDepthStreamer&) = delete;
  UvcDepthStreamer& operator=(const UvcDepthStreamer&) = delete;

  //! One connect attempt now (find, negotiate, map, stream on). Ok, or why not (lastError() says it in
  //! words); on failure step() retries with backoff.
  fw::Status start();
  //! One bounded unit of I/O work: at most pump_timeout_ms + ir_wait_ms of waiting, or a connect attempt.
  void step();
  //! Streams off, buffers unmapped, nodes closed. State Stopped.
  void shutdown();
  //! Consumer: copies the newest frame into `out`. Never blocks. Ok, NotReady, Disconnected (gone and
  //! backing off).
  fw::Status poll(hal::TofFrame& out);

  UvcState state() const { return state_.load(std::memory_order_acquire); }
  UvcCounters counters() const;
  hal::TofDeviceInfo info() const;
  //! The last connect's report: "video0 Z16 640x480@30 (asked 640x480@30), infrared video1 GREY" or
  //! the error ("8086:0b48: no Z16 depth mode; it offers ...").
  void report(char* out, uint32_t cap) const;
  //! Whether the connected camera streams infrared (false: frames carry no amplitude).
  bool hasInfrared() const { return has_ir_.load(std::memory_order_relaxed); }
  int64_t currentBackoffNs() const { return backoff_ns_; }

 private:
  struct Stream {
    int fd = -1;
    char name[16] = {};
    uint32_t fourcc = 0, width = 0, height = 0, fps = 0, bytesperline = 0, sizeimage = 0, nbuf = 0;
    uint32_t min_bytes = 0;  //!< a buffer with fewer bytes used is short (rejected)
    void* map[kMaxBuffers] = {};
    size_t map_len[kMaxBuffers] = {};
    uint32_t last_seq = 0;
    bool have_seq = false;
  };
  fw::Status connectOnce();
  fw::Status setupStream(Stream& s, uint32_t fourcc, uint32_t w, uint32_t h, uint32_t fps);
  fw::Status streamOn(Stream& s);
  void closeStream(Stream& s);
  void teardown();
  void lose();
  void failedAttempt();
  fw::Status restart();
  //! Dequeues one buffer of `s`: 1 with its index in *index (valid), 0 none, or a rejected buffer (counted,
  //! re-queued), -1 gone (lose() called).
  int dequeue(Stream& s, bool ir, uint32_t* index, int64_t* t_ns);
  void requeue(Stream& s, uint32_t index);
  void takeInfrared(uint32_t index, int64_t t_ns);
  void publishDepth(uint32_t index, int64_t t_ns);
  void setError(const char* fmt, ...) __attribute__((format(printf, 2, 3)));
  void setState(UvcState s) { state_.store(s, std::memory_order_release); }
  static void inc(std::atomic<uint64_t>& c, uint64_t n = 1) { c.fetch_add(n, std::memory_order_relaxed); }

  v4l2::V4l2Io& io_;
  hal::Clock& clock_;
  UvcDepthConfig cfg_;
  std::unique_ptr<fw::LatestSlot<hal::TofFrame>> slot_;
  std::unique_ptr<uint16_t[]> ir_stage_;   // the newest infrared frame, as amplitude
  std::unique_ptr<v4l2::ModeList> modes_;  // scratch for negotiation
  fw::Status reserved_ = fw::Status::Ok;
  uint32_t max_pixels_ = 0;
  int64_t ir_t_ns_ = 0;
  bool ir_valid_ = false;
  Stream depth_, ir_;
  std::atomic<UvcState> state_{UvcState::Idle};
  std::atomic<bool> ever_connected_{false}, has_ir_{false};
  int64_t backoff_ns_ = 0, next_attempt_ns_ = 0, last_frame_ns_ = 0;
  struct {
    std::atomic<uint64_t> frames{0}, seq_gaps{0}, error_buffers{0}, short_buffers{0}, stalls{0}, disconnects{0},
        reconnects{0}, open_failures{0}, ioctl_errors{0}, non_monotonic{0}, ir_frames{0}, ir_unmatched{0},
        ir_bad_buffers{0};
  } c_;
  mutable std::mutex info_mutex_;  // guards info_ and report_ (never taken on the frame path)
  hal::TofDeviceInfo info_{};
  char report_[512] = {};
};

//! The streamer with its I/O thread, as the boards and `backreach tof` use it.
class UvcDepthCamera final : public hal::TofCamera {
 public:
  UvcDepthCamera(v4l2::V4l2Io& io, hal::Clock& clock, const UvcDepthConfig& config);
  ~UvcDepthCamera() override;

  //! One connect attempt (start-up, so the mode and the infrared stream are known before the frame loop).
  fw::Status open() override;
  void close() override;
  //! Starts the I/O thread, which keeps reconnecting with backoff.
  fw::Status startStream() override;
  void stopStream() override;
  hal::TofDeviceInfo info() const override {
    hal::TofDeviceInfo i = s_.info();
    i.depth_counts = true;  // Z16: every frame carries its counts
    return i;
  }
  fw::Status poll(hal::TofFrame& out) override { return s_.poll(out); }

  UvcCounters counters() const { return s_.counters(); }
  UvcState state() const { return s_.state(); }
  bool hasInfrared() const { return s_.hasInfrared(); }
  void report(char* out, uint32_t cap) const { s_.report(out, cap); }
  //! Called by the I/O thread on every pass (its heartbeat). Set before startStream().
  void setHeartbeat(void (*fn)(void* ctx), void* ctx) {
    heartbeat_ = fn;
    heartbeat_ctx_ = ctx;
  }

 private:
  UvcDepthStreamer s_;
  bool opened_ = false;
  void (*heartbeat_)(void* ctx) = nullptr;
  void* heartbeat_ctx_ = nullptr;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace drv::uvc
