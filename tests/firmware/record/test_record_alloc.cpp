// Zero heap allocations on the feeding side of the recorder and the black box in steady state, counted.
// malloc/calloc/realloc are wrapped at link time (which catches the statically linked firmware libraries)
// and the global operator new is replaced (tests/alloc_counter). Two counts: one for the feeding thread only
// (marked: the I/O side, whose calls must never allocate), one for every thread of the process (the writer
// threads as well).
#include <gtest/gtest.h>

#include <cstdlib>
#include <memory>

#include "tests/reserved_frame.hpp"
#include "firmware/record/black_box.hpp"
#include "firmware/record/recorder.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"
#include "tests/firmware/record/record_test_util.hpp"

namespace {

using fw::Status;
using namespace fw::rec;

// Counts from here, this (the feeding) thread marked.
void arm() {
  alloc_counter::markThisThread(true);
  alloc_counter::arm();
}
void disarm() {
  alloc_counter::disarm();
  alloc_counter::markThisThread(false);
}

TEST(RecordNoAlloc, CountersSeeAllocations) {
  // A malloc and a new, once each (stored through volatiles: the calls cannot be optimised away).
  arm();
  void* volatile p = std::malloc(64);
  int* volatile q = new int(3);
  disarm();
  std::free(p);
  delete q;
  EXPECT_EQ(alloc_counter::markedCount(), 2u);
  EXPECT_EQ(alloc_counter::count(), 2u);
}

hal::TofDeviceInfo simInfo(const drv::sim::SimTofCamera& cam) { return cam.info(); }

//! `native`: the frames are a Z16 camera's (depth counts, 8-bit infrared), recorded as such.
void feedsWithoutAllocation(bool native) {
  rectest::TempDir d;
  drv::ManualClock clock;
  auto cam = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
  auto f = testutil::reservedFrame();
  rt::PipelineParams p;
  RecorderConfig rc;
  Recorder rec(rc);
  BlackBoxConfig bc;
  bc.seconds = 1.0f;
  bc.post_frames = 5;
  bc.prefix_frames = 5;
  BlackBox bb(bc);
  fw::ErrorText e;
  hal::TofDeviceInfo info = simInfo(*cam);
  info.depth_counts = native;
  ASSERT_EQ(rec.start(d.path("r.brec").c_str(), info, p, &e), Status::Ok) << e.text;
  ASSERT_EQ(bb.start(d.dir().c_str(), info, p, &e), Status::Ok) << e.text;
  ASSERT_EQ(cam->startStream(), Status::Ok);
  uint32_t pushed = 0, full = 0;
  rt::EyePositions eyes;
  // 40 frames of warm-up (the writer threads' first writes, the black box filling its history), then
  // 60 measured frames with face observations and a black-box trigger among them.
  for (uint32_t i = 0; i < 100; ++i) {
    if (i == 40) arm();
    if (i > 0) clock.advanceNs(cfg::kFramePeriodNs);
    ASSERT_EQ(cam->poll(*f), Status::Ok);
    if (native) rectest::syntheticNativeFrame(i, f->width, f->height, 8, *f);
    ASSERT_EQ(f->view().depth != nullptr, native);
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
  const uint64_t feeder = alloc_counter::markedCount(), all = alloc_counter::count();
  ASSERT_EQ(rec.stop(&e), Status::Ok);
  ASSERT_EQ(bb.stop(&e), Status::Ok);
  EXPECT_EQ(rec.counters().frames_written, pushed);
  EXPECT_EQ(bb.counters().dumps, 1u) << "the measured window included a dump";
  std::printf("allocations while measured: feeding thread %llu, whole process %llu (ring-full retries %u)\n",
              (unsigned long long)feeder, (unsigned long long)all, full);
  EXPECT_EQ(feeder, 0u) << "push/pushEyes/trigger allocated";
  EXPECT_EQ(all, 0u) << "the writer threads allocated in steady state (frames, observations, a dump)";
}

TEST(RecordNoAlloc, RecorderAndBlackBoxFeedingMakeNoHeapAllocation) { feedsWithoutAllocation(false); }
TEST(RecordNoAlloc, NativeFramesAreFedAndCompressedWithoutHeapAllocation) { feedsWithoutAllocation(true); }

}  // namespace
