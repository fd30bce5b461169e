// The frame assembler: turns the bulk IN byte stream (in transfer-sized chunks) into validated frames.
//
// A byte-stream parser with four rules (PROTOCOL.md, "Reading the stream"):
//  - hunting: bytes are skipped until the 4-byte magic; skipped bytes count as garbage, and finding the magic
//    after garbage counts one resync;
//  - header: 64 bytes, checked by their own CRC and against the limits before any length is trusted; a bad
//    header drops the frame and its bytes after the first are hunted again (a magic inside garbage is not lost);
//  - payload: copied plane by plane straight into the sink's frame buffer while its CRC is computed;
//  - a short packet (a transfer that ended before its buffer was full) ends the frame in progress: an
//    incomplete frame is dropped as partial, and the next byte is hunted.
// Only a frame whose header, length and payload CRC all match, and whose sequence advanced, is handed to the
// sink. Work per feed() is linear in the bytes fed (plus at most 63 re-hunted header bytes per header).
// Single-threaded (the driver's I/O thread); no allocation.
#pragma once

#include <cstddef>
#include <cstdint>

#include "drivers/usb_tof/tof_protocol.hpp"
#include "drivers/usb_tof/usb_tof_counters.hpp"
#include "hal/tof_frame.hpp"

namespace drv::usbtof {

//! Where assembled frames go. frameBuffer() may be written freely until frameComplete(); a dropped frame
//! simply leaves it for the next one (the LatestSlot back buffer fits this exactly).
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual hal::TofFrame& frameBuffer() = 0;
  //! The buffer holds a whole valid frame (planes, width, height, seq); the header is for timestamps.
  virtual void frameComplete(const FrameHeader& header) = 0;
};

class FrameAssembler {
 public:
  FrameAssembler(FrameSink& sink, Counters& counters) : sink_(sink), counters_(counters) {}

  //! The resolution the device reported (GetInfo); headers must match it.
  void setResolution(uint16_t width, uint16_t height) {
    width_ = width;
    height_ = height;
  }
  //! Back to hunting, forgetting the last sequence number (after a (re)connect: the device restarts at 0).
  void reset();
  //! Feeds one transfer's bytes. `short_packet` is true when the transfer ended before its buffer was full
  //! (a short or zero-length packet), which ends the frame in progress.
  void feed(const uint8_t* data, size_t n, bool short_packet);

  bool inFrame() const { return state_ != State::Hunting; }

 private:
  enum class State : uint8_t { Hunting, Header, Payload };

  size_t consume(const uint8_t* data, size_t n, int depth);
  void headerDone(int depth);
  void payloadDone();
  void dropFrame();

  FrameSink& sink_;
  Counters& counters_;
  uint16_t width_ = cfg::kTofWidth;
  uint16_t height_ = cfg::kTofHeight;

  State state_ = State::Hunting;
  uint32_t magic_matched_ = 0;  // bytes of the magic matched while hunting
  bool skipped_ = false;        // garbage was skipped since the last frame boundary
  uint8_t header_[kHeaderSize] = {};
  uint32_t header_fill_ = 0;
  FrameHeader hdr_{};

  // Payload plan: the planes present, in wire order, each with its destination and byte count.
  struct PlaneDest {
    uint8_t* dst = nullptr;
    uint32_t bytes = 0;
  };
  PlaneDest plan_[kPlaneCount] = {};
  uint32_t plan_count_ = 0;
  uint32_t plan_index_ = 0;
  uint32_t plane_fill_ = 0;
  uint32_t payload_fill_ = 0;
  uint32_t crc_ = 0;

  bool have_seq_ = false;
  uint32_t last_seq_ = 0;
  uint64_t dropped_since_good_ = 0;  // frames this assembler dropped since the last valid one
};

}  // namespace drv::usbtof
