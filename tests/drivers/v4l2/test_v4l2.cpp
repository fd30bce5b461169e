// V4L2 driver against an emulated /dev/video0 (umockdev): negotiation, MMAP and USERPTR streaming with
// pixel and timestamp checks, the dequeue watchdog, unplug/replug with capped backoff, ioctl faults.
// Runs only under umockdev's preload library (ctest sets LD_PRELOAD); otherwise every test SKIPs.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <functional>
#include <cstdio>
#include <memory>
#include <string>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/v4l2/v4l2_camera.hpp"
#include "tests/drivers/v4l2/fake_v4l2.hpp"
#include "tests/drivers/emulated_run.hpp"

namespace {

using drv::v4l2::IoMethod;
using drv::v4l2::V4l2Camera;
using drv::v4l2::V4l2Config;
using v4l2test::FakeCamera;

using emutest::preloadActive;  // umockdev intercepts open/ioctl on /dev/video0

class V4l2Test : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!preloadActive())
      GTEST_SKIP() << "not under umockdev's preload library (run through ctest, which sets LD_PRELOAD="
                      "libumockdev-preload.so.0, or under umockdev-wrapper)";
    std::string why;
    ASSERT_TRUE(webcam_.setUp(fake_, &why)) << why;
    io_ = std::make_unique<v4l2test::TestIo>(fake_);
    frame_ = std::make_unique<hal::VideoFrame>();
  }
  void TearDown() override { cam_.reset(); }
  V4l2Camera& make(IoMethod io, V4l2Config cfg = {}) {
    cfg.io = io;
    cam_ = std::make_unique<V4l2Camera>(*io_, clock_, cfg);
    return *cam_;
  }
  void set(const std::function<void(FakeCamera&)>& fn) {
    std::lock_guard<std::mutex> lock(fake_.m);
    fn(fake_);
  }
  // Checks the frame's pixels against the fake's pattern for sequence `seq`.
  void expectPattern(const hal::VideoFrame& f, uint32_t seq) {
    uint32_t bad = 0;
    for (uint32_t y = 0; y < f.height; y += 7)
      for (uint32_t x = 0; x < f.width; x += 5)
        if (f.luma[y * f.width + x] != v4l2test::patternLuma(x, y, seq)) ++bad;
    EXPECT_EQ(bad, 0u) << "sequence " << seq;
  }

  // Unplug removes the node (a re-open fails with ENOENT) and makes every ioctl on an open fd fail
  // with ENODEV, as the kernel does for a UVC camera pulled out mid-stream.
  void plug(bool in) { ASSERT_TRUE(v4l2test::plugEmulatedWebcam(webcam_.node(), fake_, in)) << webcam_.node(); }

  FakeCamera fake_;
  v4l2test::EmulatedWebcam webcam_;  // after the camera it serves: released before it
  std::unique_ptr<v4l2test::TestIo> io_;
  drv::ManualClock clock_{1'000'000'000};
  std::unique_ptr<V4l2Camera> cam_;
  std::unique_ptr<hal::VideoFrame> frame_;
};

TEST_F(V4l2Test, OpensNegotiatesAndStreamsUserPtr) {
  V4l2Camera& cam = make(IoMethod::UserPtr);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  EXPECT_STREQ(cam.info().driver, "uvcvideo");
  EXPECT_STREQ(cam.info().card, "Emulated Webcam");
  EXPECT_EQ(cam.info().mode.width, 640u);
  EXPECT_EQ(cam.info().mode.height, 480u);
  EXPECT_EQ(cam.info().mode.format, hal::VideoPixelFormat::Yuyv);
  EXPECT_EQ(cam.info().mode.fps, 30u);
  EXPECT_EQ(cam.bufferCount(), 4u);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  int64_t prev_t = 0;
  for (uint32_t i = 1; i <= 10; ++i) {
    ASSERT_EQ(cam.waitFrame(*frame_, 50'000'000), fw::Status::Ok) << i;
    EXPECT_EQ(frame_->sequence, i);
    EXPECT_EQ(frame_->width, 640u);
    EXPECT_EQ(frame_->source_format, hal::VideoPixelFormat::Yuyv);
    EXPECT_EQ(frame_->timestamp_monotonic, 1);
    EXPECT_EQ(frame_->t_capture_ns, 1'000'000'000 + int64_t{i} * 33'333'333 / 1000 * 1000);
    EXPECT_GT(frame_->t_capture_ns, prev_t);
    prev_t = frame_->t_capture_ns;
    expectPattern(*frame_, i);
  }
  EXPECT_EQ(cam.counters().frames, 10u);
  EXPECT_EQ(cam.counters().bad_frames, 0u);
  cam.close();
  EXPECT_FALSE(cam.streaming());
}

TEST_F(V4l2Test, StreamsMmapThroughTheSeam) {
  V4l2Camera& cam = make(IoMethod::Mmap);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  EXPECT_EQ(io_->maps, 4);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  for (uint32_t i = 1; i <= 6; ++i) {
    ASSERT_EQ(cam.waitFrame(*frame_, 50'000'000), fw::Status::Ok);
    expectPattern(*frame_, i);
  }
  cam.close();
  EXPECT_EQ(io_->unmaps, 4);
}

TEST_F(V4l2Test, FallsBackToGreyAt320) {
  set([](FakeCamera& f) { f.grey_only = true; });
  V4l2Camera& cam = make(IoMethod::UserPtr);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  EXPECT_EQ(cam.info().mode.width, 320u);
  EXPECT_EQ(cam.info().mode.format, hal::VideoPixelFormat::Grey8);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  ASSERT_EQ(cam.waitFrame(*frame_, 50'000'000), fw::Status::Ok);
  EXPECT_EQ(frame_->source_format, hal::VideoPixelFormat::Grey8);
  EXPECT_EQ(frame_->height, 240u);
  expectPattern(*frame_, 1);
}

TEST_F(V4l2Test, RefusedUserPtrIsUnsupported) {
  set([](FakeCamera& f) { f.no_userptr = true; });
  V4l2Camera& cam = make(IoMethod::UserPtr);
  EXPECT_EQ(cam.open(), fw::Status::Unsupported);
  EXPECT_GE(cam.counters().ioctl_errors, 1u);
}

TEST_F(V4l2Test, QueryCapFailureAndBusyFormat) {
  set([](FakeCamera& f) { f.fail_request = VIDIOC_QUERYCAP, f.fail_errno = EIO, f.fail_count = 1; });
  V4l2Camera& cam = make(IoMethod::UserPtr);
  EXPECT_EQ(cam.open(), fw::Status::IoError);
  set([](FakeCamera& f) { f.fail_request = VIDIOC_S_FMT, f.fail_errno = EBUSY, f.fail_count = 1; });
  EXPECT_EQ(cam.open(), fw::Status::Busy);
  EXPECT_EQ(cam.open(), fw::Status::Ok);  // the faults were one-shot: the next open works
}

TEST_F(V4l2Test, BadBuffersAreDroppedAndCounted) {
  V4l2Camera& cam = make(IoMethod::UserPtr);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  set([](FakeCamera& f) { f.error_flag_next = 1, f.short_next = 0; });
  EXPECT_EQ(cam.waitFrame(*frame_, 50'000'000), fw::Status::BadData);
  set([](FakeCamera& f) { f.short_next = 1; });
  EXPECT_EQ(cam.waitFrame(*frame_, 50'000'000), fw::Status::BadData);
  set([](FakeCamera& f) { f.fail_request = VIDIOC_DQBUF, f.fail_errno = EIO, f.fail_count = 1; });
  EXPECT_EQ(cam.waitFrame(*frame_, 50'000'000), fw::Status::IoError);
  EXPECT_EQ(cam.counters().bad_frames, 3u);
  // The dropped buffers went back to the device: streaming goes on.
  for (int i = 0; i < 8; ++i) ASSERT_EQ(cam.waitFrame(*frame_, 50'000'000), fw::Status::Ok) << i;
  EXPECT_EQ(cam.counters().frames, 8u);
}

TEST_F(V4l2Test, SequenceGapsAndTimestampKindAreCounted) {
  set([](FakeCamera& f) { f.sequence_step = 3, f.realtime_timestamps = true; });
  V4l2Camera& cam = make(IoMethod::UserPtr);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  for (int i = 0; i < 4; ++i) ASSERT_EQ(cam.waitFrame(*frame_, 50'000'000), fw::Status::Ok);
  EXPECT_EQ(cam.counters().sequence_gaps, 6u);  // 3 -> 6 -> 9 -> 12: two missing each time after the first
  EXPECT_EQ(cam.counters().non_monotonic_timestamps, 4u);
  EXPECT_EQ(frame_->timestamp_monotonic, 0);
  EXPECT_EQ(frame_->t_capture_ns, clock_.nowNs());  // the dequeue time stands in
}

TEST_F(V4l2Test, WatchdogRestartsAStalledStream) {
  V4l2Config cfg;
  cfg.watchdog_ns = 500'000'000;
  V4l2Camera& cam = make(IoMethod::UserPtr, cfg);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  ASSERT_EQ(cam.waitFrame(*frame_, 10'000'000), fw::Status::Ok);
  set([](FakeCamera& f) { f.stalled = true; });
  EXPECT_EQ(cam.waitFrame(*frame_, 10'000'000), fw::Status::Timeout);
  EXPECT_EQ(cam.counters().watchdog_restarts, 0u);
  clock_.advanceNs(600'000'000);
  EXPECT_EQ(cam.waitFrame(*frame_, 10'000'000), fw::Status::Timeout);
  EXPECT_EQ(cam.counters().watchdog_restarts, 1u);
  EXPECT_EQ(fake_.streamoffs, 1u);
  EXPECT_EQ(fake_.streamons, 2u);
  set([](FakeCamera& f) { f.stalled = false; });
  EXPECT_EQ(cam.waitFrame(*frame_, 10'000'000), fw::Status::Ok);
  EXPECT_EQ(cam.counters().timeouts, 2u);
}

TEST_F(V4l2Test, UnplugThenReplugWithCappedBackoff) {
  V4l2Config cfg;
  cfg.backoff_min_ns = 100'000'000;
  cfg.backoff_max_ns = 400'000'000;
  V4l2Camera& cam = make(IoMethod::UserPtr, cfg);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  ASSERT_EQ(cam.waitFrame(*frame_, 10'000'000), fw::Status::Ok);
  plug(false);
  EXPECT_EQ(cam.waitFrame(*frame_, 10'000'000), fw::Status::Disconnected);
  EXPECT_TRUE(cam.disconnected());
  EXPECT_EQ(cam.counters().disconnects, 1u);
  // Before the backoff has run out nothing is tried.
  const uint64_t ioctls = fake_.ioctls.load();
  EXPECT_EQ(cam.waitFrame(*frame_, 10'000'000), fw::Status::Disconnected);
  EXPECT_EQ(fake_.ioctls.load(), ioctls);
  // Each failed re-open doubles the wait, up to the cap.
  const int64_t expect[] = {200'000'000, 400'000'000, 400'000'000};
  for (int64_t e : expect) {
    clock_.advanceNs(cam.currentBackoffNs());
    EXPECT_EQ(cam.waitFrame(*frame_, 10'000'000), fw::Status::Disconnected);
    EXPECT_EQ(cam.currentBackoffNs(), e);
  }
  EXPECT_EQ(cam.counters().reconnect_failures, 3u);
  set([](FakeCamera& f) {
    f.streaming = false;
    f.nbuf = 0;
  });
  plug(true);
  clock_.advanceNs(cam.currentBackoffNs());
  ASSERT_EQ(cam.waitFrame(*frame_, 10'000'000), fw::Status::Ok);
  EXPECT_TRUE(cam.streaming());
  EXPECT_EQ(cam.counters().reconnects, 1u);
  EXPECT_EQ(cam.currentBackoffNs(), 100'000'000);
  expectPattern(*frame_, frame_->sequence);
}

TEST_F(V4l2Test, MissingDeviceIsDisconnected) {
  V4l2Config cfg;
  std::strcpy(cfg.device, "/dev/video7");
  V4l2Camera& cam = make(IoMethod::UserPtr, cfg);
  EXPECT_EQ(cam.open(), fw::Status::Disconnected);
  EXPECT_EQ(cam.waitFrame(*frame_, 1'000'000), fw::Status::NotReady);
}

}  // namespace
