// Zero heap allocations on the executive's (RT) thread in steady state, on the simulated board, paced and
// unpaced. malloc/calloc/realloc are wrapped at link time and operator new replaced; only calls made on
// the thread the board marks as its RT thread, after warm-up, are counted.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <memory>
#include <new>
#include <string>
#include <thread>
#include <unistd.h>

#include "firmware/board/sim_board.hpp"

namespace {
thread_local bool t_rt = false;
std::atomic<bool> g_armed{false};
std::atomic<uint64_t> g_rt_allocs{0};
void count() {
  if (t_rt && g_armed.load(std::memory_order_relaxed)) g_rt_allocs.fetch_add(1, std::memory_order_relaxed);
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

void markRt(void*) { t_rt = true; }
void* volatile g_sink = nullptr;

// Arms the counter once the board has done `warm` frames (background learnt, first hand frames seen).
void runCounted(bool paced, uint64_t frames, uint64_t warm, uint64_t* allocs, uint64_t* armed_frames) {
  auto b = std::make_unique<board::SimBoard>();
  board::SimBoardConfig c;
  c.pipeline.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  c.paced = paced;
  const std::string log = std::string("/tmp/backreach-alloc-") + (paced ? "paced" : "unpaced") + ".log";
  std::remove(log.c_str());
  c.log_path = log.c_str();
  c.journal = false;
  c.on_rt_thread = &markRt;
  ASSERT_EQ(b->injectStall("knn", 0, 0, 1), fw::Status::InvalidArg);  // not initialised: no stages yet
  const char* what = "";
  ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what;
  ASSERT_EQ(b->injectStall("knn", warm + 20, 50'000'000, 1), fw::Status::Ok);  // a miss record on the way
  g_rt_allocs = 0;
  std::thread arm([&] {
    while (b->framesDone() < warm) usleep(1000);
    g_armed = true;
  });
  EXPECT_EQ(b->run(frames), fw::Status::Ok);
  g_armed = false;
  arm.join();
  *allocs = g_rt_allocs.load();
  *armed_frames = frames - warm;
  EXPECT_GE(b->log()->counters().written, 1u);
  // Box2D's own allocations (inside libbox2d.so, which the link-time wrap cannot see) go to the physics
  // arena; none may have fallen back to the heap.
  const rt::phys::PhysicsStage* ph = b->physics();
  ASSERT_NE(ph, nullptr);
  const rt::phys::PhysicsCounters pc = ph->counters();
  EXPECT_EQ(pc.heap_fallbacks, 0u);
  std::printf("[ figures  ] physics: arena high-water %llu of %llu bytes, %llu Box2D allocations from the arena after init\n",
              (unsigned long long)pc.arena_high_water, (unsigned long long)pc.arena_limit,
              (unsigned long long)pc.arena_allocs_after_init);
}

TEST(BoardAlloc, CounterSeesRtThreadAllocations) {
  std::thread t([] {
    t_rt = true;
    g_rt_allocs = 0;
    g_armed = true;
    g_sink = std::malloc(16);  // stored through a volatile: the call cannot be optimised away
    g_armed = false;
    std::free(g_sink);
  });
  t.join();
  EXPECT_EQ(g_rt_allocs.load(), 1u);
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
