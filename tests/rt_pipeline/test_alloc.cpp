// Zero heap allocations per frame after start-up, counted. The test binary links tests/alloc_counter, which
// routes malloc/calloc/realloc (linker --wrap, which catches every call from the statically linked firmware
// libraries) and the global operator new through a counter armed only around the measured frames.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <cstdio>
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

// Under user-mode emulation (the arm64 build under qemu, 10-50x slower) the frames are sampled: the
// background is learned from the first kLearnFrames frames, and the measured span (frames 60-400, the
// same as on the host) is sampled every kStride-th frame, so that the frame path still runs every stage on
// frames of every phase of the hand script (approach, sweep, rotation) in a fraction of the time. The host
// learns from 50 frames and measures every frame.
#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define NOALLOC_SAMPLED 1  // a sanitizer build is as slow: the same sampled span
#endif
#endif
#if defined(BACKREACH_EMULATED) || defined(NOALLOC_SAMPLED)
constexpr uint32_t kStride = 17;
constexpr uint32_t kLearnFrames = 20;
#else
constexpr uint32_t kStride = 1;
constexpr uint32_t kLearnFrames = 60;
#endif

TEST(NoAlloc, DetectionFramePathMakesNoHeapAllocation) {
  drv::ManualClock clock;
  auto cam = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
  auto frame = testutil::reservedFrame();
  rt::PipelineParams p;
  p.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  p.camera_to_display = cam->cameraToDisplay();
  if (p.background_frames > kLearnFrames) p.background_frames = kLearnFrames;
  drv::PosixClock timing;
  auto pl = std::make_unique<rt::Pipeline>(p, timing);
  ASSERT_EQ(pl->reserveFor(cfg::kTofWidth, cfg::kTofHeight), fw::Status::Ok);
  ASSERT_EQ(cam->startStream(), fw::Status::Ok);
  rt::FrameResult r;
  uint32_t hands = 0, measured = 0, approach = 0, sweep = 0, rotate = 0, outliers_run = 0, max_cloud = 0;
  // Frames 0-59: background learning and no hand; then measured across approach, sweep and rotation,
  // including the worst-case frames of the loop.
  auto next = [](uint32_t i) { return i + 1 < kLearnFrames ? i + 1 : (i < 60 ? 60 : i + kStride); };
  for (uint32_t i = 0, prev = 0; i < 400; prev = i, i = next(i)) {
    if (i == 60) alloc_counter::arm();
    if (i > 0) clock.advanceNs(cfg::kFramePeriodNs * (i - prev));
    ASSERT_EQ(cam->poll(*frame), fw::Status::Ok);
    ASSERT_EQ(frame->seq, i) << "the camera skipped to the sampled frame";
    ASSERT_EQ(pl->processFrame(frame->view(), r), fw::Status::Ok);
    hands += r.hand;
    if (i < 60) continue;
    ++measured;
    const char* phase = drv::sim::scriptPhaseName(i);
    approach += std::strcmp(phase, "approach") == 0 && r.detected;
    sweep += std::strcmp(phase, "sweep") == 0 && r.detected;
    rotate += std::strcmp(phase, "rotate") == 0 && r.detected;
    outliers_run += r.counts.inliers > 0 && r.counts.inliers < r.counts.cloud;
    max_cloud = r.counts.cloud > max_cloud ? r.counts.cloud : max_cloud;  // reported
  }
  alloc_counter::disarm();
  // The measured frames did real work: as large a share with a hand as the host's 200 of 340, a detection
  // in each phase and points removed as outliers on every measured frame with a hand.
  EXPECT_GT(hands * 340, 200u * measured) << hands << " hands in " << measured << " measured frames";
  EXPECT_GT(approach, 0u);
  EXPECT_GT(sweep, 0u);
  EXPECT_GT(rotate, 0u);
  EXPECT_GT(outliers_run, 0u);
  std::printf("measured %u frames (every %u), %u with a hand, largest cloud %u points\n", measured, kStride, hands,
              max_cloud);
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
