// Zero heap allocations per frame after start-up, counted. The test binary links tests/alloc_counter, which
// routes malloc/calloc/realloc (linker --wrap, which catches every call from the statically linked firmware
// libraries) and the global operator new through a counter armed only around the measured frames.
#include <gtest/gtest.h>

#include <cstdlib>
#include <memory>

#include "tests/reserved_frame.hpp"
#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "rt_pipeline/pipeline.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"

namespace {

TEST(NoAlloc, CounterSeesAllocations) {
  // The instrument itself works: an allocation while armed is counted, a malloc and a new once each
  // (stored through volatiles: the calls cannot be optimised away).
  alloc_counter::arm();
  void* volatile p = std::malloc(64);
  int* volatile q = new int(3);
  alloc_counter::disarm();
  std::free(p);
  delete q;
  EXPECT_EQ(alloc_counter::count(), 2u);
}

TEST(NoAlloc, DetectionFramePathMakesNoHeapAllocation) {
  drv::ManualClock clock;
  auto cam = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
  auto frame = testutil::reservedFrame();
  rt::PipelineParams p;
  p.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  p.camera_to_display = cam->cameraToDisplay();
  drv::PosixClock timing;
  auto pl = std::make_unique<rt::Pipeline>(p, timing);
  ASSERT_EQ(pl->reserveFor(cfg::kTofWidth, cfg::kTofHeight), fw::Status::Ok);
  ASSERT_EQ(cam->startStream(), fw::Status::Ok);
  rt::FrameResult r;
  uint32_t hands = 0;
  // Frames 0-59: background learning and no hand; then measured across approach, sweep and rotation,
  // including the worst-case frames of the loop.
  for (uint32_t i = 0; i < 400; ++i) {
    if (i == 60) alloc_counter::arm();
    if (i > 0) clock.advanceNs(cfg::kFramePeriodNs);
    ASSERT_EQ(cam->poll(*frame), fw::Status::Ok);
    ASSERT_EQ(pl->processFrame(frame->view(), r), fw::Status::Ok);
    hands += r.hand;
  }
  alloc_counter::disarm();
  EXPECT_GT(hands, 200u);  // the measured frames did real work
  EXPECT_EQ(alloc_counter::count(), 0u) << "heap allocations on the frame path";
}

TEST(NoAlloc, DetectionOn640x480FramesMakesNoHeapAllocation) {
  // A 640x480 depth camera (no amplitude plane), the whole frame in the foreground: the pipeline is
  // reserved for that mode at start-up, and its frames then allocate nothing.
  auto a = testutil::reservedFrame(640, 480);
  auto b = testutil::reservedFrame(640, 480);
  testutil::fillTiltedScene(*a, 640, 480, 0);
  testutil::fillTiltedScene(*b, 640, 480, 20);
  rt::PipelineParams p;
  p.background = false;
  p.amplitude_min = 0;
  drv::PosixClock timing;
  auto pl = std::make_unique<rt::Pipeline>(p, timing);
  ASSERT_EQ(pl->reserveFor(640, 480), fw::Status::Ok);
  rt::FrameResult r;
  uint32_t hands = 0;
  ASSERT_EQ(pl->processFrame(a->view(), r), fw::Status::Ok);  // warm-up
  alloc_counter::arm();
  for (uint32_t i = 0; i < 6; ++i) {
    ASSERT_EQ(pl->processFrame((i % 2 ? b : a)->view(), r), fw::Status::Ok);
    hands += r.detected;
  }
  alloc_counter::disarm();
  EXPECT_EQ(hands, 6u);
  EXPECT_LE(r.counts.cloud, p.point_budget) << "held to the point budget";
  EXPECT_EQ(r.counts.background, 640u * 480u) << "the whole frame was foreground";
  EXPECT_EQ(alloc_counter::count(), 0u) << "heap allocations on the 640x480 frame path";
}

TEST(NoAlloc, FrameHandOffCopiesIntoReservedPlanes) {
  // A 640x480 camera's frames, reserved at start-up; the hand-off copies (LatestSlot, poll) then allocate
  // nothing, whatever the mode.
  auto a = testutil::reservedFrame(640, 480);
  auto b = testutil::reservedFrame(640, 480);
  for (uint32_t i = 0; i < a->capacity(); ++i) a->z[i] = 1.0f + float(i % 101) * 1e-3f;
  alloc_counter::arm();
  for (int k = 0; k < 10; ++k) {
    a->seq = uint32_t(k);
    *b = *a;
  }
  alloc_counter::disarm();
  EXPECT_EQ(b->seq, 9u);
  EXPECT_EQ(b->z[640 * 480 - 1], a->z[640 * 480 - 1]);
  EXPECT_EQ(alloc_counter::count(), 0u) << "heap allocations copying reserved frames";
}

}  // namespace
