// Builds the Kinect v2 depth stream's isochronous packets from raw frames (tests, fuzz target, emulator).
#pragma once

#include <cstdint>
#include <cstring>
#include <vector>

#include "drivers/kinect2/iso_assembler.hpp"

namespace kinect2_test {

//! Payload bytes of the depth endpoint's isochronous packets.
inline constexpr uint32_t kIsoPacketBytes = 0x8400;

//! One sub-packet: image `sub` of `raw` (kFrameBytes) and its footer.
inline std::vector<uint8_t> subPacket(const uint8_t* raw, uint32_t seq, uint32_t sub, uint32_t ts) {
  std::vector<uint8_t> sp(kinect2::kSubPacketBytes);
  std::memcpy(sp.data(), raw + std::size_t{sub} * kinect2::kImageBytes, kinect2::kImageBytes);
  kinect2::SubPacketFooter f;
  f.magic0 = 0x00000000u;
  f.magic1 = 0x00000009u;
  f.timestamp = ts;
  f.sequence = seq;
  f.subsequence = sub;
  f.length = kinect2::kImageBytes;
  kinect2::encodeFooter(f, sp.data() + kinect2::kImageBytes);
  return sp;
}

//! Cuts `sp` into packets of `packet` bytes (the last shorter) and feeds them; an empty packet after it
//! when `boundary`. True when one of the packets completed a frame.
inline bool feedSubPacket(kinect2::IsoFrameAssembler& a, const std::vector<uint8_t>& sp, std::size_t packet,
                          bool boundary) {
  bool done = false;
  for (std::size_t off = 0; off < sp.size(); off += packet) {
    const std::size_t n = sp.size() - off < packet ? sp.size() - off : packet;
    done |= a.feed(sp.data() + off, n);
  }
  if (boundary) done |= a.feed(nullptr, 0);
  return done;
}

}  // namespace kinect2_test
