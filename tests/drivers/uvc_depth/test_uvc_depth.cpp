// The UVC depth camera driver against an emulated camera (umockdev + a sysfs tree of the test's own):
// device choice by VID:PID and serial, the nearest mode, Z16 to metres and back-projection (the same
// numbers as the depth image reader of `backreach detect`), infrared as amplitude, and the faults:
// no Z16 mode, no infrared, error-flagged and short buffers, sequence gaps, a stalled stream, unplug and
// replug under another node number with capped backoff. The state machine runs on the test's thread with
// a manual clock (step() by step()), so every figure is exact.
// Runs only under umockdev's preload library (ctest sets LD_PRELOAD); otherwise every test SKIPs.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/uvc_depth/uvc_depth_camera.hpp"
#include "drivers/uvc_depth/uvc_sysfs.hpp"
#include "firmware/io/depth_image.hpp"
#include "rt_pipeline/pipeline.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"
#include "tests/drivers/emulated_run.hpp"
#include "tests/drivers/uvc_depth/sr305_window.hpp"

namespace {

using drv::uvc::UvcDepthConfig;
using drv::uvc::UvcDepthStreamer;
using drv::uvc::UvcState;
using uvctest::FakeUvcCamera;

using emutest::preloadActive;

constexpr int kDepthIr[uvctest::kSlots] = {0, 1, -1, -1};

// A synthetic depth image: a tilted plane with a hole, in counts.
std::vector<uint16_t> planeImage(uint32_t w, uint32_t h, uint32_t k) {
  std::vector<uint16_t> z(size_t{w} * h);
  for (uint32_t v = 0; v < h; ++v)
    for (uint32_t u = 0; u < w; ++u)
      z[size_t{v} * w + u] = (u % 17 == 3) ? 0 : static_cast<uint16_t>(4000 + 3 * u + 5 * v + 11 * k);
  return z;
}

class UvcDepthTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!preloadActive())
      GTEST_SKIP() << "not under umockdev's preload library (run through ctest, which sets LD_PRELOAD="
                      "libumockdev-preload.so.0)";
    uvctest::sr305Modes(fake_);
    std::string why;
    ASSERT_TRUE(emu_.setUp(fake_, &why)) << why;
    io_ = std::make_unique<uvctest::UvcTestIo>(fake_);
    frame_ = std::make_unique<hal::TofFrame>();
    ASSERT_EQ(frame_->reserve(640, 480), fw::Status::Ok);
    cfg_.pid = drv::uvc::kSr305Pid;
    cfg_.width = 200, cfg_.height = 200, cfg_.fps = 30;
    cfg_.intrinsics = {238.0f, 238.5f, 99.5f, 101.25f};
    cfg_.depth_unit_mm = 0.125f;
    std::snprintf(cfg_.sysfs_root, sizeof cfg_.sysfs_root, "%s", emu_.sysfsRoot().c_str());
  }
  void TearDown() override { s_.reset(); }
  UvcDepthStreamer& make() {
    s_ = std::make_unique<UvcDepthStreamer>(*io_, clock_, cfg_);
    return *s_;
  }
  void set(const std::function<void(FakeUvcCamera&)>& fn) {
    std::lock_guard<std::mutex> lock(fake_.m);
    fn(fake_);
  }
  std::string report() {
    char r[512];
    s_->report(r, sizeof r);
    return r;
  }
  // Steps until a frame is handed over (at most n steps); the poll's status.
  fw::Status next(int n = 8) {
    for (int i = 0; i < n; ++i) {
      s_->step();
      const fw::Status st = s_->poll(*frame_);
      if (st != fw::Status::NotReady) return st;
    }
    return fw::Status::NotReady;
  }
  // The frame's planes against the back-projection of depth image `k` (and every valid pixel's amplitude
  // against the infrared pattern of frame `ir` when ir >= 0).
  void expectFrame(const hal::TofFrame& f, const std::vector<uint16_t>& z16, int64_t ir) {
    const hal::TofIntrinsics& k = cfg_.intrinsics;
    uint32_t bad = 0;
    for (uint32_t v = 0; v < f.height; ++v)
      for (uint32_t u = 0; u < f.width; ++u) {
        const size_t i = size_t{v} * f.width + u;
        const float z = float(z16[i]) * (0.125f * 1e-3f);
        const float x = (float(u) - k.cx) * z / k.fx, y = (float(v) - k.cy) * z / k.fy;
        if (f.z[i] != z || f.x[i] != x || f.y[i] != y) ++bad;
        if (std::fabs(f.distance_m[i] - std::sqrt(x * x + y * y + z * z)) > 1e-6f) ++bad;
        if (ir >= 0 && f.amplitude[i] != FakeUvcCamera::irValue(u, v, static_cast<uint64_t>(ir))) ++bad;
        if (ir >= 0 && !f.has_amplitude) ++bad;
        if (f.depth[i] != z16[i]) ++bad;  // the counts as they came, which recordings store
      }
    EXPECT_EQ(bad, 0u);
    EXPECT_TRUE(f.has_depth);
    EXPECT_EQ(f.depth_unit_mm, cfg_.depth_unit_mm);
    EXPECT_EQ(f.view().grey, nullptr) << "a Z16 camera has no grey plane";
    EXPECT_NE(f.view().depth, nullptr);
  }

  FakeUvcCamera fake_;
  uvctest::EmulatedUvc emu_;
  std::unique_ptr<uvctest::UvcTestIo> io_;
  drv::ManualClock clock_{1'000'000'000};
  UvcDepthConfig cfg_;
  std::unique_ptr<UvcDepthStreamer> s_;
  std::unique_ptr<hal::TofFrame> frame_;
};

TEST_F(UvcDepthTest, SysfsFindsTheCameraByIdsAndSerialNotByNodeOrder) {
  emu_.plugOther(0x046d, 0x0825, "WEBCAM", "1-1", 0);    // a webcam at video0
  emu_.plugOther(0x8086, 0x0b48, "OTHER305", "1-2", 1);  // another SR305 at video1
  const int roles[uvctest::kSlots] = {-1, -1, 0, 1};
  emu_.plug(0x8086, 0x0b48, "SR305-A", "1-3", roles);  // ours at video2 (depth) and video3
  drv::uvc::VideoNode nodes[8];
  ASSERT_EQ(drv::uvc::findNodes(emu_.sysfsRoot().c_str(), 0x8086, 0x0b48, "SR305-A", nodes, 8), 2u);
  EXPECT_STREQ(nodes[0].name, "video2");
  EXPECT_STREQ(nodes[1].name, "video3");
  EXPECT_STREQ(nodes[0].serial, "SR305-A");
  EXPECT_EQ(drv::uvc::findNodes(emu_.sysfsRoot().c_str(), 0x8086, 0x0b48, "", nodes, 8), 3u);
  EXPECT_EQ(drv::uvc::findNodes(emu_.sysfsRoot().c_str(), 0x8086, 0x0b07, "", nodes, 8), 0u);

  std::snprintf(cfg_.serial, sizeof cfg_.serial, "SR305-A");
  set([](FakeUvcCamera& c) { c.depth_frames = {planeImage(200, 200, 0)}; });
  UvcDepthStreamer& s = make();
  ASSERT_EQ(s.start(), fw::Status::Ok) << report();  // video0/1 answer ENODEV: they must not be used
  EXPECT_NE(report().find("video2 Z16 200x200@30"), std::string::npos) << report();
  EXPECT_NE(report().find("infrared video3 GREY"), std::string::npos) << report();
  EXPECT_STREQ(s.info().serial, "SR305-A");
  ASSERT_EQ(next(), fw::Status::Ok);
  expectFrame(*frame_, planeImage(200, 200, 0), 0);
}

TEST_F(UvcDepthTest, NearestSupportedModeIsChosenAndReported) {
  emu_.plug(0x8086, 0x0b48, "S", "1-2", kDepthIr);
  struct Case {
    uint32_t w, h, fps;
    const char* want;
  };
  // The frames are reserved for the configured size: the nearest mode that fits in it.
  const Case cases[] = {
      {330, 250, 50, "Z16 320x240@60 (asked 330x250@50)"},
      {330, 230, 29, "Z16 200x200@30 (asked 330x230@29)"}, // 320x240 would not fit
      {640, 480, 60, "Z16 640x480@60 (asked 640x480@60)"},
      {170, 130, 20, "Z16 160x120@30 (asked 170x130@20)"}
  };
  for (const Case& k : cases) {
    cfg_.width = k.w, cfg_.height = k.h, cfg_.fps = k.fps;
    UvcDepthStreamer& s = make();
    ASSERT_EQ(s.start(), fw::Status::Ok) << report();
    EXPECT_NE(report().find(k.want), std::string::npos) << report();
    ASSERT_EQ(next(), fw::Status::Ok);
    EXPECT_EQ(frame_->pixels(), uint32_t{s.info().width} * s.info().height);
    s.shutdown();
  }
  // Smaller than every mode: refused, naming the modes.
  cfg_.width = 150, cfg_.height = 110;
  UvcDepthStreamer& s = make();
  EXPECT_EQ(s.start(), fw::Status::NoSpace);
  EXPECT_NE(report().find("every Z16 mode is larger than the configured 150x110"), std::string::npos) << report();
  EXPECT_NE(report().find("Z16 160x120@30"), std::string::npos) << report();
}

TEST_F(UvcDepthTest, StreamsMetresAndInfraredWithBufferTimestamps) {
  emu_.plug(0x8086, 0x0b48, "S", "1-2", kDepthIr);
  set([](FakeUvcCamera& c) {
    c.depth_frames = {planeImage(200, 200, 0), planeImage(200, 200, 1), planeImage(200, 200, 2)};
  });
  UvcDepthStreamer& s = make();
  ASSERT_EQ(s.start(), fw::Status::Ok) << report();
  EXPECT_TRUE(s.hasInfrared());
  EXPECT_EQ(io_->maps, 8);  // four buffers on each node
  for (uint32_t i = 0; i < 7; ++i) {
    ASSERT_EQ(next(), fw::Status::Ok) << i;
    EXPECT_EQ(frame_->seq, i);
    EXPECT_EQ(frame_->width, 200);
    EXPECT_EQ(frame_->t_capture_ns, 5'000'000'000 + int64_t{i} * 33'333'333 / 1000 * 1000);
    EXPECT_EQ(frame_->intrinsics.fx, cfg_.intrinsics.fx);
    expectFrame(*frame_, planeImage(200, 200, i % 3), i);
  }
  const drv::uvc::UvcCounters c = s.counters();
  EXPECT_EQ(c.frames, 7u);
  EXPECT_EQ(c.ir_frames, 7u);
  EXPECT_EQ(c.ir_unmatched, 0u);
  EXPECT_EQ(c.seq_gaps, 0u);
  EXPECT_EQ(c.non_monotonic, 0u);
  s.shutdown();
  EXPECT_EQ(io_->unmaps, 8);
}

TEST_F(UvcDepthTest, StreamingAllocatesNothing) {
  emu_.plug(0x8086, 0x0b48, "S", "1-2", kDepthIr);
  set([](FakeUvcCamera& c) { c.depth_frames = {planeImage(200, 200, 0), planeImage(200, 200, 1)}; });
  UvcDepthStreamer& s = make();
  ASSERT_EQ(s.start(), fw::Status::Ok) << report();
  ASSERT_EQ(next(), fw::Status::Ok);
  // This thread runs the driver's I/O steps and the consumer's polls (umockdev answers on its own thread).
  alloc_counter::markThisThread();
  alloc_counter::arm();
  uint32_t got = 0;
  for (int i = 0; i < 20; ++i) got += next() == fw::Status::Ok;
  alloc_counter::disarm();
  alloc_counter::markThisThread(false);
  EXPECT_EQ(got, 20u);
  EXPECT_EQ(alloc_counter::markedCount(), 0u);
  EXPECT_EQ(s.counters().ir_frames, 21u);
}

TEST_F(UvcDepthTest, PlanesEqualTheDepthImageReaderOnRealSr305Data) {
  // A 200x200 window of a real SR305 frame (whole millimetres in the PGM; 1/8 mm counts on the wire).
  uvctest::Sr305Window w;
  std::string why;
  if (!uvctest::readSr305Window("110.pgm", &w, &why)) GTEST_SKIP() << why;
  const std::vector<uint16_t>& z16 = w.z16;
  cfg_.intrinsics = w.k;
  fw::io::DepthPlanes ref;
  fw::ErrorText err;
  ASSERT_EQ(fw::io::backProjectDepth(w.mm, cfg_.intrinsics, 1.0f, &ref, &err), fw::Status::Ok);
  emu_.plug(0x8086, 0x0b48, "S", "1-2", kDepthIr);
  set([&](FakeUvcCamera& c) { c.depth_frames = {z16}; });
  UvcDepthStreamer& s = make();
  ASSERT_EQ(s.start(), fw::Status::Ok) << report();
  ASSERT_EQ(next(), fw::Status::Ok);
  uint32_t diff = 0, valid = 0;
  for (size_t i = 0; i < ref.z.size(); ++i) {
    if (frame_->x[i] != ref.x[i] || frame_->y[i] != ref.y[i] || frame_->z[i] != ref.z[i]) ++diff;
    valid += ref.z[i] > 0;
  }
  EXPECT_EQ(diff, 0u);
  EXPECT_GT(valid, 1000u);  // the window holds part of the hand or body
}

TEST_F(UvcDepthTest, Y8iInfraredIsTheLeftImager) {
  // A D4xx-like infrared node: Y8I only (left and right 8-bit images interleaved; the fake's right bytes
  // differ from its left ones).
  set([](FakeUvcCamera& c) {
    c.node[1].modes = {
        {V4L2_PIX_FMT_Y8I, 640, 480, {30}},
        {V4L2_PIX_FMT_Y8I, 200, 200, {30}}
    };
    c.depth_frames = {planeImage(200, 200, 0), planeImage(200, 200, 1)};
  });
  emu_.plug(0x8086, 0x0b48, "S", "1-2", kDepthIr);
  UvcDepthStreamer& s = make();
  ASSERT_EQ(s.start(), fw::Status::Ok) << report();
  EXPECT_TRUE(s.hasInfrared());
  EXPECT_NE(report().find("infrared video1 Y8I"), std::string::npos) << report();
  for (uint32_t i = 0; i < 3; ++i) {
    ASSERT_EQ(next(), fw::Status::Ok) << i;
    expectFrame(*frame_, planeImage(200, 200, i % 2), i);  // amplitude: the left byte of each pixel
  }
  EXPECT_EQ(s.counters().ir_frames, 3u);
}

TEST_F(UvcDepthTest, InziCarriesDepthAndInfraredInOneBuffer) {
  // An SR300-like depth node offering INZI only (a 10-bit infrared plane, then the Z16 plane), no
  // infrared node: depth and amplitude both come from each buffer.
  const int roles[uvctest::kSlots] = {0, -1, -1, -1};
  set([](FakeUvcCamera& c) {
    c.node[0].modes = {
        {V4L2_PIX_FMT_INZI, 640, 480, {30}},
        {V4L2_PIX_FMT_INZI, 200, 200, {30}}
    };
    c.depth_frames = {planeImage(200, 200, 0), planeImage(200, 200, 1), planeImage(200, 200, 2)};
  });
  emu_.plug(0x8086, 0x0aa5, "S", "1-2", roles);
  cfg_.pid = drv::uvc::kSr300Pid;
  UvcDepthStreamer& s = make();
  ASSERT_EQ(s.start(), fw::Status::Ok) << report();
  EXPECT_TRUE(s.hasInfrared());
  EXPECT_NE(report().find("video0 INZI 200x200@30"), std::string::npos) << report();
  EXPECT_NE(report().find("infrared in the depth buffer"), std::string::npos) << report();
  EXPECT_EQ(io_->maps, 4);  // one stream
  auto expectIr = [&](uint64_t i) {
    uint32_t bad = 0;
    for (uint32_t v = 0; v < 200; ++v)
      for (uint32_t u = 0; u < 200; ++u)
        bad += frame_->amplitude[size_t{v} * 200 + u] != FakeUvcCamera::irValue10(u, v, i);
    EXPECT_TRUE(frame_->has_amplitude);
    EXPECT_EQ(bad, 0u) << "frame " << i;
  };
  for (uint32_t i = 0; i < 3; ++i) {
    ASSERT_EQ(next(), fw::Status::Ok) << i;
    EXPECT_EQ(frame_->seq, i);
    expectFrame(*frame_, planeImage(200, 200, i % 3), -1);
    expectIr(i);
  }
  // A buffer holding only its infrared plane is short: rejected, never handed over.
  set([](FakeUvcCamera& c) { c.short_next = 1; });
  ASSERT_EQ(next(), fw::Status::Ok);
  EXPECT_EQ(frame_->seq, 4u);
  expectFrame(*frame_, planeImage(200, 200, 4 % 3), -1);
  expectIr(4);
  const drv::uvc::UvcCounters c = s.counters();
  EXPECT_EQ(c.short_buffers, 1u);
  EXPECT_EQ(c.frames, 4u);
  EXPECT_EQ(c.ir_frames, 4u);
  EXPECT_EQ(c.ir_unmatched, 0u);
}

TEST_F(UvcDepthTest, ACameraWithoutZ16IsRefusedNamingItsModes) {
  set([](FakeUvcCamera& c) {
    c.node[0].modes = {
        {V4L2_PIX_FMT_YUYV, 640, 480, {30, 15}},
        {V4L2_PIX_FMT_GREY, 320, 240, {30}    }
    };
    c.node[1].modes = {
        {V4L2_PIX_FMT_MJPEG, 1280, 720, {30}}
    };
  });
  emu_.plug(0x8086, 0x0b48, "S", "1-2", kDepthIr);
  UvcDepthStreamer& s = make();
  EXPECT_EQ(s.start(), fw::Status::Unsupported);
  const std::string r = report();
  EXPECT_NE(r.find("no Z16 depth mode"), std::string::npos) << r;
  EXPECT_NE(r.find("video0: YUYV 640x480@30/15, GREY 320x240@30"), std::string::npos) << r;
  EXPECT_NE(r.find("video1: MJPG 1280x720@30"), std::string::npos) << r;
  EXPECT_EQ(s.counters().open_failures, 1u);
  EXPECT_EQ(s.state(), UvcState::Backoff);
}

TEST_F(UvcDepthTest, ACameraWithoutInfraredStreamsWithoutAmplitude) {
  const int roles[uvctest::kSlots] = {0, -1, -1, -1};
  emu_.plug(0x8086, 0x0b48, "S", "1-2", roles);
  set([](FakeUvcCamera& c) { c.depth_frames = {planeImage(200, 200, 0)}; });
  UvcDepthStreamer& s = make();
  ASSERT_EQ(s.start(), fw::Status::Ok) << report();
  EXPECT_FALSE(s.hasInfrared());
  EXPECT_NE(report().find("no infrared stream"), std::string::npos) << report();
  ASSERT_EQ(next(), fw::Status::Ok);
  expectFrame(*frame_, planeImage(200, 200, 0), -1);
  EXPECT_FALSE(frame_->has_amplitude);
  EXPECT_EQ(frame_->view().amplitude, nullptr);  // the pipeline's amplitude threshold does not apply
  EXPECT_EQ(s.counters().ir_unmatched, 0u);
}

TEST_F(UvcDepthTest, ErrorFlaggedAndShortBuffersNeverReachTheConsumer) {
  emu_.plug(0x8086, 0x0b48, "S", "1-2", kDepthIr);
  std::vector<std::vector<uint16_t>> imgs;
  for (uint32_t k = 0; k < 6; ++k) imgs.push_back(planeImage(200, 200, k));
  set([&](FakeUvcCamera& c) { c.depth_frames = imgs; });
  UvcDepthStreamer& s = make();
  ASSERT_EQ(s.start(), fw::Status::Ok) << report();
  ASSERT_EQ(next(), fw::Status::Ok);  // frame 0
  set([](FakeUvcCamera& c) { c.error_flag_next = 2, c.short_next = 1; });
  // Frames 1, 2 (error-flagged) and 3 (short) are rejected; frame 4 is the next one handed over.
  ASSERT_EQ(next(), fw::Status::Ok);
  EXPECT_EQ(frame_->seq, 4u);
  expectFrame(*frame_, imgs[4], 4);
  const drv::uvc::UvcCounters c = s.counters();
  EXPECT_EQ(c.error_buffers, 2u);
  EXPECT_EQ(c.short_buffers, 1u);
  EXPECT_EQ(c.frames, 2u);
  EXPECT_EQ(c.seq_gaps, 0u);  // rejected here, not lost upstream
  // The rejected buffers went back to the camera: streaming goes on.
  for (int i = 0; i < 6; ++i) ASSERT_EQ(next(), fw::Status::Ok) << i;
  EXPECT_EQ(s.counters().frames, 8u);
}

TEST_F(UvcDepthTest, SequenceGapsCountDroppedFrames) {
  emu_.plug(0x8086, 0x0b48, "S", "1-2", kDepthIr);
  set([](FakeUvcCamera& c) { c.sequence_step = 3; });
  UvcDepthStreamer& s = make();
  ASSERT_EQ(s.start(), fw::Status::Ok) << report();
  for (int i = 0; i < 4; ++i) ASSERT_EQ(next(), fw::Status::Ok);
  EXPECT_EQ(frame_->seq, 9u);            // 0, 3, 6, 9
  EXPECT_EQ(s.counters().seq_gaps, 6u);  // two missing before each of 3, 6, 9
}

TEST_F(UvcDepthTest, AStalledStreamIsRestartedByTheWatchdog) {
  emu_.plug(0x8086, 0x0b48, "S", "1-2", kDepthIr);
  cfg_.stall_timeout_ns = 500'000'000;
  UvcDepthStreamer& s = make();
  ASSERT_EQ(s.start(), fw::Status::Ok) << report();
  ASSERT_EQ(next(), fw::Status::Ok);
  set([](FakeUvcCamera& c) { c.stalled = true; });
  EXPECT_EQ(next(3), fw::Status::NotReady);
  EXPECT_EQ(s.counters().stalls, 0u);
  clock_.advanceNs(600'000'000);
  s.step();
  EXPECT_EQ(s.counters().stalls, 1u);
  EXPECT_EQ(fake_.node[0].streamoffs, 1u);
  EXPECT_EQ(fake_.node[0].streamons, 2u);
  EXPECT_EQ(fake_.node[1].streamons, 2u);  // the infrared stream restarts with it
  set([](FakeUvcCamera& c) { c.stalled = false; });
  ASSERT_EQ(next(), fw::Status::Ok);
  EXPECT_EQ(frame_->seq, 0u);  // a restarted stream counts from 0 again: not a gap
  EXPECT_EQ(s.counters().seq_gaps, 0u);
  EXPECT_EQ(s.state(), UvcState::Streaming);
}

TEST_F(UvcDepthTest, UnplugAndReplugUnderAnotherNodeWithCappedBackoff) {
  emu_.plug(0x8086, 0x0b48, "S", "1-2", kDepthIr);
  set([](FakeUvcCamera& c) { c.depth_frames = {planeImage(200, 200, 0)}; });
  cfg_.backoff_initial_ns = 100'000'000;
  cfg_.backoff_max_ns = 400'000'000;
  UvcDepthStreamer& s = make();
  ASSERT_EQ(s.start(), fw::Status::Ok) << report();
  ASSERT_EQ(next(), fw::Status::Ok);
  emu_.unplug();
  s.step();
  EXPECT_EQ(s.state(), UvcState::Backoff);
  EXPECT_EQ(s.counters().disconnects, 1u);
  EXPECT_EQ(s.poll(*frame_), fw::Status::Disconnected);
  // Each failed attempt doubles the wait, up to the cap.
  const int64_t expect[] = {400'000'000, 400'000'000, 400'000'000};
  EXPECT_EQ(s.currentBackoffNs(), 200'000'000);
  for (int64_t e : expect) {
    const uint64_t fails = s.counters().open_failures;
    for (int i = 0; i < 100 && s.counters().open_failures == fails; ++i) s.step();  // the clock moves in step()
    EXPECT_EQ(s.counters().open_failures, fails + 1);
    EXPECT_EQ(s.currentBackoffNs(), e);
  }
  EXPECT_NE(report().find("no video node of USB device 8086:0b48"), std::string::npos) << report();
  // Back, enumerated as video2 (depth) and video3 (infrared).
  const int roles[uvctest::kSlots] = {-1, -1, 0, 1};
  emu_.plug(0x8086, 0x0b48, "S", "1-2", roles);
  fw::Status st = fw::Status::NotReady;
  for (int i = 0; i < 100 && st != fw::Status::Ok; ++i) {
    s.step();
    st = s.poll(*frame_);
  }
  ASSERT_EQ(st, fw::Status::Ok) << report();
  EXPECT_EQ(s.counters().reconnects, 1u);
  EXPECT_NE(report().find("video2 Z16"), std::string::npos) << report();
  EXPECT_EQ(s.currentBackoffNs(), 100'000'000);
  expectFrame(*frame_, planeImage(200, 200, 0), 0);
}

TEST_F(UvcDepthTest, NoCameraYetIsNotReadyThenHotplugged) {
  UvcDepthStreamer& s = make();
  EXPECT_EQ(s.start(), fw::Status::NotReady);
  EXPECT_EQ(s.poll(*frame_), fw::Status::NotReady);  // never connected: not "disconnected"
  emu_.plug(0x8086, 0x0b48, "S", "1-2", kDepthIr);
  fw::Status st = fw::Status::NotReady;
  for (int i = 0; i < 100 && st != fw::Status::Ok; ++i) {
    s.step();
    st = s.poll(*frame_);
  }
  EXPECT_EQ(st, fw::Status::Ok) << report();
  EXPECT_EQ(s.counters().reconnects, 0u);
}

TEST_F(UvcDepthTest, CameraThreadDeliversFrames) {
  emu_.plug(0x8086, 0x0b48, "S", "1-2", kDepthIr);
  drv::PosixClock clock;
  drv::uvc::UvcDepthCamera cam(*io_, clock, cfg_);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  uint32_t got = 0;
  for (int i = 0; i < 5000 && got < 5; ++i) {
    if (cam.poll(*frame_) == fw::Status::Ok) ++got;
    struct timespec ts {
      0, 1'000'000
    };
    nanosleep(&ts, nullptr);
  }
  cam.close();
  EXPECT_EQ(got, 5u);
  EXPECT_GE(cam.counters().frames, 5u);
}

}  // namespace

namespace {

// The eight real SR305 frames of ../shared/data/sr305-hands, streamed by the emulated camera at 640x480 as
// Z16 in 1/8 mm with their intrinsics, through the driver into the pipeline: every frame's counts and box
// equal the same pipeline on the PGM file as `backreach detect` reads it (whole millimetres, depth unit 1).
TEST_F(UvcDepthTest, FullResolutionSr305FramesGiveTheBoxesOfDetectOnThePgms) {
  const std::string dir = std::string(BACKREACH_DATA_DIR) + "/sr305-hands/20210326-230536/";
  const char* names[] = {"30", "50", "70", "90", "110", "130", "150", "170"};
  std::vector<fw::io::Image16> imgs(8);
  std::vector<std::vector<uint16_t>> z16(8);
  for (int i = 0; i < 8; ++i) {
    fw::ErrorText err;
    const std::string p = dir + names[i] + ".pgm";
    if (fw::io::readDepthImage(p.c_str(), &imgs[i], &err) != fw::Status::Ok)
      GTEST_SKIP() << "no " << p << ": " << err.text;
    ASSERT_EQ(imgs[i].width, 640u);
    ASSERT_EQ(imgs[i].height, 480u);
    z16[i].resize(imgs[i].pixels.size());
    for (size_t k = 0; k < z16[i].size(); ++k) z16[i][k] = static_cast<uint16_t>(imgs[i].pixels[k] * 8);
  }
  // intrinsics.json of the data set.
  cfg_.intrinsics = {476.007f, 476.007f, 313.683f, 242.755f};
  cfg_.width = 640, cfg_.height = 480, cfg_.fps = 30;
  cfg_.depth_unit_mm = 0.125f;
  const int roles[uvctest::kSlots] = {0, -1, -1, -1};  // the data set has no infrared
  emu_.plug(0x8086, 0x0b48, "SR305", "1-2", roles);
  set([&](FakeUvcCamera& c) { c.depth_frames = z16; });
  UvcDepthStreamer& s = make();
  ASSERT_EQ(s.start(), fw::Status::Ok) << report();
  EXPECT_NE(report().find("Z16 640x480@30"), std::string::npos) << report();

  // `backreach detect`'s pipeline: one image, no background, no amplitude threshold without an amplitude.
  rt::PipelineParams p;
  p.background = false;
  p.amplitude_min = 0;
  drv::ManualClock pc(0);
  auto streamed = std::make_unique<rt::Pipeline>(p, pc);
  auto reference = std::make_unique<rt::Pipeline>(p, pc);
  ASSERT_EQ(streamed->reserveFor(640, 480), fw::Status::Ok);
  ASSERT_EQ(reference->reserveFor(640, 480), fw::Status::Ok);
  uint32_t hands = 0;
  for (int i = 0; i < 8; ++i) {
    ASSERT_EQ(next(), fw::Status::Ok) << i;
    ASSERT_EQ(frame_->seq, uint32_t(i));
    ASSERT_EQ(frame_->width, 640);
    fw::io::DepthPlanes planes;
    fw::ErrorText err;
    ASSERT_EQ(fw::io::backProjectDepth(imgs[i], cfg_.intrinsics, 1.0f, &planes, &err), fw::Status::Ok);
    hal::TofFrameView ref_view = planes.view();
    ref_view.intrinsics = cfg_.intrinsics;
    rt::FrameResult a, b;
    streamed->resetTracking();
    reference->resetTracking();
    ASSERT_EQ(streamed->processFrame(frame_->view(), a), fw::Status::Ok) << i;
    ASSERT_EQ(reference->processFrame(ref_view, b), fw::Status::Ok) << i;
    EXPECT_EQ(std::memcmp(&a.counts, &b.counts, sizeof a.counts), 0) << names[i];
    EXPECT_EQ(a.detected, b.detected) << names[i];
    EXPECT_EQ(std::memcmp(&a.raw, &b.raw, sizeof a.raw), 0) << names[i];
    EXPECT_EQ(a.counts.valid, b.counts.valid) << names[i];
    hands += b.detected;
    std::printf(
        "[ figures  ] %s.pgm: %u valid, %u cloud (stride %u), %u clusters, box %u points, %.3f x %.3f x %.3f m\n",
        names[i], b.counts.valid, b.counts.cloud, b.counts.downsample_stride, b.counts.clusters, b.raw.points,
        double(b.raw.extents[0]), double(b.raw.extents[1]), double(b.raw.extents[2]));
  }
  EXPECT_EQ(hands, 8u);  // a box on every frame (hand, or hand and body: the data set's README)
  EXPECT_EQ(s.counters().frames, 8u);
}

}  // namespace
