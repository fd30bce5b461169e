// The kiosk board with tof = Uvc (what `backreach run --board kiosk` runs with tof.driver = "uvc") against
// the emulated SR305 streaming in real time: the executive, the camera's I/O thread (supervised as tof_io)
// and the pipeline on the streamed frames, with faults injected while it runs (error-flagged and short
// buffers, an unplug and a replug under other node numbers). The driver's counters must show each fault,
// frames must flow again after the replug, and every frame the pipeline got must have been a whole one:
// the hand boxes published equal the pipeline's box on the same depth image read from its PGM file.
// Runs only under umockdev's preload library (ctest sets LD_PRELOAD); otherwise it SKIPs.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "firmware/boards/system.hpp"
#include "firmware/io/depth_image.hpp"
#include "rt_pipeline/pipeline.hpp"
#include "tests/drivers/emulated_run.hpp"
#include "tests/drivers/uvc_depth/sr305_window.hpp"

namespace {

using emutest::preloadActive;
using emutest::sleepMs;

TEST(BoardUvc, TheKioskRunsOnTheUvcCameraAndRecoversFromFaults) {
  if (!preloadActive()) GTEST_SKIP() << "not under umockdev's preload library (run through ctest)";
  // A 200x200 window of a real SR305 frame: hand and body.
  uvctest::Sr305Window w;
  std::string why;
  if (!uvctest::readSr305Window("110.pgm", &w, &why)) GTEST_SKIP() << why;
  const hal::TofIntrinsics k = w.k;

  boards::BoardConfig c;
  c.tof = boards::BoardConfig::Tof::Uvc;
  c.pipeline.background = false;
  c.pipeline.amplitude_min = 0;
  c.pipeline.rule = rt::ClusterRule::Nearest;
  c.pipeline.tracking = false;
  c.paced = true;
  c.rt_priority = 0;
  c.lock_memory = false;
  c.log_path = nullptr;
  c.journal = false;
  c.physics = false;
  c.uvc.width = c.uvc.height = 200;
  c.uvc.intrinsics = k;
  c.uvc.depth_unit_mm = 0.125f;
  c.uvc.backoff_initial_ns = 50'000'000;
  c.uvc.backoff_max_ns = 200'000'000;

  // The reference: the same pipeline on the depth image read from the file (as `backreach detect` does).
  fw::io::DepthPlanes planes;
  fw::ErrorText err;
  ASSERT_EQ(fw::io::backProjectDepth(w.mm, k, 1.0f, &planes, &err), fw::Status::Ok);
  drv::PosixClock clock;
  rt::PipelineParams rp = c.pipeline;
  rp.camera_to_display = c.tof_to_display;
  auto ref = std::make_unique<rt::Pipeline>(rp, clock);
  hal::TofFrameView view = planes.view();
  ASSERT_EQ(ref->reserveFor(view.width, view.height), fw::Status::Ok);
  view.intrinsics = k;
  rt::FrameResult rr;
  ASSERT_EQ(ref->processFrame(view, rr), fw::Status::Ok);
  ASSERT_TRUE(rr.detected) << "the reference finds no hand in the window";

  uvctest::RealTimeSr305 cam;
  cam.fake.depth_frames = {w.z16};
  ASSERT_TRUE(cam.start("SR305-K", "1-4", &why)) << why;
  uvctest::FakeUvcCamera& fake = cam.fake;
  uvctest::EmulatedUvc& emu = cam.emu;
  c.uvc_io = cam.io.get();
  std::snprintf(c.uvc.sysfs_root, sizeof c.uvc.sysfs_root, "%s", emu.sysfsRoot().c_str());

  auto b = std::make_unique<boards::System>();
  fw::ErrorText what;
  ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what.text;
  // An endless run, stopped once each phase has been seen (every wait bounded): on a loaded machine or
  // under emulation a fixed frame count could end before the faults were injected or the replug found.
  fw::Status rs = fw::Status::Ok;
  std::thread runner([&] { rs = b->run(0); });
  auto counters = [&] { return b->uvcCamera()->counters(); };
  auto waitFor = [&](auto done) {
    for (int i = 0; i < 6000 && !done(); ++i) sleepMs(10);  // at most 60 s per phase
  };
  waitFor([&] { return counters().frames >= 15; });
  {
    std::lock_guard<std::mutex> lock(fake.m);
    fake.error_flag_next = 3;
    fake.short_next = 2;
  }
  waitFor([&] { return counters().frames >= 25; });
  emu.unplug();
  waitFor([&] { return counters().disconnects >= 1; });
  sleepMs(300);
  const int second[uvctest::kSlots] = {-1, -1, 0, 1};
  emu.plug(0x8086, 0x0b48, "SR305-K", "1-4", second);
  waitFor([&] { return counters().reconnects >= 1; });
  const uint64_t at_replug = counters().frames;
  waitFor([&] { return counters().frames >= at_replug + 15 && b->handFrames() > 20; });
  b->requestStop();
  runner.join();
  ASSERT_EQ(rs, fw::Status::Ok);
  const drv::uvc::UvcCounters u = b->uvcCamera()->counters();
  char rep[512];
  b->uvcCamera()->report(rep, sizeof rep);
  std::printf(
      "[ figures  ] %s; frames %llu, error buffers %llu, short %llu, disconnects %llu, reconnects %llu, "
      "open failures %llu, ir %llu (unmatched %llu); executive frames %llu, hand frames %llu\n",
      rep, (unsigned long long)u.frames, (unsigned long long)u.error_buffers, (unsigned long long)u.short_buffers,
      (unsigned long long)u.disconnects, (unsigned long long)u.reconnects, (unsigned long long)u.open_failures,
      (unsigned long long)u.ir_frames, (unsigned long long)u.ir_unmatched,
      (unsigned long long)b->executive().counters().frames, (unsigned long long)b->handFrames());
  EXPECT_EQ(u.error_buffers, 3u);
  EXPECT_EQ(u.short_buffers, 2u);
  EXPECT_EQ(u.disconnects, 1u);
  EXPECT_EQ(u.reconnects, 1u);
  EXPECT_NE(std::string(rep).find("video2 Z16 200x200"), std::string::npos) << rep;  // found again under video2
  EXPECT_GT(u.frames, 40u);
  EXPECT_GT(b->handFrames(), 20u);
  // Every published box is the reference's: the scene's last hand box.
  rt::SceneSnapshot snap{};
  if (b->scene().update()) snap = b->scene().front();
  EXPECT_EQ(snap.hand, 1);
  EXPECT_EQ(std::memcmp(&snap.hand_box, &rr.box_display, sizeof rr.box_display), 0);
}

}  // namespace
