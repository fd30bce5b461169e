// The Kinect v2 depth stream's frame path, on three threads:
//   I/O thread (the isochronous transfer callback): packets -> frame assembler -> a whole raw frame copied
//     into a fixed ring of raw frames (single producer, single consumer; full: the frame is dropped and
//     counted, the callback never waits and never decodes);
//   decode side (the camera's decode thread): raw frame -> depth decoder -> the newest whole frame;
//   executive: poll() takes the newest whole decoded frame (a LatestSlot: the decoder never waits for the
//     reader, the reader always gets the newest whole frame and never a torn one).
//
// Everything is reserved by start(): the assembler's buffers, the raw ring, the decoder's tables and the
// slot's three frames. onPacket(), decodePending() and poll() allocate nothing.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>

#include "drivers/kinect2/depth_decoder.hpp"
#include "drivers/kinect2/iso_assembler.hpp"
#include "firmware/base/latest_slot.hpp"
#include "hal/tof_frame.hpp"

namespace kinect2 {

struct StreamCounters {
  uint64_t decoded = 0;        //!< whole frames decoded and published
  uint64_t decode_errors = 0;  //!< whole frames the decoder refused
  uint64_t ring_full = 0;      //!< whole frames dropped: the raw ring was full (one decode outlasted the ring)
  uint64_t skipped = 0;        //!< whole frames not decoded: a newer one was queued behind them
  uint64_t decode_cpu_ns = 0;  //!< CPU time of the decode side's thread in decode(), all frames together
};

inline constexpr uint32_t kRawRingFrames = 4;  //!< raw frames between the I/O thread and the decoder (power of two)

class DepthStream {
 public:
  //! Start-up: reserves everything for the camera's parameters and P0 tables and the decoding options.
  [[nodiscard]] fw::Status start(const DepthParams& cam, const uint8_t* p0_answer, std::size_t p0_len,
                                 const DecoderOptions& opt);
  bool started() const { return started_; }

  // I/O thread.
  //! One isochronous packet's payload; `now_ns` (CLOCK_MONOTONIC) stamps a frame it completes. True when it
  //! queued a whole raw frame for the decoder (false also when the ring was full: counted).
  bool onPacket(const uint8_t* p, std::size_t len, int64_t now_ns);
  //! A packet the transport reported failed.
  void onPacketError() { asm_.packetLost(); }
  //! The stream restarted (reopen after a stall or replug).
  void restart() { asm_.restart(); }

  // Decode side (one thread).
  //! Decodes the newest queued raw frame (older queued ones are skipped: `skipped`) and publishes it: true
  //! when one was taken from the ring.
  bool decodePending();
  //! Raw frames queued and not yet decoded.
  uint32_t queued() const { return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire); }

  // Executive side.
  //! Copies the newest whole frame into `out` (reserved for the decoder's grid): NotReady when none newer
  //! than the last one taken, InvalidArg when `out` is too small.
  [[nodiscard]] fw::Status poll(hal::TofFrame& out);

  uint16_t width() const { return dec_.width(); }
  uint16_t height() const { return dec_.height(); }
  hal::TofIntrinsics intrinsics() const { return dec_.intrinsics(); }
  const AssemblerCounters& assemblerCounters() const { return asm_.counters(); }
  //! A snapshot (any thread).
  StreamCounters counters() const {
    return {decoded_.load(std::memory_order_relaxed), decode_errors_.load(std::memory_order_relaxed),
            ring_full_.load(std::memory_order_relaxed), skipped_.load(std::memory_order_relaxed),
            decode_cpu_ns_.load(std::memory_order_relaxed)};
  }
  //! Decode side.
  const DecodeStats& lastDecodeStats() const { return dec_.lastStats(); }

 private:
  struct RawMeta {
    uint32_t seq = 0;
    int64_t t_ns = 0;
  };
  IsoFrameAssembler asm_;
  DepthDecoder dec_;
  fw::LatestSlot<hal::TofFrame> slot_;
  fw::ReservedArray<uint8_t> raw_;  // kRawRingFrames x kFrameBytes
  RawMeta meta_[kRawRingFrames];
  std::atomic<uint32_t> head_{0}, tail_{0};  // written by the I/O thread / the decode side
  std::atomic<uint64_t> decoded_{0}, decode_errors_{0}, ring_full_{0}, skipped_{0}, decode_cpu_ns_{0};
  bool started_ = false;
};

}  // namespace kinect2
