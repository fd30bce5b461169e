// The Kinect v2 depth stream's frame assembler: isochronous packet payloads in, whole raw frames out.
//
// The sensor sends each of a frame's ten images as one sub-packet: the image's bytes followed by a footer
// (sequence of the frame, sub-sequence 0..9 of the image, length of the image, timestamp), cut into
// isochronous packets; a sub-packet ends with its last (short) packet, and an empty packet may follow. The assembler collects a
// sub-packet's bytes until they add up to an image and its footer, checks the footer, and copies the image
// to its place in the frame being filled. A frame is handed on only when all ten images of one sequence
// arrived; a sequence that moves on before that is counted incomplete and dropped, sequences never seen
// are counted lost.
//
// Memory: a sub-packet buffer and two frame buffers (the one being filled and the last whole one),
// reserved by reserve(); feed() allocates nothing and copies each byte at most twice.
#pragma once

#include <cstddef>
#include <cstdint>

#include "drivers/kinect2/kinect2_format.hpp"
#include "firmware/base/reserved_array.hpp"
#include "firmware/base/status.hpp"

namespace kinect2 {

inline constexpr uint32_t kFooterBytes = 152;
inline constexpr uint32_t kSubPacketBytes = kImageBytes + kFooterBytes;
inline constexpr uint32_t kAllImagesMask = (1u << kImagesPerFrame) - 1u;

struct SubPacketFooter {
  uint32_t magic0 = 0;
  uint32_t magic1 = 0;
  uint32_t timestamp = 0;    //!< device clock ticks
  uint32_t sequence = 0;     //!< frame number
  uint32_t subsequence = 0;  //!< image 0..9 within the frame
  uint32_t length = 0;       //!< bytes of the image before the footer
};
SubPacketFooter decodeFooter(const uint8_t* p);
//! Writes `f` as kFooterBytes (the remaining fields zero); the emulator uses it.
void encodeFooter(const SubPacketFooter& f, uint8_t* out);

struct AssemblerCounters {
  uint64_t packets = 0;  //!< payloads fed (empty ones included)
  uint64_t bytes = 0;
  uint64_t subpackets = 0;        //!< sub-packets whose footer was accepted
  uint64_t frames = 0;            //!< whole frames handed on
  uint64_t incomplete = 0;        //!< sequences begun but not finished (a missing image)
  uint64_t lost = 0;              //!< sequences of which nothing arrived
  uint64_t bad_footer = 0;        //!< footer with a wrong length or sub-sequence
  uint64_t short_subpackets = 0;  //!< bytes that ended at a boundary short of a whole sub-packet
  uint64_t overflows = 0;         //!< bytes that ran past a whole sub-packet without a boundary
  uint64_t duplicates = 0;        //!< an image of the sequence that had already arrived
  uint64_t lost_packets = 0;      //!< packets the transport reported failed (packetLost())
};

class IsoFrameAssembler {
 public:
  //! Start-up: reserves the sub-packet and frame buffers. NoSpace when memory ran out.
  [[nodiscard]] fw::Status reserve();
  bool reserved() const { return work_.size() == kSubPacketBytes; }

  //! One isochronous packet's payload (`len` 0: an empty packet, a sub-packet boundary). After a broken
  //! sub-packet (overflow, a lost packet) bytes are dropped up to the next empty packet or the next packet
  //! shorter than the longest seen (a sub-packet's last). True when it
  //! completed a frame: frame() then holds it until the next feed() that completes one.
  bool feed(const uint8_t* p, std::size_t len);
  //! A packet the transport reported failed: the sub-packet it belonged to cannot be whole.
  void packetLost();
  //! Forgets the partial sub-packet and frame and the packet size learnt (stream restart); keeps the
  //! counters and the last frame.
  void restart();

  //! The last whole frame (kFrameBytes), null before the first.
  const uint8_t* frame() const { return have_ready_ ? ready_->data() : nullptr; }
  uint32_t frameSequence() const { return ready_seq_; }
  uint32_t frameTimestamp() const { return ready_ts_; }
  const AssemblerCounters& counters() const { return c_; }

 private:
  bool subPacketDone();

  fw::ReservedArray<uint8_t> work_;
  fw::ReservedArray<uint8_t> buf_a_, buf_b_;
  fw::ReservedArray<uint8_t>* filling_ = &buf_a_;
  fw::ReservedArray<uint8_t>* ready_ = &buf_b_;
  std::size_t work_len_ = 0;
  std::size_t max_packet_ = 0;  //!< longest payload seen (the endpoint's packet size)
  bool discarding_ = false;     //!< the current sub-packet is known broken: drop until the next boundary
  bool have_cur_ = false;
  bool cur_done_ = false;
  uint32_t cur_seq_ = 0;
  uint32_t cur_mask_ = 0;
  bool have_ready_ = false;
  uint32_t ready_seq_ = 0, ready_ts_ = 0;
  AssemblerCounters c_{};
};

}  // namespace kinect2
