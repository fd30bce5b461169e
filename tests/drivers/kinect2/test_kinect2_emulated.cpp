// The Kinect v2 driver end to end: the real driver and the real libusb (Linux usbfs backend, its
// isochronous URBs included) against the emulated sensor (kinect2_emulator) under umockdev. The driver
// must bring the sensor up through its command transactions, stream whole frames decoded exactly as the
// decoder decodes the same raw data, count every injected fault, never hand on a partial frame, and
// recover from a command timeout, a stall and an unplug.
//
// Needs umockdev's preload in the process (ctest runs this binary under umockdev-wrapper, or under qemu
// with the arm64 preload); without it every test is SKIPPED with the reason.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/usbdevice_fs.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <vector>

#include "drivers/kinect2/depth_decoder.hpp"
#include "drivers/kinect2/kinect2_camera.hpp"
#include "drivers/posix/posix_clock.hpp"
#include "rt_pipeline/health/supervisor.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"
#include "tests/drivers/kinect2/kinect2_emulator.hpp"
#include "tests/drivers/emulated_run.hpp"

// ---- Heap accounting of the consumer's thread, calls from shared libraries (libusb) included -------------
// The binary links test_alloc_counter_process (tests/alloc_counter), which interposes the malloc family for
// the whole process; each poll() is counted on this thread only. In a sanitizer build the count is not
// checked, as before (the counter goes through the sanitizer's allocation hooks there, not checked here).
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define KINECT2_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define KINECT2_SANITIZED 1
#endif
#endif
#if !defined(KINECT2_SANITIZED)
#define KINECT2_COUNTS_ALLOCATIONS 1
#endif
namespace {
[[maybe_unused]] uint64_t g_consumer_allocs = 0;  //!< over every poll() of the consumer, all tests
}  // namespace

namespace {

using kinect2::CameraCounters;
using kinect2::CameraState;
using kinect2::Kinect2Camera;

using emutest::nowMs;
using emutest::preloadActive;
using emutest::sleepMs;

// Generous real-time limits: under qemu the emulated stack and the decoder are many times slower.
constexpr int64_t kWaitMs = 60'000;

emu::Kinect2Emulator* g_emu = nullptr;

class Kinect2Emulated : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!preloadActive()) return;
    static emu::Kinect2Emulator emulator{emu::Kinect2EmulatorConfig{}};
    g_emu = &emulator;
    // What the driver must hand on: the decoder's own output on the raw frames the device sends.
    kinect2::DecoderOptions opt;
    opt.decimate = true;
    for (int i = 0; i < 2; ++i) {
      kinect2::DepthDecoder dec;
      expected_[i] = std::make_unique<hal::TofFrame>();
      if (dec.start(emulator.params(), emulator.p0Answer().data(), emulator.p0Answer().size(), opt, *expected_[i]) !=
              fw::Status::Ok ||
          dec.decode(emulator.rawFrame(static_cast<uint32_t>(i)).data(), kinect2::kFrameBytes, *expected_[i]) !=
              fw::Status::Ok)
        expected_[i].reset();
      else valid_[i] = dec.lastStats().valid;
    }
  }
  void SetUp() override {
    if (!preloadActive()) {
      std::printf("KINECT2_EMULATION_UNAVAILABLE: not running under umockdev's preload\n");
      GTEST_SKIP() << "needs umockdev's LD_PRELOAD library (run under umockdev-wrapper, or for arm64 with "
                      "qemu -E LD_PRELOAD=.../aarch64-linux-gnu/libumockdev-preload.so.0)";
    }
    ASSERT_NE(g_emu, nullptr);
    ASSERT_TRUE(g_emu->ok()) << g_emu->error();
    ASSERT_TRUE(expected_[0] && expected_[1]);
    g_emu->resetFaults();
    frame_ = std::make_unique<hal::TofFrame>();
    ASSERT_EQ(frame_->reserve(256, 212), fw::Status::Ok);
  }

  static kinect2::CameraConfig config() {
    kinect2::CameraConfig c;
    c.decimate = true;
    c.iso_transfers = 8;
    c.commands.timeout_ms = 200;
    // Long enough that a loaded machine under qemu (one decoded frame can take a second there) never
    // trips it; the stall test shortens it.
    c.stall_timeout_ns = 10'000'000'000;
    c.backoff_initial_ns = 20'000'000;
    c.backoff_max_ns = 160'000'000;
    return c;
  }

  // Polls until `want` more frames arrived; each must equal the decoder's output for its sequence.
  uint32_t receive(Kinect2Camera& cam, uint32_t want, bool* saw_disconnected = nullptr) {
    uint32_t got = 0;
    const int64_t deadline = nowMs() + kWaitMs;
    while (got < want && nowMs() < deadline) {
      fw::Status s = fw::Status::Ok;
      g_consumer_allocs += alloc_counter::ofThisThread([&] { s = cam.poll(*frame_); });
      if (s == fw::Status::Ok) {
        ++got;
        const hal::TofFrame& e = *expected_[frame_->seq % 2];
        if (frame_->width != e.width || frame_->height != e.height) {
          ++mismatched_;
          continue;
        }
        for (uint32_t i = 0; i < e.pixels(); ++i)
          if (frame_->z[i] != e.z[i] || frame_->x[i] != e.x[i] || frame_->y[i] != e.y[i]) {
            ++mismatched_;
            break;
          }
      } else {
        if (s == fw::Status::Disconnected && saw_disconnected) *saw_disconnected = true;
        sleepMs(2);
      }
    }
    return got;
  }

  template <typename Pred>
  static bool waitFor(Pred p) {
    const int64_t deadline = nowMs() + kWaitMs;
    while (nowMs() < deadline) {
      if (p()) return true;
      sleepMs(5);
    }
    return p();
  }

  static void print(const char* what, const CameraCounters& c) {
    std::printf(
        "[counters] %-14s frames=%llu incomplete=%llu lost=%llu bad_footer=%llu short=%llu overflows=%llu "
        "packet_errors=%llu transfer_errors=%llu cmd_timeouts=%llu cmd_attempts=%llu disconnects=%llu stalls=%llu "
        "open_failures=%llu reconnects=%llu (hotplug %llu, backoff %llu) cancel_timeouts=%llu\n",
        what, (unsigned long long)c.frames, (unsigned long long)c.incomplete, (unsigned long long)c.lost,
        (unsigned long long)c.bad_footer, (unsigned long long)c.short_subpackets, (unsigned long long)c.overflows,
        (unsigned long long)c.packet_errors, (unsigned long long)c.transfer_errors,
        (unsigned long long)c.command_timeouts, (unsigned long long)c.command_attempts,
        (unsigned long long)c.disconnects, (unsigned long long)c.stalls, (unsigned long long)c.open_failures,
        (unsigned long long)c.reconnects, (unsigned long long)c.found_by_hotplug,
        (unsigned long long)c.found_by_backoff, (unsigned long long)c.cancel_timeouts);
  }

  static std::unique_ptr<hal::TofFrame> expected_[2];
  static uint32_t valid_[2];
  std::unique_ptr<hal::TofFrame> frame_;
  uint64_t mismatched_ = 0;
};
std::unique_ptr<hal::TofFrame> Kinect2Emulated::expected_[2];
uint32_t Kinect2Emulated::valid_[2] = {0, 0};

}  // namespace

TEST_F(Kinect2Emulated, BringsTheSensorUpAndStreamsDecodedFrames) {
  drv::PosixClock clock;
  Kinect2Camera cam(config(), clock);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  EXPECT_EQ(cam.state(), CameraState::Streaming);
  EXPECT_STREQ(cam.info().serial, "000123456789");
  EXPECT_STREQ(cam.info().firmware, "2.3.4.5");
  EXPECT_EQ(cam.info().width, 256);
  EXPECT_EQ(cam.info().height, 212);
  emu::Kinect2EmulatorStats st = g_emu->stats();
  EXPECT_EQ(st.claims, 2u);    // commands and depth interfaces
  EXPECT_EQ(st.depth_alt, 1);  // streaming alternate setting selected
  EXPECT_EQ(st.stream_starts, 1u);
  EXPECT_GE(st.iso_urbs, 8u);  // the whole ring submitted
  // The USB 3 link and power requests, in the sensor's order, the video function resumed before the commands,
  // then the streaming alternate setting.
  EXPECT_EQ(st.link_missing, 0u) << "the driver skipped " << st.missing_step;
  EXPECT_EQ(st.isoch_delay_ns, 40);
  EXPECT_EQ(st.sel_u1_us, 85);
  EXPECT_EQ(st.sel_u1_pel, 0);
  EXPECT_EQ(st.sel_u2_us, 85);
  EXPECT_EQ(st.sel_u2_pel, 0);
  EXPECT_TRUE(st.u1_enabled && st.u2_enabled);
  EXPECT_EQ(st.function_suspends, 1u);
  EXPECT_EQ(st.function_resumes, 1u);
  EXPECT_FALSE(st.function_suspended);
  EXPECT_EQ(st.commands_while_suspended, 0u);
  using emu::LinkRequest;
  const LinkRequest suspend{0x01, 0x03, 0, 0x0300};
  const std::vector<LinkRequest> link = {
      {0x00, 0x31, 40, 0},
      {0x00, 0x30, 0,  0},
      {0x01, 0x0B, 0,  1},
      {0x00, 0x03, 48, 0},
      {0x00, 0x03, 49, 0},
      suspend,
      {0x01, 0x03, 0,  0}, // resumed
      {0x01, 0x0B, 1,  1}  // streaming
  };
  EXPECT_EQ(g_emu->linkLog(), link);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  EXPECT_EQ(receive(cam, 4), 4u);
  EXPECT_EQ(mismatched_, 0u);
  EXPECT_GT(valid_[0], 40'000u);          // the comparison covers a mostly valid frame
  EXPECT_GT(valid_[0], valid_[1] + 500);  // and the two frames the device alternates differ
  // The counters are published just after the frame they count.
  EXPECT_TRUE(waitFor([&] { return cam.counters().frames >= 4; }));
  const CameraCounters c = cam.counters();
  print("clean", c);
  EXPECT_GE(c.frames, 4u);
  EXPECT_EQ(c.incomplete + c.bad_footer + c.short_subpackets + c.packet_errors + c.transfer_errors + c.disconnects +
                c.stalls + c.command_timeouts,
            0u);
  EXPECT_EQ(c.command_attempts, 6u);  // the six start-up transactions, once each
  EXPECT_EQ(c.link_attempts, 7u);     // and the six link steps and the resume
  EXPECT_EQ(c.link_timeouts, 0u);
  EXPECT_EQ(c.link_refused, 0u);
#if KINECT2_COUNTS_ALLOCATIONS
  EXPECT_EQ(g_consumer_allocs, 0u) << "the consumer's poll() allocated";
#endif
  cam.close();
  st = g_emu->stats();
  EXPECT_GE(st.iso_discards, 1u);  // the ring was cancelled
  EXPECT_EQ(st.stream_stops, 1u);  // and the stream switched off
  EXPECT_EQ(st.depth_alt, 0);
  EXPECT_TRUE(st.function_suspended);  // and the video function suspended again
  ASSERT_FALSE(g_emu->linkLog().empty());
  EXPECT_EQ(g_emu->linkLog().back(), suspend);
}

// The sensor refuses SET_SEL (as some do): counted, the start-up goes on and the stream runs. A driver that
// skipped a request would not get the stream: the device names the missing one.
TEST_F(Kinect2Emulated, ARefusedSelIsCountedAndTheStreamRuns) {
  drv::PosixClock clock;
  g_emu->refuseSel(true);
  Kinect2Camera cam(config(), clock);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  EXPECT_EQ(cam.counters().link_refused, 1u);
  EXPECT_EQ(cam.counters().link_attempts, 7u);  // not retried
  const emu::Kinect2EmulatorStats st = g_emu->stats();
  EXPECT_EQ(st.link_missing, 0u) << "the driver skipped " << st.missing_step;
  EXPECT_EQ(st.sel_u1_us, 85);  // the request came
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  EXPECT_EQ(receive(cam, 2), 2u);
  EXPECT_EQ(mismatched_, 0u);
}

// A file closed with an URB still pending (as libusb_close leaves a transfer in flight): that URB never reaches
// the next file's requests, as the kernel kills a file's URBs when it is closed. Handing it to the next file's
// reap made umockdev write the answer through the closed connection: that reap never returned. The first
// file is the usbfs interface itself (its URB in static memory: nothing of libusb's left behind).
TEST_F(Kinect2Emulated, AnUrbLeftPendingByAClosedFileNeverReachesTheNextOne) {
  const int fd = ::open("/dev/bus/usb/001/001", O_RDWR | O_CLOEXEC);
  ASSERT_GE(fd, 0) << std::strerror(errno);
  unsigned int interface = kinect2::kCommandInterface;
  ASSERT_EQ(ioctl(fd, USBDEVFS_CLAIMINTERFACE, &interface), 0) << std::strerror(errno);
  static uint8_t answer[512];
  static usbdevfs_urb urb{};
  urb.type = USBDEVFS_URB_TYPE_BULK;
  urb.endpoint = kinect2::kCommandInEndpoint;
  urb.buffer = answer;
  urb.buffer_length = sizeof answer;
  ASSERT_EQ(ioctl(fd, USBDEVFS_SUBMITURB, &urb), 0) << std::strerror(errno);  // no command sent: it stays pending
  ::close(fd);
  // A new file: the sensor starts, every command answered to it, and streams.
  {
    drv::PosixClock clock;
    Kinect2Camera cam(config(), clock);
    ASSERT_EQ(cam.open(), fw::Status::Ok);
    EXPECT_EQ(cam.counters().command_timeouts, 0u);
    ASSERT_EQ(cam.startStream(), fw::Status::Ok);
    EXPECT_EQ(receive(cam, 2), 2u);
    EXPECT_EQ(mismatched_, 0u);
  }
  EXPECT_EQ(g_emu->stats().closed_drops, 1u);  // the left URB, dropped
}

TEST_F(Kinect2Emulated, AnotherSerialIsNotStarted) {
  drv::PosixClock clock;
  kinect2::CameraConfig c = config();
  std::snprintf(c.serial, sizeof c.serial, "%s", "SOMEONE-ELSE");
  Kinect2Camera cam(c, clock);
  EXPECT_EQ(cam.open(), fw::Status::NotReady);
  EXPECT_EQ(cam.state(), CameraState::Backoff);
  EXPECT_EQ(cam.counters().open_failures, 1u);
  EXPECT_EQ(g_emu->stats().stream_stops, 1u);  // left switched off
  cam.close();
  std::snprintf(c.serial, sizeof c.serial, "%s", "000123456789");
  Kinect2Camera cam2(c, clock);
  EXPECT_EQ(cam2.open(), fw::Status::Ok);
}

TEST_F(Kinect2Emulated, CommandTimeoutsAreRetriedThenNamed) {
  drv::PosixClock clock;
  {
    g_emu->timeoutCommands(1);
    Kinect2Camera cam(config(), clock);
    EXPECT_EQ(cam.open(), fw::Status::Ok);
    EXPECT_EQ(cam.counters().command_timeouts, 1u);
    EXPECT_EQ(cam.counters().command_attempts, 7u);
  }
  g_emu->resetFaults();
  g_emu->timeoutCommands(3);  // the whole budget of the first step
  Kinect2Camera cam(config(), clock);
  EXPECT_EQ(cam.open(), fw::Status::Timeout);
  EXPECT_EQ(cam.lastFailedStep(), kinect2::StartStep::FirmwareVersion);
  EXPECT_EQ(cam.state(), CameraState::Backoff);
  EXPECT_EQ(cam.counters().command_timeouts, 3u);
  // The I/O thread's next attempt brings it up.
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  EXPECT_EQ(receive(cam, 2), 2u);
  EXPECT_EQ(mismatched_, 0u);
  EXPECT_EQ(cam.counters().reconnects, 0u);  // the first connect that worked
}

TEST_F(Kinect2Emulated, LinkSettingsAreRetriedThenNamed) {
  drv::PosixClock clock;
  {
    g_emu->timeoutControls(1);  // SET_ISOCH_DELAY's first try goes unanswered
    g_emu->stallControls(1);    // and its second stalls
    Kinect2Camera cam(config(), clock);
    EXPECT_EQ(cam.open(), fw::Status::Ok);
    EXPECT_EQ(cam.counters().link_timeouts, 1u);
    EXPECT_EQ(cam.counters().link_attempts, 9u);
    EXPECT_EQ(g_emu->stats().isoch_delay_ns, 40);
  }
  g_emu->resetFaults();
  g_emu->stallControls(4);  // the isochronous delay's whole budget, then its first try of the next attempt
  Kinect2Camera cam(config(), clock);
  EXPECT_EQ(cam.open(), fw::Status::IoError);
  EXPECT_EQ(cam.lastFailedStep(), kinect2::StartStep::IsochDelay);
  EXPECT_EQ(cam.state(), CameraState::Backoff);
  EXPECT_EQ(g_emu->stats().stream_starts, 0u);
  EXPECT_EQ(cam.counters().command_attempts, 0u);  // no command ran on a link that was not set up
  // The I/O thread's next attempt: the isochronous delay's first try stalls and is retried, then the stream runs.
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  EXPECT_EQ(receive(cam, 2), 2u);
  EXPECT_EQ(mismatched_, 0u);
  EXPECT_EQ(cam.lastFailedStep(), kinect2::StartStep::None);
  EXPECT_EQ(cam.counters().link_attempts, 3u + 8u);
  EXPECT_EQ(g_emu->stats().link_missing, 0u);
}

TEST_F(Kinect2Emulated, StreamFaultsAreCountedAndNoPartialFrameGetsThrough) {
  drv::PosixClock clock;
  Kinect2Camera cam(config(), clock);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  ASSERT_EQ(receive(cam, 2), 2u);
  struct Case {
    const char* name;
    void (emu::Kinect2Emulator::*inject)();
    uint64_t CameraCounters::*counter;
  };
  const Case cases[] = {
      {"dropped packet", &emu::Kinect2Emulator::dropPacket,    &CameraCounters::packet_errors   },
      {"short packet",   &emu::Kinect2Emulator::shortPacket,   &CameraCounters::short_subpackets},
      {"missing image",  &emu::Kinect2Emulator::missSubPacket, &CameraCounters::incomplete      },
      {"bad footer",     &emu::Kinect2Emulator::corruptFooter, &CameraCounters::bad_footer      },
  };
  for (const Case& k : cases) {
    const CameraCounters before = cam.counters();
    (g_emu->*k.inject)();
    EXPECT_TRUE(waitFor([&] { return cam.counters().*k.counter > before.*k.counter; })) << k.name;
    EXPECT_TRUE(waitFor([&] { return cam.counters().incomplete > before.incomplete; })) << k.name << ": dropped";
    EXPECT_EQ(receive(cam, 2), 2u) << k.name;
    print(k.name, cam.counters());
  }
  EXPECT_EQ(mismatched_, 0u);
  const CameraCounters c = cam.counters();
  EXPECT_EQ(c.disconnects + c.stalls, 0u);
}

TEST_F(Kinect2Emulated, StallIsResetAndReopened) {
  drv::PosixClock clock;
  kinect2::CameraConfig c0 = config();
  c0.stall_timeout_ns = 3'000'000'000;
  Kinect2Camera cam(c0, clock);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  ASSERT_EQ(receive(cam, 2), 2u);
  g_emu->stall();
  EXPECT_TRUE(waitFor([&] { return cam.counters().stalls == 1; }));
  EXPECT_EQ(receive(cam, 2), 2u);
  EXPECT_EQ(mismatched_, 0u);
  const CameraCounters c = cam.counters();
  print("stall", c);
  EXPECT_GE(g_emu->stats().port_resets, 1u);
  EXPECT_EQ(g_emu->stats().stream_starts, 2u);
  EXPECT_EQ(g_emu->stats().link_missing, 0u);  // the link was set up again after the port reset
  EXPECT_EQ(c.reconnects, 1u);
  EXPECT_EQ(c.disconnects, 0u);
}

TEST_F(Kinect2Emulated, UnplugAndReplugRecoverWithCappedBackoff) {
  drv::PosixClock clock;
  kinect2::CameraConfig cfg = config();
  cfg.hotplug = false;  // the fallback where libusb has no hotplug: the backoff timer alone finds it
  Kinect2Camera cam(cfg, clock);
  EXPECT_FALSE(cam.hotplugActive());
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  ASSERT_EQ(receive(cam, 2), 2u);
  g_emu->unplug();
  EXPECT_TRUE(waitFor([&] { return cam.counters().disconnects == 1; }));
  bool disconnected = false;
  const int64_t t0 = nowMs();
  while (nowMs() - t0 < 1000) {
    if (cam.poll(*frame_) == fw::Status::Disconnected) disconnected = true;
    sleepMs(5);
  }
  EXPECT_TRUE(disconnected);
  const uint64_t failures = cam.counters().open_failures;
  // 1 s away with backoff 20, 40, 80, then 160 ms: about 9 attempts; a spinning driver would make hundreds.
  EXPECT_GE(failures, 2u);
  EXPECT_LE(failures, 14u);
  g_emu->replug();
  EXPECT_EQ(receive(cam, 3), 3u);
  EXPECT_EQ(mismatched_, 0u);
  const CameraCounters c = cam.counters();
  print("unplug", c);
  EXPECT_EQ(c.reconnects, 1u);
  EXPECT_EQ(c.found_by_backoff, 1u);
  EXPECT_EQ(c.found_by_hotplug + c.hotplug_arrivals, 0u);
  EXPECT_EQ(c.disconnects, 1u);
  EXPECT_EQ(c.stalls, 0u);
}

TEST_F(Kinect2Emulated, ReplugIsFoundByHotplug) {
  drv::PosixClock clock;
  kinect2::CameraConfig cfg = config();
  // A backoff longer than every wait below: only the hotplug arrival can bring the sensor back in time.
  cfg.backoff_initial_ns = 600'000'000'000;
  cfg.backoff_max_ns = 600'000'000'000;
  Kinect2Camera cam(cfg, clock);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  if (!cam.hotplugActive()) {
    std::printf("skipped: this libusb reports no hotplug support (LIBUSB_CAP_HAS_HOTPLUG)\n");
    GTEST_SKIP() << "libusb without hotplug support: the backoff test covers the fallback";
  }
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  ASSERT_EQ(receive(cam, 2), 2u);
  g_emu->unplugAndRemove();
  EXPECT_TRUE(waitFor([&] { return cam.counters().disconnects == 1; }));
  EXPECT_TRUE(waitFor([&] { return cam.state() == CameraState::Backoff; }));
  sleepMs(200);
  EXPECT_EQ(cam.counters().open_failures, 0u);  // nothing tried while the backoff runs
  g_emu->replugAndAdd();
  EXPECT_EQ(receive(cam, 3), 3u);
  EXPECT_EQ(mismatched_, 0u);
  const CameraCounters c = cam.counters();
  print("hotplug", c);
  EXPECT_EQ(c.reconnects, 1u);
  EXPECT_EQ(c.found_by_hotplug, 1u);
  EXPECT_EQ(c.found_by_backoff, 0u);
  EXPECT_GE(c.hotplug_arrivals, 1u);
  EXPECT_EQ(c.disconnects, 1u);
  EXPECT_EQ(g_emu->stats().link_missing, 0u);
}

// Each of the three product ids the sensor is known under (0x02c4, 0x02d8, 0x02d9) is enumerated, brought up
// and streamed; an id next to them is not opened, which shows the emulated record really changed between the
// runs.
TEST_F(Kinect2Emulated, EachProductIdIsBroughtUpAndStreams) {
  struct BackToDefault {
    ~BackToDefault() { (void)g_emu->presentAs(emu::Kinect2EmulatorConfig{}.product_id); }
  } restore;
  drv::PosixClock clock;
  for (uint16_t pid : {uint16_t{0x02c4}, uint16_t{0x02d8}, uint16_t{0x02d9}}) {
    SCOPED_TRACE(testing::Message() << "product id 0x" << std::hex << pid);
    ASSERT_TRUE(g_emu->presentAs(pid));
    g_emu->resetFaults();
    Kinect2Camera cam(config(), clock);
    ASSERT_EQ(cam.open(), fw::Status::Ok);
    EXPECT_EQ(cam.state(), CameraState::Streaming);
    EXPECT_STREQ(cam.info().serial, "000123456789");
    EXPECT_EQ(g_emu->stats().claims, 2u);
    ASSERT_EQ(cam.startStream(), fw::Status::Ok);
    EXPECT_EQ(receive(cam, 2), 2u);
    EXPECT_EQ(mismatched_, 0u);
    cam.close();
  }
  ASSERT_TRUE(g_emu->presentAs(0x02c5));
  g_emu->resetFaults();
  Kinect2Camera other(config(), clock);
  EXPECT_EQ(other.open(), fw::Status::NotReady);
  EXPECT_EQ(other.state(), CameraState::Backoff);
  EXPECT_EQ(g_emu->stats().claims, 0u);  // never opened
  other.close();
}

// A decode thread that stops coming round is seen by the supervision as a hung tof_io: the I/O thread, still
// taking frames, withholds its beat once the decoder has been silent for twice the stall timeout, and the
// supervisor (the kiosk's tof_io thresholds) grades the thread Fatal and withholds its kicks.
TEST_F(Kinect2Emulated, AHungDecoderIsSeenByTheSupervisor) {
  drv::PosixClock clock;
  kinect2::CameraConfig c = config();
  c.stall_timeout_ns = 1'000'000'000;  // the decoder's silence that withholds the beat: 2 s
  rt::health::Supervisor sup;
  const fw::Result<rt::health::ThreadId> id = sup.registerThread(rt::health::kTofIoThread);
  ASSERT_TRUE(id.ok());
  struct Beat {
    rt::health::Supervisor* sup;
    rt::health::ThreadId id;
    drv::PosixClock* clock;
  } beat{&sup, id.value(), &clock};
  Kinect2Camera cam(c, clock);
  cam.setHeartbeat(
      [](void* p) {
        Beat* b = static_cast<Beat*>(p);
        b->sup->beat(b->id, b->clock->nowNs());
      },
      &beat);
  ASSERT_EQ(sup.start(clock.nowNs()), fw::Status::Ok);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  ASSERT_EQ(receive(cam, 2), 2u);
  EXPECT_TRUE(waitFor([&] { return sup.check(clock.nowNs()).state == rt::health::State::Ok; }));
  const uint64_t dropped = cam.counters().ring_full;
  cam.hangDecoder();
  EXPECT_TRUE(waitFor([&] { return sup.check(clock.nowNs()).state == rt::health::State::Fault; }));
  const rt::health::ThreadHealth th = sup.thread(id.value());
  std::printf("[health] tof_io level=%s age_ms=%lld beats=%llu fatals=%u\n", rt::health::levelName(th.level),
              (long long)(th.age_ns / 1'000'000), (unsigned long long)th.beats, th.fatals);
  EXPECT_EQ(th.level, rt::health::Level::Fatal);
  EXPECT_EQ(th.fatals, 1u);
  EXPECT_FALSE(th.hang_injected);  // the camera withheld the beats, not the supervisor's own hang fault
  // The I/O thread kept taking whole frames meanwhile (they overflow the raw ring): the decoder alone hung.
  EXPECT_TRUE(waitFor([&] { return cam.counters().ring_full > dropped; }));
  cam.close();  // a hung decoder still ends at stop
  EXPECT_EQ(cam.state(), CameraState::Stopped);
}
