// Zero heap allocations on the executive's (RT) thread in steady state, on the simulated board, paced and
// unpaced. malloc/calloc/realloc are wrapped at link time and operator new replaced (tests/alloc_counter);
// only calls made on the thread the board marks as its RT thread (the marked-thread count), after warm-up,
// are counted.
#include <gtest/gtest.h>

#include <cstdlib>
#include <memory>
#include <string>
#include <thread>
#include <unistd.h>

#include "firmware/boards/system.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"

namespace {

void markRt(void*) { alloc_counter::markThisThread(); }
void* volatile g_sink = nullptr;

// Arms the counter once the board has done `warm` frames (background learnt, first hand frames seen).
void runCounted(bool paced, uint64_t frames, uint64_t warm, uint64_t* allocs, uint64_t* armed_frames) {
  auto b = std::make_unique<boards::System>();
  boards::BoardConfig c;
  c.pipeline.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  c.paced = paced;
  const std::string log = std::string("/tmp/backreach-alloc-") + (paced ? "paced" : "unpaced") + ".log";
  std::remove(log.c_str());
  c.log_path = log.c_str();
  c.journal = false;
  c.on_rt_thread = &markRt;
  ASSERT_EQ(b->injectStall("knn", 0, 0, 1), fw::Status::InvalidArg);  // not initialised: no stages yet
  fw::ErrorText what;
  ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what.text;
  ASSERT_EQ(b->injectStall("knn", warm + 20, 50'000'000, 1), fw::Status::Ok);  // a miss record on the way
  alloc_counter::reset();
  std::thread arm([&] {
    while (b->framesDone() < warm) usleep(1000);
    alloc_counter::arm();
  });
  EXPECT_EQ(b->run(frames), fw::Status::Ok);
  alloc_counter::disarm();
  arm.join();
  *allocs = alloc_counter::markedCount();
  *armed_frames = frames - warm;
  EXPECT_GE(b->log()->counters().written, 1u);
  // Box2D's own allocations (inside libbox2d.so, which the link-time wrap cannot see) go to the physics
  // arena; none may have fallen back to the heap.
  const rt::phys::PhysicsStage* ph = b->physics();
  ASSERT_NE(ph, nullptr);
  const rt::phys::PhysicsCounters pc = ph->counters();
  EXPECT_EQ(pc.heap_fallbacks, 0u);
  std::printf(
      "[ figures  ] physics: arena high-water %llu of %llu bytes, %llu Box2D allocations from the arena after init\n",
      (unsigned long long)pc.arena_high_water, (unsigned long long)pc.arena_limit,
      (unsigned long long)pc.arena_allocs_after_init);
}

TEST(BoardAlloc, CounterSeesRtThreadAllocations) {
  std::thread t([] {
    alloc_counter::markThisThread();
    alloc_counter::arm();
    g_sink = std::malloc(16);  // stored through a volatile: the call cannot be optimised away
    alloc_counter::disarm();
    std::free(g_sink);
  });
  t.join();
  EXPECT_EQ(alloc_counter::markedCount(), 1u);
}

// A board whose start fails is torn down cleanly: its GPIO lines, never opened or opened and failed, are
// not released (a sanitizer build sees any release of a line never requested, or of freed memory).
TEST(BoardAlloc, AFailedStartIsTornDownCleanly) {
  {
    auto b = std::make_unique<boards::System>();
    boards::BoardConfig c;
    c.journal = false;
    c.log_path = nullptr;
    c.gpio_chip = "/nonexistent/gpiochip0";  // the heartbeat line's open fails; the LED line is never tried
    fw::ErrorText what;
    EXPECT_EQ(b->init(c, &what), fw::Status::IoError);
    EXPECT_NE(std::string(what.text).find("/nonexistent/gpiochip0"), std::string::npos) << what.text;
  }
  {
    auto b = std::make_unique<boards::System>();
    boards::BoardConfig c;
    c.journal = false;
    c.log_path = nullptr;
    c.sensor_fault_count = app::kMaxFaceLost + 1;  // one face-lost fault too many: refused at start
    for (uint32_t f = 0; f < c.sensor_fault_count; ++f) {
      c.sensor_faults[f].kind = drv::sim::SensorFault::kFaceLost;
      c.sensor_faults[f].first_frame = 10 * f;
    }
    fw::ErrorText what;
    EXPECT_EQ(b->init(c, &what), fw::Status::InvalidArg);
    EXPECT_NE(std::string(what.text).find("face-lost"), std::string::npos) << what.text;
  }
}

TEST(BoardAlloc, UnpacedSteadyStateMakesNoHeapAllocationOnTheRtThread) {
  uint64_t allocs = 1, frames = 0;
  runCounted(false, 400, 80, &allocs, &frames);
  std::printf("[ figures  ] %llu RT-thread allocations over %llu unpaced frames\n", (unsigned long long)allocs,
              (unsigned long long)frames);
  EXPECT_EQ(allocs, 0u);
}

TEST(BoardAlloc, PacedSteadyStateMakesNoHeapAllocationOnTheRtThread) {
  uint64_t allocs = 1, frames = 0;
  runCounted(true, 200, 80, &allocs, &frames);
  std::printf("[ figures  ] %llu RT-thread allocations over %llu paced frames\n", (unsigned long long)allocs,
              (unsigned long long)frames);
  EXPECT_EQ(allocs, 0u);
}

}  // namespace
