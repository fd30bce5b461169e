// Kinect v2 frame path: isochronous packets through the assembler into the raw ring, the decode side to the
// newest whole frame the executive polls; an incomplete frame never published; a full ring drops (and
// counts) the frame and never blocks the feeder; nothing allocated after start.
#include <gtest/gtest.h>

#include <vector>

#include "drivers/kinect2/depth_stream.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"
#include "tests/drivers/kinect2/kinect2_scene.hpp"
#include "tests/drivers/kinect2/kinect2_stream.hpp"

using namespace kinect2;

namespace {

struct World {
  DepthParams cam = kinect2_test::typicalParams();
  kinect2_test::Rays rays = kinect2_test::makeRays(cam);
  std::vector<uint8_t> p0 = kinect2_test::makeP0Answer(5);
  kinect2_test::Scene scene = kinect2_test::makeTestScene(rays);
  std::vector<uint8_t> raw = kinect2_test::renderRaw(scene, rays, p0, kinect2_test::SensorModel{});
};

// The sub-packets of frame `seq` (built before the allocation-free part of the test).
using Frame = std::vector<std::vector<uint8_t>>;
Frame subPackets(const std::vector<uint8_t>& raw, uint32_t seq) {
  Frame f;
  for (uint32_t k = 0; k < kImagesPerFrame; ++k) f.push_back(kinect2_test::subPacket(raw.data(), seq, k, seq * 100));
  return f;
}

// Feeds a frame (all images but `skip`) packet by packet.
void feedFrame(DepthStream& s, const Frame& frame, int64_t t, int skip = -1) {
  for (uint32_t k = 0; k < kImagesPerFrame; ++k) {
    if (static_cast<int>(k) == skip) continue;
    const std::vector<uint8_t>& sp = frame[k];
    for (std::size_t off = 0; off < sp.size(); off += kinect2_test::kIsoPacketBytes) {
      const std::size_t n = std::min<std::size_t>(kinect2_test::kIsoPacketBytes, sp.size() - off);
      s.onPacket(sp.data() + off, n, t);
    }
  }
}

}  // namespace

TEST(Kinect2Stream, NewestWholeFrameOnly) {
  const World w;
  DecoderOptions opt;
  opt.decimate = true;
  DepthStream s;
  ASSERT_EQ(s.start(w.cam, w.p0.data(), w.p0.size(), opt), fw::Status::Ok);
  hal::TofFrame out;
  ASSERT_EQ(out.reserve(s.width(), s.height()), fw::Status::Ok);
  EXPECT_EQ(s.poll(out), fw::Status::NotReady);

  // The same raw frame decoded directly: what the stream must hand on.
  DepthDecoder dec;
  hal::TofFrame expect;
  ASSERT_EQ(dec.start(w.cam, w.p0.data(), w.p0.size(), opt, expect), fw::Status::Ok);
  ASSERT_EQ(dec.decode(w.raw.data(), w.raw.size(), expect), fw::Status::Ok);

  const Frame f1 = subPackets(w.raw, 1), f2 = subPackets(w.raw, 2), f3 = subPackets(w.raw, 3),
              f4 = subPackets(w.raw, 4), f5 = subPackets(w.raw, 5);
  feedFrame(s, f1, 1000);
  EXPECT_EQ(s.poll(out), fw::Status::NotReady);  // assembled, not yet decoded: the feeder never decodes
  EXPECT_EQ(s.queued(), 1u);
  EXPECT_EQ(s.counters().decode_cpu_ns, 0u);
  EXPECT_TRUE(s.decodePending());
  const uint64_t cpu1 = s.counters().decode_cpu_ns;
  EXPECT_GT(cpu1, 0u);  // the decode thread's CPU time of that decode
  EXPECT_FALSE(s.decodePending());
  EXPECT_EQ(s.counters().decode_cpu_ns, cpu1);  // nothing decoded: no time added
  ASSERT_EQ(s.poll(out), fw::Status::Ok);
  EXPECT_EQ(out.seq, 1u);
  EXPECT_EQ(out.t_capture_ns, 1000);
  EXPECT_EQ(out.width, 256);
  EXPECT_EQ(out.height, 212);
  for (uint32_t i = 0; i < out.pixels(); ++i) ASSERT_EQ(out.z[i], expect.z[i]) << i;
  EXPECT_EQ(s.poll(out), fw::Status::NotReady);  // nothing newer

  // Frames 2 and 3 arrive before the next poll (the camera at 30 Hz, the executive slower): 3 is handed on.
  // Frame 4 lacks an image: never published.
  alloc_counter::arm();
  feedFrame(s, f2, 2000);
  feedFrame(s, f3, 3000);
  const bool decoded3 = s.decodePending();  // the newest of the two
  const bool more = s.decodePending();
  const fw::Status p3 = s.poll(out);
  feedFrame(s, f4, 4000, 7);
  const bool decoded4 = s.decodePending();
  const fw::Status p4 = s.poll(out);
  alloc_counter::disarm();
  EXPECT_EQ(alloc_counter::count(), 0u);
  EXPECT_EQ(p3, fw::Status::Ok);
  EXPECT_EQ(p4, fw::Status::NotReady);
  EXPECT_FALSE(decoded4);  // nothing was queued
  EXPECT_TRUE(decoded3);
  EXPECT_FALSE(more);
  EXPECT_EQ(out.seq, 3u);
  EXPECT_EQ(out.t_capture_ns, 3000);
  EXPECT_EQ(s.counters().decoded, 2u);  // 1 and 3
  EXPECT_EQ(s.counters().skipped, 1u);  // 2: a newer frame was queued behind it
  feedFrame(s, f5, 5000);
  EXPECT_TRUE(s.decodePending());
  ASSERT_EQ(s.poll(out), fw::Status::Ok);
  EXPECT_EQ(out.seq, 5u);
  EXPECT_EQ(s.assemblerCounters().incomplete, 1u);
  EXPECT_EQ(s.assemblerCounters().frames, 4u);
}

TEST(Kinect2Stream, AFullRawRingDropsAndCountsWithoutBlocking) {
  const World w;
  DecoderOptions opt;
  opt.decimate = true;
  DepthStream s;
  ASSERT_EQ(s.start(w.cam, w.p0.data(), w.p0.size(), opt), fw::Status::Ok);
  hal::TofFrame out;
  ASSERT_EQ(out.reserve(s.width(), s.height()), fw::Status::Ok);
  std::vector<Frame> frames;
  for (uint32_t q = 1; q <= kRawRingFrames + 2; ++q) frames.push_back(subPackets(w.raw, q));
  // The decoder stalls: the feeder fills the ring, then drops the frames that do not fit.
  alloc_counter::arm();
  for (uint32_t q = 0; q < frames.size(); ++q) feedFrame(s, frames[q], 1000 * (q + 1));
  const uint32_t queued = s.queued();
  uint32_t decoded = 0;
  while (s.decodePending()) ++decoded;
  const fw::Status p = s.poll(out);
  alloc_counter::disarm();
  EXPECT_EQ(alloc_counter::count(), 0u);
  EXPECT_EQ(queued, kRawRingFrames);
  EXPECT_EQ(decoded, 1u);  // the newest queued
  EXPECT_EQ(s.counters().ring_full, 2u);
  EXPECT_EQ(s.counters().skipped, kRawRingFrames - 1);
  EXPECT_EQ(s.counters().decoded, 1u);
  EXPECT_EQ(s.assemblerCounters().frames, kRawRingFrames + 2);
  ASSERT_EQ(p, fw::Status::Ok);
  EXPECT_EQ(out.seq, kRawRingFrames);  // the newest one that fitted
  // The ring has room again.
  const Frame next = subPackets(w.raw, kRawRingFrames + 3);
  feedFrame(s, next, 99'000);
  EXPECT_TRUE(s.decodePending());
  ASSERT_EQ(s.poll(out), fw::Status::Ok);
  EXPECT_EQ(out.seq, kRawRingFrames + 3);
  EXPECT_EQ(s.counters().ring_full, 2u);
}
