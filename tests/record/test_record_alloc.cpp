// Zero heap allocations on the feeding side of the recorder and the black box in steady state, counted.
// malloc/calloc/realloc are wrapped at link time (which catches the statically linked firmware libraries)
// and the global operator new is replaced. Two counters: one for the feeding thread only (the I/O side,
// whose calls must never allocate), one for every thread of the process (the writer threads as well).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <memory>
#include <new>

#include "firmware/record/black_box.hpp"
#include "firmware/record/recorder.hpp"
#include "tests/record/record_test_util.hpp"

namespace {
std::atomic<bool> g_armed{false};
std::atomic<uint64_t> g_all{0};
thread_local bool t_feeder = false;
std::atomic<uint64_t> g_feeder{0};
void count() {
  if (!g_armed.load(std::memory_order_relaxed)) return;
  g_all.fetch_add(1, std::memory_order_relaxed);
  if (t_feeder) g_feeder.fetch_add(1, std::memory_order_relaxed);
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

using fw::Status;
using namespace fw::rec;

void arm() {
  g_all = 0;
  g_feeder = 0;
  t_feeder = true;
  g_armed = true;
}
void disarm() {
  g_armed = false;
  t_feeder = false;
}

TEST(RecordNoAlloc, CountersSeeAllocations) {
  arm();
  void* p = std::malloc(64);
  auto* q = new int(3);
  disarm();
  std::free(p);
  delete q;
  EXPECT_EQ(g_feeder.load(), 2u);
  EXPECT_EQ(g_all.load(), 2u);
}

hal::TofDeviceInfo simInfo(const drv::sim::SimTofCamera& cam) { return cam.info(); }

TEST(RecordNoAlloc, RecorderAndBlackBoxFeedingMakeNoHeapAllocation) {
  rectest::TempDir d;
  drv::ManualClock clock;
  auto cam = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
  auto f = std::make_unique<hal::TofFrame>();
  rt::PipelineParams p;
  RecorderConfig rc;
  Recorder rec(rc);
  BlackBoxConfig bc;
  bc.seconds = 1.0f;
  bc.post_frames = 5;
  bc.prefix_frames = 5;
  BlackBox bb(bc);
  fw::io::IoError e;
  ASSERT_EQ(rec.start(d.path("r.brec").c_str(), simInfo(*cam), p, &e), Status::Ok) << e.text;
  ASSERT_EQ(bb.start(d.dir().c_str(), simInfo(*cam), p, &e), Status::Ok) << e.text;
  ASSERT_EQ(cam->startStream(), Status::Ok);
  uint32_t pushed = 0, full = 0;
  rt::EyePositions eyes;
  // 40 frames of warm-up (the writer threads' first writes, the black box filling its history), then
  // 60 measured frames with face observations and a black-box trigger among them.
  for (uint32_t i = 0; i < 100; ++i) {
    if (i == 40) arm();
    if (i > 0) clock.advanceNs(cfg::kFramePeriodNs);
    ASSERT_EQ(cam->poll(*f), Status::Ok);
    for (Status s = rec.push(f->view(), clock.nowNs()); s != Status::Ok; s = rec.push(f->view(), clock.nowNs())) {
      ASSERT_EQ(s, Status::NoSpace);
      ++full;
      std::this_thread::yield();  // this test feeds losslessly; the I/O side would drop instead
    }
    for (Status s = bb.push(f->view(), clock.nowNs()); s != Status::Ok; s = bb.push(f->view(), clock.nowNs())) {
      ASSERT_EQ(s, Status::NoSpace);
      std::this_thread::yield();
    }
    eyes.t_ns = clock.nowNs();
    (void)rec.pushEyes(eyes);
    (void)bb.pushEyes(eyes);
    if (i == 70) {
      EXPECT_TRUE(bb.trigger(MarkReason::TrackingLost, f->seq, f->t_capture_ns));
    }
    ++pushed;
  }
  // Let the writer threads finish the measured frames (the dump included) while still counting.
  ASSERT_TRUE(rectest::waitFor([&] { return rec.queued() == 0 && bb.queued() == 0 && !bb.busy(); }));
  disarm();
  const uint64_t feeder = g_feeder.load(), all = g_all.load();
  ASSERT_EQ(rec.stop(&e), Status::Ok);
  ASSERT_EQ(bb.stop(&e), Status::Ok);
  EXPECT_EQ(rec.counters().frames_written, pushed);
  EXPECT_EQ(bb.counters().dumps, 1u) << "the measured window included a dump";
  std::printf("allocations while measured: feeding thread %llu, whole process %llu (ring-full retries %u)\n",
              (unsigned long long)feeder, (unsigned long long)all, full);
  EXPECT_EQ(feeder, 0u) << "push/pushEyes/trigger allocated";
  EXPECT_EQ(all, 0u) << "the writer threads allocated in steady state (frames, observations, a dump)";
}

}  // namespace
