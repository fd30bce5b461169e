// Zero heap allocations per frame after start-up, counted. The test binary routes malloc/calloc/realloc
// (linker --wrap, which catches every call from the statically linked firmware libraries) and the
// global operator new through counters that are armed only around the measured frames.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <memory>
#include <new>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "rt_pipeline/pipeline.hpp"

namespace {
std::atomic<bool> g_armed{false};
std::atomic<uint64_t> g_allocs{0};
void count() {
  if (g_armed.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

extern "C" {
void* __real_malloc(size_t);
void* __real_calloc(size_t, size_t);
void* __real_realloc(void*, size_t);
void* __wrap_malloc(size_t n) {
  count();
  return __real_malloc(n);
}
void* __wrap_calloc(size_t a, size_t b) {
  count();
  return __real_calloc(a, b);
}
void* __wrap_realloc(void* p, size_t n) {
  count();
  return __real_realloc(p, n);
}
}

void* operator new(size_t n) {
  count();
  void* p = std::malloc(n ? n : 1);
  if (!p) std::abort();
  return p;
}
void* operator new[](size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }

namespace {

TEST(NoAlloc, CounterSeesAllocations) {
  // The instrument itself works: an allocation while armed is counted.
  g_allocs = 0;
  g_armed = true;
  void* p = std::malloc(64);
  auto* q = new int(3);
  g_armed = false;
  std::free(p);
  delete q;
  EXPECT_EQ(g_allocs.load(), 2u);
}

TEST(NoAlloc, DetectionFramePathMakesNoHeapAllocation) {
  drv::ManualClock clock;
  auto cam = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
  auto frame = std::make_unique<hal::TofFrame>();
  rt::PipelineParams p;
  p.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  p.camera_to_display = cam->cameraToDisplay();
  drv::PosixClock timing;
  auto pl = std::make_unique<rt::Pipeline>(p, timing);
  ASSERT_EQ(cam->startStream(), fw::Status::Ok);
  rt::FrameResult r;
  uint32_t hands = 0;
  // Frames 0-59: background learning and no hand; then measured across approach, sweep and rotation,
  // including the worst-case frames of the loop.
  for (uint32_t i = 0; i < 400; ++i) {
    if (i == 60) {
      g_allocs = 0;
      g_armed = true;
    }
    if (i > 0) clock.advanceNs(cfg::kFramePeriodNs);
    ASSERT_EQ(cam->poll(*frame), fw::Status::Ok);
    ASSERT_EQ(pl->processFrame(frame->view(), r), fw::Status::Ok);
    hands += r.hand;
  }
  g_armed = false;
  EXPECT_GT(hands, 200u);  // the measured frames did real work
  EXPECT_EQ(g_allocs.load(), 0u) << "heap allocations on the frame path";
}

}  // namespace
