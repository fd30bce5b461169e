// The USB ToF driver's state machine, independent of the USB library (it talks to a UsbLink):
//
//   Idle --start--> Connecting --ok--> Streaming --unplug--> Backoff --timer or hotplug--> Connecting ...
//                      |  fail                |  no valid frame for stall_timeout: reset, close
//                      v                      v
//                   Backoff (capped exponential: initial, 2x, 4x ... max)   Connecting (at once)
//
// Connecting enumerates the matching devices (VID/PID, then the serial from GetInfo when one is configured),
// claims, reads the device info, configures integration time, modulation frequency and frame period,
// starts the stream and submits the transfer ring. Streaming pumps USB events; completed transfers feed the
// frame assembler, whose valid frames are published to a LatestSlot that the consumer polls without ever
// blocking. Every transition is counted (Counters).
//
// Threads: step() and shutdown() on the driver's I/O thread only; poll() on the consumer's thread (one
// reader); counters(), state() and info() from anywhere. All storage is allocated by the constructor.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>

#include "drivers/usb_tof/frame_assembler.hpp"
#include "drivers/usb_tof/tof_protocol.hpp"
#include "drivers/usb_tof/usb_link.hpp"
#include "drivers/usb_tof/usb_tof_counters.hpp"
#include "firmware/base/latest_slot.hpp"
#include "hal/clock.hpp"
#include "hal/tof_camera.hpp"

namespace drv::usbtof {

struct StreamerConfig {
  uint16_t vid = kDefaultVid;
  uint16_t pid = kDefaultPid;
  char serial[32] = {};  //!< empty: the first matching device
  uint16_t integration_us = kIntegrationUsDefault;
  uint16_t modulation_100khz = kModulation100kHzDefault;
  uint16_t frame_period_ms = kFramePeriodMsDefault;
  int64_t stall_timeout_ns = 500'000'000;   //!< no valid frame this long while streaming: a stall
  int64_t backoff_initial_ns = 50'000'000;  //!< first retry delay after a failure or an unplug
  int64_t backoff_max_ns = 2'000'000'000;   //!< cap of the exponential backoff
  uint32_t control_timeout_ms = 500;
  uint32_t pump_timeout_ms = 10;   //!< longest single wait in step()
  uint32_t cancel_bound_ms = 250;  //!< longest wait for the ring to come back on stop
  uint32_t max_devices = 8;        //!< matching devices examined per connect attempt
  //! The mode the frame buffers are reserved for at construction; a device reporting a larger one is
  //! refused (counted as an open failure), a smaller one fits. At most cfg::kMaxFramePixels.
  uint16_t max_width = cfg::kTofWidth;
  uint16_t max_height = cfg::kTofHeight;
};

//! InvalidArg when a value is outside the protocol's limits (PROTOCOL.md) or a time is not positive.
fw::Status validateConfig(const StreamerConfig& c);

enum class LinkState : uint8_t { Idle, Connecting, Streaming, Backoff, Stopped };
const char* linkStateName(LinkState s);

class TofStreamer final : private ChunkSink, private FrameSink {
 public:
  //! `link` and `clock` must outlive the streamer. The config must pass validateConfig().
  TofStreamer(UsbLink& link, hal::Clock& clock, const StreamerConfig& config);
  ~TofStreamer() override;
  TofStreamer(const TofStreamer&) = delete;
  TofStreamer& operator=(const TofStreamer&) = delete;

  //! Idle/Stopped -> one connect attempt now; on failure the state is Backoff and step() retries.
  //! NoSpace when the frame buffers could not be reserved (nothing is attempted then).
  fw::Status start();
  //! One bounded unit of work for the I/O thread: at most about pump_timeout_ms of waiting, plus a connect
  //! attempt's control transfers when one is due.
  void step();
  //! Bounded teardown (cancel at most cancel_bound_ms, Stop request, close). State Stopped.
  void shutdown();

  //! Consumer side: copies the newest valid frame into `out`. Never blocks. Ok, NotReady (no new frame),
  //! Disconnected (no new frame and the device is gone, i.e. the driver is backing off), NoSpace (`out`
  //! was reserved smaller than the frame: the frame is lost).
  fw::Status poll(hal::TofFrame& out);

  LinkState state() const { return state_.load(std::memory_order_acquire); }
  const Counters& counters() const { return counters_; }
  hal::TofDeviceInfo info() const;
  //! The delay the next backoff will wait (for tests and logs).
  int64_t currentBackoffNs() const { return backoff_ns_; }
  int64_t nextAttemptNs() const { return next_attempt_ns_; }

 private:
  fw::Status connectOnce();
  fw::Status configure();
  void teardown(bool device_present);
  void enterBackoff(int64_t delay_ns);
  void failedAttempt();
  void setState(LinkState s) { state_.store(s, std::memory_order_release); }

  // ChunkSink
  void onChunk(const uint8_t* data, size_t n, bool short_packet) override;
  void onTransferError() override;
  // FrameSink
  hal::TofFrame& frameBuffer() override { return slot_->back(); }
  void frameComplete(const FrameHeader& header) override;

  UsbLink& link_;
  hal::Clock& clock_;
  StreamerConfig config_;
  Counters counters_;
  std::unique_ptr<fw::LatestSlot<hal::TofFrame>> slot_;  // three frames of max_width x max_height, reserved here
  fw::Status reserved_ = fw::Status::Ok;
  FrameAssembler assembler_;

  std::atomic<LinkState> state_{LinkState::Idle};
  std::atomic<bool> ever_connected_{false};  // read by poll() on the consumer thread
  int64_t next_attempt_ns_ = 0;
  bool attempt_by_hotplug_ = false, attempt_by_timer_ = false;  // what started the current connect attempt
  int64_t backoff_ns_ = 0;
  int64_t last_frame_ns_ = 0;
  uint64_t last_frames_ = 0;
  // Sensor clock -> CLOCK_MONOTONIC: anchored at the first frame of a session.
  bool ts_anchored_ = false;
  int64_t ts_offset_ns_ = 0;
  uint64_t last_ts_us_ = 0;

  hal::TofDeviceInfo info_io_{};   // the I/O thread's copy
  mutable std::mutex info_mutex_;  // guards info_shared_ (never taken on the consumer's frame path)
  hal::TofDeviceInfo info_shared_{};
};

}  // namespace drv::usbtof
