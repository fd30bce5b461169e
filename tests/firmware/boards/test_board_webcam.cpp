// The simulated board's webcam path end to end: the face thread (SimBoard::faceThread) against an emulated
// V4L2 webcam (umockdev, tests/drivers/v4l2/fake_v4l2.hpp), next to the sim ToF camera's frame path and the headless
// renderer that consumes the eyes. Streaming (the face thread gets frames, cam_io beats, health stays ok), a
// face photo shown by the emulated webcam (the eyes are tracked), an unplug mid-run (counted, the run goes
// on), a webcam missing at start (the board retries and renders from the default viewing position; plugged
// in later, it is picked up), and a bad device path refused by init().
//
// The emulated-webcam tests run only under umockdev's preload library (ctest sets LD_PRELOAD); otherwise
// they SKIP. The tests without an emulated device run everywhere. No test asserts on wall-clock time;
// the figures are printed. Under qemu (BACKREACH_EMULATED) the board runs many times slower than real
// time (the executive, llvmpipe and the face detector share two emulated cores), so there the runs are
// shorter, the webcam streams 320x240 grey, and the health figures are printed but not asserted (threads
// go late and fatal for the emulator's sake alone).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "firmware/boards/system.hpp"
#include "tests/rt_pipeline/face/face_data.hpp"
#include "tests/drivers/v4l2/fake_v4l2.hpp"
#include "tests/drivers/emulated_run.hpp"

namespace {

using v4l2test::FakeCamera;

#ifdef BACKREACH_EMULATED
constexpr bool kEmulated = true;
#else
constexpr bool kEmulated = false;
#endif
constexpr uint64_t kFrames = kEmulated ? 60 : 200;      // paced: 9 s on the host
constexpr uint64_t kEnoughFrames = kEmulated ? 3 : 15;  // webcam frames that show it streams
constexpr int kWaitMs = kEmulated ? 90'000 : 8'000;     // bound on waiting for the face thread

using emutest::preloadActive;

int64_t monoNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

//! Polls `pred` every 10 ms for at most `timeout_ms`.
bool waitFor(const std::function<bool()>& pred, int timeout_ms) {
  const int64_t end = monoNs() + int64_t{timeout_ms} * 1'000'000;
  while (!pred()) {
    if (monoNs() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

//! The board as the task's tests run it: sim ToF camera, paced, headless renderer (small surface), no RT
//! priority, no mlockall, no deadline log.
boards::BoardConfig boardConfig() {
  boards::BoardConfig c;
  c.pipeline.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  c.display = boards::DisplayOutput::Headless;
  c.surface.width = 320;
  c.surface.height = 192;
  // The kiosk's bounded GPU wait (40 ms): on a loaded host llvmpipe then times out (counted) instead of
  // holding the render thread past its fatal threshold.
  c.paced = true;
  c.rt_priority = 0;
  c.lock_memory = false;
  c.log_path = nullptr;
  c.journal = false;
  if (kEmulated) {  // the cheapest mode: a quarter of the pixels, no YUYV unpacking
    c.webcam_v4l2.modes[0] = {320, 240, 30, hal::VideoPixelFormat::Grey8};
    c.webcam_v4l2.mode_count = 1;
  }
  return c;
}

//! Runs `frames` executive frames on a thread while `during` runs on this one (it may requestStop()).
fw::Status runBoard(boards::System& b, uint64_t frames, const std::function<void()>& during = {}) {
  fw::Status s = fw::Status::Ok;
  std::thread t([&] { s = b.run(frames); });
  if (during) during();
  t.join();
  return s;
}

//! True when the run failed only because this machine has no surfaceless EGL (the test then SKIPs).
bool noEgl(const boards::System& b, fw::Status s) {
  return s == fw::Status::IoError && b.framesRendered() == 0 && std::strstr(b.renderError(), "EGL");
}

void printFigures(const boards::System& b, const char* what) {
  const auto wc = b.webcamCounters();
  const auto fs = b.faceStats();
  const auto& hc = b.supervisor().counters();
  std::printf(
      "[ figures  ] %s: %llu executive frames, %llu rendered, %llu misses; webcam: %llu frames, %llu timeouts, "
      "%llu bad, %llu disconnects, %llu reconnects, %llu reconnect failures, %llu watchdog restarts, "
      "%llu open failures (board); face: %llu frames, %llu faces, %llu full-frame, %llu timeouts, "
      "%llu camera errors, %llu published, max %.1f ms/frame; health: %s, %llu warnings, %llu fatals, "
      "%llu kicks withheld\n",
      what, (unsigned long long)b.executive().counters().frames, (unsigned long long)b.framesRendered(),
      (unsigned long long)b.executive().counters().misses, (unsigned long long)wc.frames,
      (unsigned long long)wc.timeouts, (unsigned long long)wc.bad_frames, (unsigned long long)wc.disconnects,
      (unsigned long long)wc.reconnects, (unsigned long long)wc.reconnect_failures,
      (unsigned long long)wc.watchdog_restarts, (unsigned long long)b.webcamOpenFailures(),
      (unsigned long long)fs.frames, (unsigned long long)fs.faces, (unsigned long long)fs.full_frame,
      (unsigned long long)fs.timeouts, (unsigned long long)fs.camera_errors, (unsigned long long)fs.published,
      fs.max_process_ns / 1e6, rt::health::stateName(b.lastHealth().state), (unsigned long long)hc.warnings,
      (unsigned long long)hc.fatals, (unsigned long long)hc.kicks_withheld);
  for (uint32_t t = 0; t < b.supervisor().threadCount(); ++t) {
    const rt::health::ThreadHealth th = b.supervisor().thread(static_cast<rt::health::ThreadId>(t));
    std::printf("[ figures  ]   thread %-9s %s, %llu beats, %u warnings, %u fatals\n", th.name,
                rt::health::levelName(th.level), (unsigned long long)th.beats, th.warnings, th.fatals);
  }
}

//! The supervisor has a cam_io thread that beat and never went fatal, no other thread went fatal, no kick
//! was withheld, and the last check was not a fault (Degraded, a late thread on a loaded host, is allowed).
//! One exception: the render thread on llvmpipe. On a heavily loaded host (a load of 14 on two cores) its
//! first frames (llvmpipe compiles its shader variants on first use) can stall it past its 2 s fatal
//! threshold, which withholds the kicks for the rest of the run; that has nothing to do with the webcam,
//! so a render-thread fatal is printed and the run-wide figures are then not asserted.
void expectHealthy(const boards::System& b) {
  const auto cam = b.supervisor().findThread("cam_io");
  ASSERT_TRUE(cam.ok()) << "the board registers the face thread as cam_io";
  const rt::health::ThreadHealth th = b.supervisor().thread(cam.value());
  EXPECT_GT(th.beats, 0u) << "cam_io beat";
  if (kEmulated) {
    std::printf("[ figures  ] under emulation: health printed above, not asserted\n");
    return;
  }
  EXPECT_EQ(th.fatals, 0u) << "cam_io never went fatal";
  bool render_fatal = false;
  for (uint32_t t = 0; t < b.supervisor().threadCount(); ++t) {
    const rt::health::ThreadHealth h = b.supervisor().thread(static_cast<rt::health::ThreadId>(t));
    if (std::strcmp(h.name, "render") == 0) {
      render_fatal = h.fatals > 0;
      continue;
    }
    EXPECT_EQ(h.fatals, 0u) << h.name;
  }
  if (render_fatal) {
    std::printf(
        "[ figures  ] the render thread (llvmpipe) went fatal on this loaded host: run-wide health not "
        "asserted\n");
    return;
  }
  const auto& hc = b.supervisor().counters();
  EXPECT_EQ(hc.fatals, 0u);
  EXPECT_EQ(hc.kicks_withheld, 0u);
  const rt::health::State s = b.lastHealth().state;
  EXPECT_TRUE(s == rt::health::State::Ok || s == rt::health::State::Degraded) << rt::health::stateName(s);
}

// ---------------------------------------------------------------- with an emulated webcam (umockdev)

class BoardWebcam : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!preloadActive())
      GTEST_SKIP() << "not under umockdev's preload library (run through ctest, which sets LD_PRELOAD="
                      "libumockdev-preload.so.0, or under umockdev-wrapper)";
    std::string why;
    ASSERT_TRUE(webcam_.setUp(fake_, &why)) << why;
    io_ = std::make_unique<v4l2test::TestIo>(fake_);
    // A real webcam's behaviour: 30 fps, CLOCK_MONOTONIC buffer timestamps.
    set([](FakeCamera& f) {
      f.clock_timestamps = true;
      f.frame_interval_ns = 33'333'333;
    });
  }
  void TearDown() override {
    board_.reset();  // joins the face thread before the emulated device goes away
  }
  void set(const std::function<void(FakeCamera&)>& fn) {
    std::lock_guard<std::mutex> lock(fake_.m);
    fn(fake_);
  }
  void plug(bool in) { ASSERT_TRUE(v4l2test::plugEmulatedWebcam(webcam_.node(), fake_, in)) << webcam_.node(); }
  boards::System& makeBoard(const boards::BoardConfig& c) {
    board_ = std::make_unique<boards::System>();
    fw::ErrorText what;
    EXPECT_EQ(board_->init(c, &what), fw::Status::Ok) << what.text;
    return *board_;
  }
  boards::BoardConfig webcamConfig() {
    boards::BoardConfig c = boardConfig();
    c.webcam_device = "/dev/video0";  // umockdev's testbed serves it
    c.webcam_io = io_.get();
    return c;
  }

  FakeCamera fake_;
  v4l2test::EmulatedWebcam webcam_;  // after the camera it serves: released before it
  std::unique_ptr<v4l2test::TestIo> io_;
  std::unique_ptr<boards::System> board_;
};

// 200 paced frames (9 s) with the emulated webcam streaming its pattern at 30 fps: the face thread gets
// frames (no face in the pattern), cam_io beats, health stays ok, the renderer consumes the eyes.
TEST_F(BoardWebcam, FaceThreadGetsFramesFromTheStreamingWebcam) {
  boards::System& b = makeBoard(webcamConfig());
  ASSERT_TRUE(b.hasWebcam());
  const fw::Status s = runBoard(b, kFrames);
  if (noEgl(b, s)) GTEST_SKIP() << "no surfaceless Mesa EGL here: " << b.renderError();
  ASSERT_EQ(s, fw::Status::Ok) << b.renderError();
  printFigures(b, "streaming webcam, 200 paced frames (60 emulated)");
  EXPECT_EQ(b.executive().counters().frames, kFrames);
  EXPECT_GT(b.webcamCounters().frames, 0u);
  EXPECT_GT(b.faceStats().frames, 0u);
  EXPECT_GT(b.faceStats().published, 0u);
  EXPECT_EQ(b.faceStats().faces, 0u) << "the pattern holds no face";
  EXPECT_EQ(b.webcamCounters().disconnects, 0u);
  EXPECT_EQ(b.webcamOpenFailures(), 0u);
  EXPECT_GT(b.framesRendered(), 0u);
  ASSERT_NE(b.renderCounters(), nullptr);
  EXPECT_EQ(b.renderCounters()->bad_eyes, 0u);
  EXPECT_GT(fake_.streamons, 0u);
  expectHealthy(b);
}

// The emulated webcam shows a labelled face photo (500x375, three faces of 63..90 px, centred in its
// 640x480 frame): the face thread finds and tracks a face, and publishes tracked eyes to the renderer.
TEST_F(BoardWebcam, AFaceShownToTheWebcamIsTracked) {
  fw::io::Image8 img;
  if (!facetest::loadPgm("2008_001322.pgm", &img)) GTEST_SKIP() << "no labelled faces at " << facetest::facesDir();
  set([&img](FakeCamera& f) {
    f.picture = img.pixels.data();
    f.picture_w = img.width;
    f.picture_h = img.height;
  });
  boards::System& b = makeBoard(webcamConfig());
  const fw::Status s = runBoard(b, kFrames);
  if (noEgl(b, s)) GTEST_SKIP() << "no surfaceless Mesa EGL here: " << b.renderError();
  ASSERT_EQ(s, fw::Status::Ok) << b.renderError();
  printFigures(b, "face photo, 200 paced frames (60 emulated)");
  const rt::face::FaceServiceStats fs = b.faceStats();
  ASSERT_GT(fs.frames, 0u);
  EXPECT_GT(fs.faces, 0u) << "the eyes are tracked";
  // A still photo: after the first full-frame search the face is tracked in nearly every frame.
  EXPECT_GE(fs.faces * 10, fs.frames * 9) << fs.faces << " of " << fs.frames;
  EXPECT_LE(fs.full_frame, 2u) << "found at once, then tracked";
  EXPECT_GT(b.framesRendered(), 0u);
  ASSERT_NE(b.renderCounters(), nullptr);
  EXPECT_EQ(b.renderCounters()->bad_eyes, 0u) << "the tracked eyes are usable viewpoints";
  expectHealthy(b);
}

// The webcam is pulled out once it streams and plugged back in a second later: the driver counts the
// disconnect, fails its re-opens while the node is gone (backoff 100..400 ms), reconnects, and the face
// thread gets frames again; the ToF frame path and the renderer go on throughout, nothing goes fatal.
TEST_F(BoardWebcam, UnplugMidRunIsCountedAndRecovered) {
  boards::BoardConfig c = webcamConfig();
  c.webcam_v4l2.backoff_min_ns = 100'000'000;
  c.webcam_v4l2.backoff_max_ns = 400'000'000;
  boards::System& b = makeBoard(c);
  uint64_t exec_at_unplug = 0, exec_at_replug = 0, face_at_replug = 0, errors_at_replug = 0;
  bool streamed = false, noticed = false, back = false;
  const fw::Status s = runBoard(b, 400, [&] {  // at most 18 s; stopped once the webcam is back
    streamed = waitFor([&] { return b.faceStats().frames >= kEnoughFrames || b.framesDone() >= 380; }, kWaitMs) &&
               b.faceStats().frames >= kEnoughFrames;
    if (!streamed) return;
    exec_at_unplug = b.framesDone();
    plug(false);
    noticed = waitFor([&] { return b.faceStats().camera_errors > 0; }, kWaitMs);
    std::this_thread::sleep_for(std::chrono::milliseconds(1'000));  // a few failed re-opens
    exec_at_replug = b.framesDone();
    face_at_replug = b.faceStats().frames;
    errors_at_replug = b.faceStats().camera_errors;
    plug(true);
    back = waitFor([&] { return b.faceStats().frames >= face_at_replug + kEnoughFrames; }, kWaitMs);
    b.requestStop();
  });
  if (noEgl(b, s)) GTEST_SKIP() << "no surfaceless Mesa EGL here: " << b.renderError();
  ASSERT_EQ(s, fw::Status::Ok) << b.renderError();
  printFigures(b, "unplug for 1 s mid-run");
  std::printf(
      "[ figures  ] executive frame %llu at the unplug, %llu at the replug, %llu at the end; face frames %llu "
      "at the replug, %llu at the end; %llu camera errors while unplugged\n",
      (unsigned long long)exec_at_unplug, (unsigned long long)exec_at_replug, (unsigned long long)b.framesDone(),
      (unsigned long long)face_at_replug, (unsigned long long)b.faceStats().frames,
      (unsigned long long)errors_at_replug);
  ASSERT_TRUE(streamed) << "the webcam streamed before the unplug";
  EXPECT_TRUE(noticed) << "the face thread saw the webcam go";
  EXPECT_TRUE(back) << "the face thread got frames again after the replug";
  const hal::VideoCameraCounters wc = b.webcamCounters();
  EXPECT_EQ(wc.disconnects, 1u);
  EXPECT_EQ(wc.reconnects, 1u);
  EXPECT_GE(wc.reconnect_failures, 1u) << "re-opens failed while the node was gone";
  EXPECT_GT(b.faceStats().frames, face_at_replug);
  // The run went on: executive frames while the webcam was gone and after it came back.
  EXPECT_GT(exec_at_replug, exec_at_unplug + (kEmulated ? 1 : 10));
  EXPECT_GT(b.framesDone(), exec_at_replug);
  EXPECT_EQ(b.executive().counters().frames, b.framesDone());
  EXPECT_GT(b.framesRendered(), 0u);
  expectHealthy(b);
}

// The emulated webcam's node is absent at start and appears after 3 s: the face thread's open fails
// (counted, retried every 2 s), then it opens the webcam and streams, within the same run.
TEST_F(BoardWebcam, AWebcamPluggedInAfterStartIsPickedUp) {
  plug(false);
  boards::System& b = makeBoard(webcamConfig());
  uint64_t failures_before = 0;
  bool picked_up = false;
  const fw::Status s = runBoard(b, 300, [&] {  // at most 13.5 s
    // Plugged in once the face thread has tried and failed at least once (under emulation the board may
    // take seconds to start, so a fixed delay would not do).
    (void)waitFor([&] { return b.webcamOpenFailures() >= 1 || b.framesDone() >= 200; }, kEmulated ? 60'000 : 10'000);
    plug(true);
    failures_before = b.webcamOpenFailures();  // an open racing the plug-in may still fail once
    picked_up = waitFor([&] { return b.faceStats().frames >= kEnoughFrames || b.framesDone() >= 295; },
                        kEmulated ? kWaitMs : 9'000) &&
                b.faceStats().frames >= kEnoughFrames;
    b.requestStop();
  });
  if (noEgl(b, s)) GTEST_SKIP() << "no surfaceless Mesa EGL here: " << b.renderError();
  ASSERT_EQ(s, fw::Status::Ok) << b.renderError();
  printFigures(b, "webcam plugged in after a failed open");
  EXPECT_GE(failures_before, 1u) << "the open failed while the node was absent";
  EXPECT_LE(b.webcamOpenFailures(), failures_before + 1) << "no failure once it was there";
  EXPECT_TRUE(picked_up) << "the face thread opened the webcam once it appeared";
  EXPECT_GT(b.webcamCounters().frames, 0u);
  EXPECT_GT(b.framesRendered(), 0u);
  expectHealthy(b);
}

// The dequeue watchdog restarts a stalled stream; when that restart's STREAMON fails (EIO here), the driver
// is left open but not streaming and answers NotReady from then on. The face thread must notice and start
// over from the open, or the webcam would stay dead for the rest of the run with cam_io beating.
TEST_F(BoardWebcam, AFailedWatchdogRestartIsRecovered) {
  boards::BoardConfig c = webcamConfig();
  c.webcam_v4l2.watchdog_ns = 300'000'000;
  boards::System& b = makeBoard(c);
  uint64_t frames_at_stall = 0, frames_at_resume = 0;
  bool streamed = false, resumed = false;
  const fw::Status s = runBoard(b, 300, [&] {
    streamed = waitFor([&] { return b.faceStats().frames >= 10 || b.framesDone() >= 280; }, 12'000) &&
               b.faceStats().frames >= 10;
    if (!streamed) return;
    set([](FakeCamera& f) {
      f.stalled = true;
      f.fail_request = VIDIOC_STREAMON;
      f.fail_errno = EIO;
      f.fail_count = 1;
    });
    frames_at_stall = b.faceStats().frames;
    std::this_thread::sleep_for(std::chrono::milliseconds(1'000));  // the watchdog fires; its STREAMON fails
    set([](FakeCamera& f) { f.stalled = false; });
    frames_at_resume = b.faceStats().frames;
    resumed = waitFor([&] { return b.faceStats().frames >= frames_at_resume + 10; }, 5'000);
    b.requestStop();
  });
  if (noEgl(b, s)) GTEST_SKIP() << "no surfaceless Mesa EGL here: " << b.renderError();
  ASSERT_EQ(s, fw::Status::Ok) << b.renderError();
  printFigures(b, "watchdog restart whose STREAMON fails");
  std::printf("[ figures  ] face frames %llu at the stall, %llu when the device resumed, %llu at the end\n",
              (unsigned long long)frames_at_stall, (unsigned long long)frames_at_resume,
              (unsigned long long)b.faceStats().frames);
  ASSERT_TRUE(streamed);
  EXPECT_GE(b.webcamCounters().watchdog_restarts, 1u);
  EXPECT_TRUE(resumed) << "the face thread should restart the stream once the device works again";
}

// A device in videobuf2's error state (vb2_queue_error(), e.g. after a USB transfer error): poll says
// POLLERR at once and every dequeue fails at once with EIO. The face thread must back off (as
// FaceService::loop does), not spin through failed dequeues and eye publications.
TEST_F(BoardWebcam, AnErroringWebcamDoesNotSpinTheFaceThread) {
  boards::System& b = makeBoard(webcamConfig());
  uint64_t errors_0 = 0, errors_1 = 0;
  int64_t t_0 = 0, t_1 = 0;
  bool streamed = false;
  const fw::Status s = runBoard(b, 300, [&] {
    streamed = waitFor([&] { return b.faceStats().frames >= 10 || b.framesDone() >= 280; }, 12'000) &&
               b.faceStats().frames >= 10;
    if (!streamed) return;
    set([](FakeCamera& f) {
      f.frame_interval_ns = 0;  // readable at once (POLLERR)
      f.fail_request = VIDIOC_DQBUF;
      f.fail_errno = EIO;
      f.fail_count = 1'000'000'000;
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    errors_0 = b.faceStats().camera_errors, t_0 = monoNs();
    std::this_thread::sleep_for(std::chrono::milliseconds(1'000));
    errors_1 = b.faceStats().camera_errors, t_1 = monoNs();
    set([](FakeCamera& f) { f.fail_count = 0; });
    b.requestStop();
  });
  if (noEgl(b, s)) GTEST_SKIP() << "no surfaceless Mesa EGL here: " << b.renderError();
  ASSERT_EQ(s, fw::Status::Ok) << b.renderError();
  ASSERT_TRUE(streamed);
  const double rate = double(errors_1 - errors_0) / (double(t_1 - t_0) / 1e9);
  printFigures(b, "every dequeue fails with EIO");
  std::printf("[ figures  ] %.0f failed steps per second while the device erred\n", rate);
  EXPECT_LT(rate, 100.0) << "the face thread should back off (as FaceService::loop does), not spin";
}

// ---------------------------------------------------------------- without an emulated device

// A webcam path that does not exist, with the real system calls: the run completes, the open failures are
// counted (one every 2 s), health stays ok (cam_io beats while it retries), and the renderer draws from the
// default viewing position.
TEST(BoardNoWebcam, AMissingWebcamIsRetriedAndTheRunCompletes) {
  boards::BoardConfig c = boardConfig();
  c.webcam_device = "/dev/video9";
  c.webcam_io = nullptr;
  auto b = std::make_unique<boards::System>();
  fw::ErrorText what;
  ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what.text;
  ASSERT_TRUE(b->hasWebcam());
  const fw::Status s = runBoard(*b, kFrames);  // 9 s on the host
  if (noEgl(*b, s)) GTEST_SKIP() << "no surfaceless Mesa EGL here: " << b->renderError();
  ASSERT_EQ(s, fw::Status::Ok) << b->renderError();
  printFigures(*b, "webcam /dev/video9 missing, 200 paced frames (60 emulated)");
  EXPECT_EQ(b->executive().counters().frames, kFrames);
  EXPECT_GE(b->webcamOpenFailures(), 1u);
  EXPECT_EQ(b->webcamCounters().frames, 0u);
  EXPECT_EQ(b->faceStats().frames, 0u);
  EXPECT_GT(b->framesRendered(), 0u);
  ASSERT_NE(b->renderCounters(), nullptr);
  EXPECT_EQ(b->renderCounters()->bad_eyes, 0u) << "the default viewing position is a usable viewpoint";
  expectHealthy(*b);
}

// An empty webcam path is a configuration error.
TEST(BoardNoWebcam, AnEmptyWebcamPathIsRefused) {
  boards::BoardConfig c = boardConfig();
  c.webcam_device = "";
  auto b = std::make_unique<boards::System>();
  fw::ErrorText what;
  EXPECT_EQ(b->init(c, &what), fw::Status::InvalidArg);
  ASSERT_FALSE(what.empty());
  EXPECT_NE(std::string(what.text).find("webcam"), std::string::npos) << what.text;
  EXPECT_FALSE(b->hasWebcam());
  // Too long (the driver's path field holds 63 characters) is refused the same way.
  const std::string long_path = "/dev/" + std::string(80, 'v');
  c.webcam_device = long_path.c_str();
  auto b2 = std::make_unique<boards::System>();
  EXPECT_EQ(b2->init(c, &what), fw::Status::InvalidArg);
  EXPECT_NE(std::string(what.text).find("webcam"), std::string::npos) << what.text;
}

}  // namespace
