// Kinect v2 isochronous frame assembler: whole frames in any packet size, and each stream fault (missing
// sub-packet, corrupted footer, failed and short packets, lost sequences) counted, with no partial frame
// handed on and the next whole frame recovered.
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

#include "drivers/kinect2/iso_assembler.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"
#include "tests/drivers/kinect2/kinect2_stream.hpp"

using namespace kinect2;
using kinect2_test::feedSubPacket;
using kinect2_test::kIsoPacketBytes;
using kinect2_test::subPacket;

namespace {

std::vector<uint8_t> randomFrame(uint32_t seed) {
  std::vector<uint8_t> f(kFrameBytes);
  std::mt19937 rng(seed);
  for (std::size_t i = 0; i < f.size(); i += 4) {
    const uint32_t v = rng();
    std::memcpy(&f[i], &v, 4);
  }
  return f;
}

// Feeds frame `raw` as sequence `seq`; `skip` (0..9) leaves one image out. True when a frame completed.
bool feedFrame(IsoFrameAssembler& a, const std::vector<uint8_t>& raw, uint32_t seq, std::size_t packet, bool boundary,
               int skip = -1) {
  bool done = false;
  for (uint32_t s = 0; s < kImagesPerFrame; ++s) {
    if (static_cast<int>(s) == skip) continue;
    done |= feedSubPacket(a, subPacket(raw.data(), seq, s, 1000 + seq), packet, boundary);
  }
  return done;
}

bool sameFrame(const IsoFrameAssembler& a, const std::vector<uint8_t>& raw) {
  return a.frame() != nullptr && std::memcmp(a.frame(), raw.data(), kFrameBytes) == 0;
}

}  // namespace

TEST(Kinect2Assembler, FooterRoundTrip) {
  SubPacketFooter f;
  f.magic1 = 9;
  f.timestamp = 0xdeadbeef;
  f.sequence = 77;
  f.subsequence = 5;
  f.length = kImageBytes;
  uint8_t b[kFooterBytes];
  encodeFooter(f, b);
  const SubPacketFooter g = decodeFooter(b);
  EXPECT_EQ(g.timestamp, f.timestamp);
  EXPECT_EQ(g.sequence, 77u);
  EXPECT_EQ(g.subsequence, 5u);
  EXPECT_EQ(g.length, kImageBytes);
  EXPECT_EQ(g.magic1, 9u);
}

TEST(Kinect2Assembler, WholeFramesInAnyPacketSize) {
  const std::vector<uint8_t> f1 = randomFrame(1), f2 = randomFrame(2);
  // The endpoint's packet size without boundaries; an odd size that splits the footer, with boundaries.
  for (std::size_t packet : {std::size_t{kIsoPacketBytes}, std::size_t{1001}}) {
    IsoFrameAssembler a;
    ASSERT_EQ(a.reserve(), fw::Status::Ok);
    EXPECT_EQ(a.frame(), nullptr);
    ASSERT_TRUE(feedFrame(a, f1, 10, packet, packet != kIsoPacketBytes));
    EXPECT_TRUE(sameFrame(a, f1));
    EXPECT_EQ(a.frameSequence(), 10u);
    EXPECT_EQ(a.frameTimestamp(), 1010u);
    ASSERT_TRUE(feedFrame(a, f2, 11, packet, packet != kIsoPacketBytes));
    EXPECT_TRUE(sameFrame(a, f2));
    const AssemblerCounters& c = a.counters();
    EXPECT_EQ(c.frames, 2u);
    EXPECT_EQ(c.subpackets, 20u);
    EXPECT_EQ(c.incomplete + c.lost + c.bad_footer + c.short_subpackets + c.overflows + c.duplicates, 0u);
  }
}

TEST(Kinect2Assembler, ImagesInAnyOrder) {
  const std::vector<uint8_t> f1 = randomFrame(3);
  IsoFrameAssembler a;
  ASSERT_EQ(a.reserve(), fw::Status::Ok);
  bool done = false;
  for (int s = 9; s >= 0; --s) {
    EXPECT_FALSE(done);
    done = feedSubPacket(a, subPacket(f1.data(), 4, static_cast<uint32_t>(s), 0), kIsoPacketBytes, false);
  }
  EXPECT_TRUE(done);
  EXPECT_TRUE(sameFrame(a, f1));
}

TEST(Kinect2Assembler, MissingSubPacketDropsTheFrame) {
  const std::vector<uint8_t> f1 = randomFrame(1), f2 = randomFrame(2), f3 = randomFrame(3);
  IsoFrameAssembler a;
  ASSERT_EQ(a.reserve(), fw::Status::Ok);
  ASSERT_TRUE(feedFrame(a, f1, 1, kIsoPacketBytes, false));
  EXPECT_FALSE(feedFrame(a, f2, 2, kIsoPacketBytes, false, 4));
  EXPECT_TRUE(sameFrame(a, f1));  // the last whole frame stays; nothing of frame 2 handed on
  ASSERT_TRUE(feedFrame(a, f3, 3, kIsoPacketBytes, false));
  EXPECT_TRUE(sameFrame(a, f3));
  EXPECT_EQ(a.counters().incomplete, 1u);
  EXPECT_EQ(a.counters().frames, 2u);
  EXPECT_EQ(a.counters().lost, 0u);
}

TEST(Kinect2Assembler, CorruptedFooterIsCountedAndTheFrameDropped) {
  const std::vector<uint8_t> f1 = randomFrame(1), f2 = randomFrame(2);
  IsoFrameAssembler a;
  ASSERT_EQ(a.reserve(), fw::Status::Ok);
  for (uint32_t s = 0; s < kImagesPerFrame; ++s) {
    std::vector<uint8_t> sp = subPacket(f1.data(), 1, s, 0);
    if (s == 6) sp[kImageBytes + 20] ^= 0x40;  // the length field
    if (s == 7) sp[kImageBytes + 16] = 12;     // a sub-sequence out of range
    EXPECT_FALSE(feedSubPacket(a, sp, kIsoPacketBytes, false));
  }
  EXPECT_EQ(a.counters().bad_footer, 2u);
  ASSERT_TRUE(feedFrame(a, f2, 2, kIsoPacketBytes, false));
  EXPECT_TRUE(sameFrame(a, f2));
  EXPECT_EQ(a.counters().incomplete, 1u);
}

TEST(Kinect2Assembler, FailedAndShortPacketsResynchronise) {
  const std::vector<uint8_t> f1 = randomFrame(1), f2 = randomFrame(2), f3 = randomFrame(3);
  for (bool boundary : {false, true}) {
    IsoFrameAssembler a;
    ASSERT_EQ(a.reserve(), fw::Status::Ok);
    // Frame 1: sub-packet 3 loses its third packet (the transport reports it), sub-packet 8 arrives with
    // its second packet 100 bytes short (not reported).
    for (uint32_t s = 0; s < kImagesPerFrame; ++s) {
      const std::vector<uint8_t> sp = subPacket(f1.data(), 1, s, 0);
      for (std::size_t off = 0, k = 0; off < sp.size(); off += kIsoPacketBytes, ++k) {
        std::size_t n = sp.size() - off < kIsoPacketBytes ? sp.size() - off : kIsoPacketBytes;
        if (s == 3 && k == 2) {
          a.packetLost();
          continue;
        }
        if (s == 8 && k == 1) n -= 100;
        EXPECT_FALSE(a.feed(sp.data() + off, n));
      }
      if (boundary) a.feed(nullptr, 0);
    }
    EXPECT_EQ(a.frame(), nullptr);
    ASSERT_TRUE(feedFrame(a, f2, 2, kIsoPacketBytes, boundary));
    EXPECT_TRUE(sameFrame(a, f2));
    ASSERT_TRUE(feedFrame(a, f3, 3, kIsoPacketBytes, boundary));
    EXPECT_TRUE(sameFrame(a, f3));
    EXPECT_EQ(a.counters().lost_packets, 1u);
    EXPECT_GE(a.counters().short_subpackets, 1u);  // the short packet, and the rest of its sub-packet
    EXPECT_EQ(a.counters().incomplete, 1u);
    EXPECT_EQ(a.counters().frames, 2u);
  }
}

TEST(Kinect2Assembler, LostSequencesAndDuplicates) {
  const std::vector<uint8_t> f1 = randomFrame(1), f2 = randomFrame(2);
  IsoFrameAssembler a;
  ASSERT_EQ(a.reserve(), fw::Status::Ok);
  ASSERT_TRUE(feedFrame(a, f1, 100, kIsoPacketBytes, false));
  // A repeated image of the finished frame changes nothing.
  EXPECT_FALSE(feedSubPacket(a, subPacket(f2.data(), 100, 3, 0), kIsoPacketBytes, false));
  EXPECT_TRUE(sameFrame(a, f1));
  ASSERT_TRUE(feedFrame(a, f2, 104, kIsoPacketBytes, false));
  EXPECT_EQ(a.counters().lost, 3u);
  EXPECT_EQ(a.counters().duplicates, 1u);
  // A restart of the sensor's counter is not counted as thousands of lost frames.
  ASSERT_TRUE(feedFrame(a, f1, 0, kIsoPacketBytes, false));
  EXPECT_EQ(a.counters().lost, 3u);
  EXPECT_TRUE(sameFrame(a, f1));
}

TEST(Kinect2Assembler, FeedingAllocatesNothing) {
  const std::vector<uint8_t> f1 = randomFrame(1);
  std::vector<std::vector<uint8_t>> sps;
  for (uint32_t s = 0; s < kImagesPerFrame; ++s) sps.push_back(subPacket(f1.data(), 5, s, 0));
  IsoFrameAssembler a;
  ASSERT_EQ(a.reserve(), fw::Status::Ok);
  bool done = false;
  alloc_counter::arm();
  for (const auto& sp : sps) done |= feedSubPacket(a, sp, kIsoPacketBytes, true);
  alloc_counter::disarm();
  EXPECT_TRUE(done);
  EXPECT_EQ(alloc_counter::count(), 0u);
}
