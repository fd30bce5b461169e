// The Kinect v2 depth stream's frame path on the camera's I/O thread: isochronous packets -> frame
// assembler -> depth decoder -> the newest whole frame for the executive (a LatestSlot: the I/O side never
// waits for the reader, the reader always gets the newest whole frame and never a torn one).
//
// Everything is reserved by start(): the assembler's buffers, the decoder's tables and the slot's three
// frames. onPacket() and poll() allocate nothing; onPacket() decodes at most one frame per call.
#pragma once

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
};

class DepthStream {
 public:
  //! Start-up: reserves everything for the camera's parameters and P0 tables and the decoding options.
  [[nodiscard]] fw::Status start(const DepthParams& cam, const uint8_t* p0_answer, std::size_t p0_len,
                                 const DecoderOptions& opt);
  bool started() const { return started_; }

  // I/O thread.
  //! One isochronous packet's payload; `now_ns` (CLOCK_MONOTONIC) stamps a frame it completes.
  void onPacket(const uint8_t* p, std::size_t len, int64_t now_ns);
  //! A packet the transport reported failed.
  void onPacketError() { asm_.packetLost(); }
  //! The stream restarted (reopen after a stall or replug).
  void restart() { asm_.restart(); }

  // Executive side.
  //! Copies the newest whole frame into `out` (reserved for the decoder's grid): NotReady when none newer
  //! than the last one taken, InvalidArg when `out` is too small.
  [[nodiscard]] fw::Status poll(hal::TofFrame& out);

  uint16_t width() const { return dec_.width(); }
  uint16_t height() const { return dec_.height(); }
  hal::TofIntrinsics intrinsics() const { return dec_.intrinsics(); }
  const AssemblerCounters& assemblerCounters() const { return asm_.counters(); }
  const StreamCounters& counters() const { return c_; }
  const DecodeStats& lastDecodeStats() const { return dec_.lastStats(); }

 private:
  IsoFrameAssembler asm_;
  DepthDecoder dec_;
  fw::LatestSlot<hal::TofFrame> slot_;
  StreamCounters c_{};
  bool started_ = false;
};

}  // namespace kinect2
