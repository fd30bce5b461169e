// hal::TofCamera over a Kinect v2 through libusb-1.0 (Linux usbfs backend). libusb types stay in
// kinect2_camera.cpp.
//
//   Idle --open--> Connecting --ok--> Streaming --unplug--> Backoff --timer or hotplug--> Connecting ...
//                     | fail              | no whole frame for stall_timeout: port reset, close
//                     v                   v
//                  Backoff (capped exponential)    Connecting (at once)
//
// Connecting enumerates the devices with vendor 0x045e and one of the sensor's product ids (0x02c4,
// 0x02d8, 0x02d9), opens each in turn, claims interfaces 0 (commands) and 1 (depth), runs the USB 3
// link settings (kinect2::runLinkSetup: isochronous delay, exit latencies (SET_SEL), the depth interface in
// its zero-bandwidth alternate setting, U1 and U2 enabled, the video function suspended), resumes the video
// function, runs the start-up command transactions on bulk
// OUT 0x02 / IN 0x81 (kinect2::runStartup: firmware version, serial, depth parameters, P0 tables, stream
// initialisation, depth stream on), skips a device whose serial is not the configured one, selects the
// depth interface's streaming alternate setting and submits the ring of isochronous transfers on 0x84.
// Completed packets feed kinect2::DepthStream's assembler in the transfer callback, which only queues each
// whole raw frame into the stream's fixed ring (a full ring drops the frame: `ring_full`); the camera's
// decode thread (started with the I/O thread) decodes them into the latest-frame slot; poll() copies the
// newest whole frame, never blocking. The I/O thread's heartbeat stops when the decode thread has not come
// round for twice the stall timeout, so the supervisor sees a hung decoder as a hung tof_io.
//
// Memory: the constructor reserves the ring (libusb_alloc_transfer structs and one contiguous buffer), the
// P0 answer buffers and the command scratch. The decoder's tables and the frame slot are reserved by the
// first successful connect (they depend on the device's parameters); a later connect must report the same
// parameters and P0 tables (the same camera), otherwise it is refused (open failure, `foreign_camera`):
// nothing is reserved again after the first frame. libusb itself allocates on the I/O thread: the device
// list and the handle on each connect attempt and one URB per libusb_submit_transfer (libusb 1.0.26).
//
// Threads: open() before startStream(), then the I/O thread owns every libusb call and the decode thread
// the decoder; poll(), counters(), state() and info() from the consumer's thread.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>

#include "drivers/kinect2/command_channel.hpp"
#include "drivers/kinect2/depth_stream.hpp"
#include "drivers/kinect2/usb3_link.hpp"
#include "drivers/libusb/libusb_hotplug.hpp"
#include "hal/clock.hpp"
#include "hal/tof_camera.hpp"

struct libusb_context;
struct libusb_device_handle;
struct libusb_transfer;

namespace kinect2 {

inline constexpr uint16_t kVendorId = 0x045e;
inline constexpr uint16_t kProductIds[] = {0x02c4, 0x02d8, 0x02d9};
inline constexpr uint8_t kCommandInterface = 0;
inline constexpr uint8_t kDepthInterface = 1;
inline constexpr uint8_t kDepthAltIdle = 0;       //!< no isochronous bandwidth
inline constexpr uint8_t kDepthAltStreaming = 1;  //!< 0x84 with its packets

struct CameraConfig {
  char serial[32] = {};   //!< empty: the first sensor that starts
  bool decimate = false;  //!< decode every second row and column (256 x 212)
  //! Isochronous transfers in flight. Each holds 8 packets, 1 ms of the SuperSpeed endpoint's time; the
  //! callback only assembles (decoding runs on the decode thread), so the ring covers scheduling delays of
  //! the I/O thread.
  uint32_t iso_transfers = 40;
  uint32_t packets_per_transfer = 8;         //!< packets of each
  uint32_t packet_bytes = 0x8400;            //!< bytes reserved per packet (the endpoint's packet size)
  CommandPolicy commands{1000, 3};           //!< per command transfer timeout and attempts
  int64_t stall_timeout_ns = 1'000'000'000;  //!< no whole frame this long while streaming: a stall
  int64_t backoff_initial_ns = 50'000'000;
  int64_t backoff_max_ns = 2'000'000'000;
  uint32_t pump_timeout_ms = 10;   //!< longest single wait of the I/O thread
  uint32_t cancel_bound_ms = 250;  //!< longest wait for the ring to come back on stop
  uint32_t max_devices = 8;        //!< sensors examined per connect attempt
  //! Register libusb hotplug arrivals for the sensor's product ids (where libusb supports hotplug): a
  //! replugged sensor is connected at once; the backoff timer stays the way back without them.
  bool hotplug = true;
};

//! InvalidArg for ring sizes out of range, non-positive times, an unterminated serial.
fw::Status validateConfig(const CameraConfig& c);

enum class CameraState : uint8_t { Idle, Connecting, Streaming, Backoff, Stopped };
const char* cameraStateName(CameraState s);

//! Counters of the driver (a snapshot; each field read atomically).
struct CameraCounters {
  uint64_t frames = 0;            //!< whole frames decoded and published
  uint64_t incomplete = 0;        //!< frames begun but missing an image (dropped)
  uint64_t lost = 0;              //!< frame sequences of which nothing arrived
  uint64_t bad_footer = 0;        //!< sub-packets with a wrong footer
  uint64_t short_subpackets = 0;  //!< sub-packets cut short
  uint64_t overflows = 0;         //!< sub-packets that ran past their length
  uint64_t packet_errors = 0;     //!< isochronous packets the host controller reported failed
  uint64_t transfer_errors = 0;   //!< isochronous transfers that completed with an error
  uint64_t decode_errors = 0;
  uint64_t command_timeouts = 0;   //!< command transfers that timed out (retried within the budget)
  uint64_t command_attempts = 0;   //!< command attempts (a transaction's first try and its retries)
  uint64_t disconnects = 0;        //!< the device went away while streaming
  uint64_t stalls = 0;             //!< no whole frame for the stall timeout: reset and reopen
  uint64_t open_failures = 0;      //!< failed connect attempts
  uint64_t foreign_camera = 0;     //!< sensors refused: other parameters than the first one (restart to swap)
  uint64_t reconnects = 0;         //!< successful connects after the first
  uint64_t cancel_timeouts = 0;    //!< ring cancels that did not complete within their bound
  uint64_t resubmit_failures = 0;  //!< transfers that could not be resubmitted
  uint64_t ring_full = 0;          //!< whole raw frames dropped: the raw ring was full (one decode outlasted it)
  uint64_t decode_skipped = 0;     //!< whole raw frames not decoded: the decoder was behind and took a newer one
  uint64_t decode_cpu_ns = 0;      //!< the decode thread's CPU time in the decoder, all frames together
  uint64_t link_attempts = 0;      //!< USB 3 link set-up requests (usb3_link.hpp; first tries and retries)
  uint64_t link_timeouts = 0;      //!< of those, the ones that timed out
  uint64_t link_refused = 0;       //!< SET_SEL requests the sensor stalled (it keeps its own exit latencies)
  uint64_t hotplug_arrivals = 0;   //!< hotplug arrivals of a sensor seen while backing off
  uint64_t found_by_hotplug = 0;   //!< reconnects whose attempt a hotplug arrival started
  uint64_t found_by_backoff = 0;   //!< reconnects whose attempt the backoff timer started (a stall's reopen: neither)
};

class Kinect2Camera final : public hal::TofCamera {
 public:
  //! `clock` must outlive the camera. The config must pass validateConfig(). Reserves the ring.
  Kinect2Camera(const CameraConfig& config, hal::Clock& clock);
  ~Kinect2Camera() override;
  Kinect2Camera(const Kinect2Camera&) = delete;
  Kinect2Camera& operator=(const Kinect2Camera&) = delete;

  //! libusb up and one connect attempt. Ok, or that attempt's Status (the I/O thread keeps retrying with
  //! backoff once startStream() runs); NoSpace/IoError when the ring or libusb could not be set up.
  fw::Status open() override;
  void close() override;
  //! Starts the I/O thread and the decode thread.
  fw::Status startStream() override;
  void stopStream() override;
  hal::TofDeviceInfo info() const override;
  //! Newest whole decoded frame: Ok, NotReady, Disconnected (backing off after a loss), InvalidArg
  //! (`out` reserved smaller than the decoder's grid).
  fw::Status poll(hal::TofFrame& out) override;

  CameraCounters counters() const;
  CameraState state() const { return state_.load(std::memory_order_acquire); }
  //! The failed start-up step of the last failed connect (StartStep::None when none).
  StartStep lastFailedStep() const { return last_failed_step_.load(std::memory_order_relaxed); }
  //! True when hotplug arrivals are registered (config.hotplug and libusb's LIBUSB_CAP_HAS_HOTPLUG).
  bool hotplugActive() const { return hotplug_active_.load(std::memory_order_relaxed); }
  //! libusb_submit_transfer calls for the ring so far.
  uint64_t submits() const { return submits_.load(std::memory_order_relaxed); }

  //! Called by the I/O thread on every pass of its loop (each pass bounded by the pump and command
  //! timeouts): the thread's heartbeat. Set before startStream().
  void setHeartbeat(void (*fn)(void* ctx), void* ctx) {
    heartbeat_ = fn;
    heartbeat_ctx_ = ctx;
  }

  //! One bounded unit of the I/O thread's work (public for tests that drive it without the thread).
  void step();
  //! Fault injection: the decode thread stops coming round (no decode, no beat), as a decoder caught in a
  //! loop would, until stopStream(); the next startStream() runs a healthy one.
  void hangDecoder() { hang_decoder_.store(true, std::memory_order_relaxed); }

 private:
  struct Slot {
    Kinect2Camera* owner = nullptr;
    libusb_transfer* xfer = nullptr;
    uint8_t* buf = nullptr;
    bool in_flight = false;
  };
  class Pipe;
  static void isoCallback(libusb_transfer* t);
  void onIso(Slot& s);
  bool submit(Slot& s);
  fw::Status connectOnce();
  fw::Status openDevice(void* dev);  // libusb_device*
  fw::Status startRing();
  void stopRing();
  void closeDevice();
  void failedAttempt();
  void teardown(bool device_present);
  void suspendFunction();  // FUNCTION_SUSPEND on the way out (best effort, one attempt)
  void publishCounters();
  void run();
  void decodeLoop();
  void setState(CameraState s) { state_.store(s, std::memory_order_release); }

  CameraConfig config_;
  hal::Clock& clock_;
  libusb_context* ctx_ = nullptr;
  drv::libusb::HotplugWatch hotplug_;  // I/O thread (open() before it starts)
  std::atomic<bool> hotplug_active_{false};
  bool attempt_by_hotplug_ = false, attempt_by_timer_ = false;  // what started the current connect attempt
  libusb_device_handle* handle_ = nullptr;
  bool claimed_[2] = {false, false};
  std::unique_ptr<Pipe> pipe_;
  std::unique_ptr<CommandChannel> channel_;

  std::unique_ptr<uint8_t[]> ring_mem_;
  std::unique_ptr<Slot[]> slots_;
  uint32_t in_flight_ = 0;
  bool streaming_ = false;
  bool gone_ = false;
  bool ring_ok_ = false;

  std::unique_ptr<uint8_t[]> p0_;        // the P0 answer of this connect
  std::unique_ptr<uint8_t[]> p0_first_;  // the one the decoder's tables were built from
  std::size_t p0_len_ = 0;
  std::unique_ptr<uint8_t[]> scratch_;
  DepthParams params_first_{};
  DepthStream stream_;
  std::atomic<bool> stream_ready_{false};

  std::atomic<CameraState> state_{CameraState::Idle};
  std::atomic<bool> ever_connected_{false};
  std::atomic<StartStep> last_failed_step_{StartStep::None};
  int64_t next_attempt_ns_ = 0;
  int64_t backoff_ns_ = 0;
  int64_t last_frame_ns_ = 0;
  uint64_t last_frames_ = 0;

  // I/O-thread totals, published into the atomics below after each step.
  uint64_t packet_errors_ = 0, transfer_errors_ = 0, resubmit_failures_ = 0;
  struct Shared {
    std::atomic<uint64_t> incomplete{0}, lost{0}, bad_footer{0}, short_subpackets{0}, overflows{0}, packet_errors{0},
        transfer_errors{0}, command_timeouts{0}, command_attempts{0}, disconnects{0}, stalls{0}, open_failures{0},
        foreign_camera{0}, reconnects{0}, cancel_timeouts{0}, resubmit_failures{0}, link_attempts{0}, link_timeouts{0},
        link_refused{0}, hotplug_arrivals{0}, found_by_hotplug{0}, found_by_backoff{0};
  } c_;
  std::atomic<uint64_t> submits_{0};

  mutable std::mutex info_mutex_;  // guards info_ (never taken on the frame path)
  hal::TofDeviceInfo info_{};

  bool opened_ = false;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::thread decode_thread_;
  std::mutex decode_mutex_;  // only for decode_cv_'s waits (never held by the I/O thread)
  std::condition_variable decode_cv_;
  std::atomic<int64_t> decode_beat_ns_{0};
  std::atomic<bool> hang_decoder_{false};
  void (*heartbeat_)(void* ctx) = nullptr;
  void* heartbeat_ctx_ = nullptr;
};

}  // namespace kinect2
