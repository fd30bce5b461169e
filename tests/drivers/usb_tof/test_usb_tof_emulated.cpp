// The USB ToF driver end to end: the real driver and the real libusb (Linux usbfs backend) against the
// emulated module (tof_emulator) under umockdev. Every fault the emulator can inject is injected while
// streaming; the stream must recover, the counters must say what happened, and every frame the consumer
// receives must be exactly the frame the device rendered for that sequence number (content CRC).
//
// Needs umockdev's preload in the process (ctest runs this binary under umockdev-wrapper, or under qemu
// with the arm64 preload); without it every test is SKIPPED with the reason.
#include <gtest/gtest.h>

#include <libusb.h>
#include <umockdev.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>

#include "tests/reserved_frame.hpp"
#include "drivers/posix/posix_clock.hpp"
#include "drivers/usb_tof/usb_tof_camera.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"
#include "tests/drivers/usb_tof/tof_emulator.hpp"
#include "tests/drivers/emulated_run.hpp"

// ---- Heap accounting of this thread, calls from shared libraries (libusb, the preload) included ----------
// The binary links test_alloc_counter_process (tests/alloc_counter), which interposes the malloc family for
// the whole process; a call is counted on this thread only (alloc_counter::ofThisThread). In a sanitizer
// build the counting tests skip (there the counter goes through the sanitizer's hooks, not checked here).
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define USB_TOF_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define USB_TOF_SANITIZED 1
#endif
#endif

namespace {

namespace dp = drv::usbtof;

using emutest::nowMs;
using emutest::preloadActive;
using emutest::sleepMs;

// Generous real-time limits: under qemu the emulated stack is many times slower than natively.
constexpr int64_t kWaitMs = 60'000;

emu::TofEmulator* g_emu = nullptr;

class Emulated : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!preloadActive()) return;
    static emu::TofEmulator emulator{emu::EmulatorConfig{}};
    g_emu = &emulator;
  }
  void SetUp() override {
    if (!preloadActive()) {
      std::printf("USB_TOF_EMULATION_UNAVAILABLE: not running under umockdev's preload\n");
      GTEST_SKIP() << "needs umockdev's LD_PRELOAD library (run under umockdev-wrapper, or for arm64 with "
                      "qemu -E LD_PRELOAD=.../aarch64-linux-gnu/libumockdev-preload.so.0)";
    }
    ASSERT_NE(g_emu, nullptr);
    ASSERT_TRUE(g_emu->ok()) << g_emu->error();
    g_emu->resetFaults();
    frame_ = testutil::reservedFrame();
  }

  static dp::StreamerConfig streamerConfig() {
    dp::StreamerConfig c;
    c.integration_us = 800;
    c.modulation_100khz = 200;
    c.frame_period_ms = 30;
    c.stall_timeout_ns = 1'500'000'000;
    c.backoff_initial_ns = 20'000'000;
    c.backoff_max_ns = 320'000'000;
    return c;
  }
  static dp::LibusbLinkParams linkParams() {
    dp::LibusbLinkParams p;
    p.transfers = 4;
    p.transfer_bytes = 64 * 1024;
    return p;
  }

  // Polls until `want` more valid frames arrived; checks each against the device's rendering.
  // Returns the frames received.
  uint32_t receive(dp::UsbTofCamera& cam, uint32_t want, bool* saw_disconnected = nullptr) {
    uint32_t got = 0;
    const int64_t deadline = nowMs() + kWaitMs;
    while (got < want && nowMs() < deadline) {
      const fw::Status s = cam.poll(*frame_);
      if (s == fw::Status::Ok) {
        ++got;
        ++total_;
        const uint32_t crc = dp::frameContentCrc(*frame_);
        if (crc != g_emu->expectedContentCrc(frame_->seq)) ++corrupted_;
        if (frame_->width != g_emu->info().width || frame_->intrinsics.fx != g_emu->info().intrinsics.fx) ++corrupted_;
      } else {
        if (s == fw::Status::Disconnected && saw_disconnected) *saw_disconnected = true;
        sleepMs(2);
      }
    }
    return got;
  }

  static void print(const char* what, const dp::CounterSnapshot& c) {
    std::printf(
        "[counters] %-16s frames=%llu drops=%llu crc=%llu bad_hdr=%llu partial=%llu resyncs=%llu garbage=%llu "
        "seq_gaps=%llu stale=%llu xfer_err=%llu disconnects=%llu stalls=%llu open_fail=%llu reconnects=%llu "
        "cancel_timeouts=%llu\n",
        what, (unsigned long long)c.frames, (unsigned long long)c.drops, (unsigned long long)c.crc_errors,
        (unsigned long long)c.bad_headers, (unsigned long long)c.partial_frames, (unsigned long long)c.resyncs,
        (unsigned long long)c.garbage_bytes, (unsigned long long)c.seq_gaps, (unsigned long long)c.seq_stale,
        (unsigned long long)c.transfer_errors, (unsigned long long)c.disconnects, (unsigned long long)c.stalls,
        (unsigned long long)c.open_failures, (unsigned long long)c.reconnects, (unsigned long long)c.cancel_timeouts);
  }

  std::unique_ptr<hal::TofFrame> frame_;
  uint64_t total_ = 0;
  uint64_t corrupted_ = 0;
};

TEST_F(Emulated, OpensConfiguresAndStreamsTheRenderedFrames) {
  drv::PosixClock clock;
  dp::UsbTofCamera cam(streamerConfig(), linkParams(), clock);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  EXPECT_STREQ(cam.info().serial, "BRT-EMU-0001");
  EXPECT_EQ(cam.info().width, 200);
  EXPECT_FLOAT_EQ(cam.info().intrinsics.fx, g_emu->info().intrinsics.fx);
  std::printf("[hotplug] libusb hotplug callback %s\n",
              cam.hotplugSupported() ? "registered" : "unavailable: reconnects poll on the backoff timer");
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  EXPECT_EQ(receive(cam, 12), 12u);
  cam.stopStream();
  const emu::EmulatorStats st = g_emu->stats();
  EXPECT_EQ(st.integration_us, 800);
  EXPECT_EQ(st.modulation_100khz, 200);
  EXPECT_EQ(st.frame_period_ms, 30);
  EXPECT_EQ(st.starts, 1u);
  EXPECT_EQ(st.claims, 1u);
  const dp::CounterSnapshot c = cam.counters();
  print("clean", c);
  EXPECT_EQ(corrupted_, 0u);
  EXPECT_GE(c.frames, 12u);
  EXPECT_EQ(c.crc_errors + c.bad_headers + c.partial_frames + c.resyncs + c.seq_gaps + c.disconnects + c.stalls, 0u);
  cam.close();
  // Clean shutdown: the ring was cancelled (discarded URBs came back) and Stop was sent.
  EXPECT_GE(g_emu->stats().discards, 1u);
  EXPECT_EQ(g_emu->stats().stops, 1u);
}

TEST_F(Emulated, AnotherSerialIsNotOpened) {
  drv::PosixClock clock;
  dp::StreamerConfig c = streamerConfig();
  std::snprintf(c.serial, sizeof c.serial, "%s", "SOMEONE-ELSE");
  dp::UsbTofCamera cam(c, linkParams(), clock);
  EXPECT_EQ(cam.open(), fw::Status::NotReady);
  EXPECT_EQ(cam.state(), dp::LinkState::Backoff);
  EXPECT_EQ(cam.counters().open_failures, 1u);
  EXPECT_EQ(g_emu->stats().starts, 0u);
  dp::StreamerConfig ok = streamerConfig();
  std::snprintf(ok.serial, sizeof ok.serial, "%s", "BRT-EMU-0001");
  dp::UsbTofCamera cam2(ok, linkParams(), clock);
  EXPECT_EQ(cam2.open(), fw::Status::Ok);
}

enum class Fault { ShortPacket, CrcError, HeaderCorruption, Garbage, AbsurdLength, SequenceJump, Stall, Unplug };
const char* faultName(Fault f) {
  switch (f) {
    case Fault::ShortPacket: return "short_packet";
    case Fault::CrcError: return "crc_error";
    case Fault::HeaderCorruption: return "header_corrupt";
    case Fault::Garbage: return "garbage";
    case Fault::AbsurdLength: return "absurd_length";
    case Fault::SequenceJump: return "sequence_jump";
    case Fault::Stall: return "stall";
    case Fault::Unplug: return "unplug_replug";
  }
  return "?";
}

class EmulatedFault : public Emulated, public ::testing::WithParamInterface<Fault> {};

TEST_P(EmulatedFault, StreamRecoversAndNoCorruptedFrameGetsThrough) {
  const Fault fault = GetParam();
  drv::PosixClock clock;
  dp::UsbTofCamera cam(streamerConfig(), linkParams(), clock);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  ASSERT_EQ(receive(cam, 4), 4u);
  const dp::CounterSnapshot before = cam.counters();
  bool saw_disconnected = false;
  switch (fault) {
    case Fault::ShortPacket: g_emu->injectShortPacket(); break;
    case Fault::CrcError: g_emu->injectCrcError(); break;
    case Fault::HeaderCorruption: g_emu->injectHeaderCorruption(); break;
    case Fault::Garbage: g_emu->injectGarbage(5000); break;
    case Fault::AbsurdLength: g_emu->injectAbsurdLength(); break;
    case Fault::SequenceJump: g_emu->injectSequenceJump(7); break;
    case Fault::Stall: g_emu->stall(); break;
    case Fault::Unplug:
      g_emu->unplug();
      {
        // Hold the device away until the driver noticed and failed at least two reconnect attempts.
        const int64_t deadline = nowMs() + kWaitMs;
        while (cam.counters().open_failures < before.open_failures + 2 && nowMs() < deadline) {
          if (cam.poll(*frame_) == fw::Status::Disconnected) saw_disconnected = true;
          sleepMs(5);
        }
      }
      g_emu->replug();
      break;
  }
  EXPECT_EQ(receive(cam, 8, &saw_disconnected), 8u) << faultName(fault) << ": the stream did not recover";
  cam.stopStream();
  const dp::CounterSnapshot c = cam.counters();
  print(faultName(fault), c);
  EXPECT_EQ(corrupted_, 0u) << "a frame that differs from the device's rendering reached the consumer";
  switch (fault) {
    case Fault::ShortPacket:
      EXPECT_GE(c.partial_frames, before.partial_frames + 1);
      EXPECT_GE(c.drops, before.drops + 1);
      break;
    case Fault::CrcError:
    case Fault::HeaderCorruption:
      EXPECT_GE(c.crc_errors, before.crc_errors + 1);
      EXPECT_GE(c.drops, before.drops + 1);
      break;
    case Fault::Garbage:
      EXPECT_GE(c.resyncs, before.resyncs + 1);
      EXPECT_GE(c.garbage_bytes, before.garbage_bytes + 5000);
      break;
    case Fault::AbsurdLength:
      EXPECT_GE(c.bad_headers, before.bad_headers + 1);
      EXPECT_GE(c.resyncs, before.resyncs + 1);
      break;
    case Fault::SequenceJump:
      EXPECT_GE(c.seq_gaps, before.seq_gaps + 1);
      EXPECT_GE(c.drops, before.drops + 7);
      break;
    case Fault::Stall:
      EXPECT_GE(c.stalls, before.stalls + 1);
      EXPECT_GE(c.reconnects, before.reconnects + 1);
      EXPECT_GE(g_emu->stats().port_resets, 1u);
      break;
    case Fault::Unplug:
      EXPECT_GE(c.disconnects, before.disconnects + 1);
      EXPECT_GE(c.open_failures, before.open_failures + 2);
      EXPECT_GE(c.reconnects, before.reconnects + 1);
      EXPECT_TRUE(saw_disconnected) << "poll() never reported Disconnected while the device was away";
      break;
  }
  if (fault != Fault::Stall) {
    EXPECT_EQ(c.stalls, 0u);
  }
  if (fault != Fault::Unplug && fault != Fault::Stall) {
    EXPECT_EQ(c.disconnects, 0u);
    EXPECT_EQ(c.reconnects, 0u);
  }
  cam.close();
}

INSTANTIATE_TEST_SUITE_P(AllFaults, EmulatedFault,
                         ::testing::Values(Fault::ShortPacket, Fault::CrcError, Fault::HeaderCorruption, Fault::Garbage,
                                           Fault::AbsurdLength, Fault::SequenceJump, Fault::Stall, Fault::Unplug),
                         [](const ::testing::TestParamInfo<Fault>& i) { return std::string(faultName(i.param)); });

// An unplug that the system sees (sysfs removal and "remove"/"add" uevents): with a backoff far longer than
// the test may wait, only libusb's hotplug arrival can bring the stream back.
TEST_F(Emulated, HotplugArrivalReconnectsBeforeTheBackoffTimer) {
  drv::PosixClock clock;
  dp::StreamerConfig c = streamerConfig();
  c.backoff_initial_ns = 600'000'000'000;  // 10 minutes
  c.backoff_max_ns = 600'000'000'000;
  dp::UsbTofCamera cam(c, linkParams(), clock);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  if (!cam.hotplugSupported()) GTEST_SKIP() << "libusb reports no hotplug support here";
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  ASSERT_EQ(receive(cam, 3), 3u);
  g_emu->unplugAndRemove();
  const int64_t deadline = nowMs() + kWaitMs;
  while (cam.counters().disconnects == 0 && nowMs() < deadline) sleepMs(5);
  ASSERT_EQ(cam.counters().disconnects, 1u);
  sleepMs(100);
  g_emu->replugAndAdd();
  EXPECT_EQ(receive(cam, 5), 5u) << "no reconnect: the hotplug arrival did not cut the backoff short";
  cam.stopStream();
  const dp::CounterSnapshot k = cam.counters();
  print("hotplug", k);
  EXPECT_EQ(k.reconnects, 1u);
  EXPECT_EQ(k.open_failures, 0u);  // no timer-driven attempt happened: the arrival triggered the only one
  EXPECT_EQ(k.found_by_hotplug, 1u);
  EXPECT_EQ(k.found_by_backoff, 0u);
  EXPECT_GE(k.hotplug_arrivals, 1u);
  EXPECT_EQ(corrupted_, 0u);
  cam.close();
}

// A device that never gives cancelled transfers back: stopping must still end, within its bound, and say so.
TEST_F(Emulated, ShutdownCancelIsBoundedWhenTransfersNeverComeBack) {
  drv::PosixClock clock;
  dp::StreamerConfig c = streamerConfig();
  c.cancel_bound_ms = 200;
  dp::UsbTofCamera cam(c, linkParams(), clock);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  ASSERT_EQ(receive(cam, 3), 3u);
  g_emu->stall();               // pending URBs are no longer completed with data...
  g_emu->ignoreDiscards(true);  // ...nor given back when cancelled
  const int64_t t0 = nowMs();
  cam.close();
  const int64_t took = nowMs() - t0;
  std::printf("[shutdown] close() with unanswered cancels took %lld ms (bound 200 ms + the Stop request)\n",
              (long long)took);
  EXPECT_EQ(cam.counters().cancel_timeouts, 1u);
  EXPECT_EQ(g_emu->stats().stops, 1u);                     // the device was still told to stop
  EXPECT_LT(took, 20'000) << "close() did not come back";  // a hang guard, not a performance figure
}

TEST_F(Emulated, ConsumerPollMakesNoHeapAllocation) {
#if defined(USB_TOF_SANITIZED)
  std::printf("skipped: allocation counts are not checked in a sanitizer build\n");
  GTEST_SKIP() << "sanitizer build: the counts are not checked here";
#endif
  drv::PosixClock clock;
  dp::UsbTofCamera cam(streamerConfig(), linkParams(), clock);
  ASSERT_EQ(cam.open(), fw::Status::Ok);
  ASSERT_EQ(cam.startStream(), fw::Status::Ok);
  ASSERT_EQ(receive(cam, 2), 2u);
  uint32_t got = 0;
  const int64_t deadline = nowMs() + kWaitMs;
  uint64_t allocs = 0;
  while (got < 6 && nowMs() < deadline) {
    fw::Status s = fw::Status::Ok;
    allocs += alloc_counter::ofThisThread([&] { s = cam.poll(*frame_); });
    if (s == fw::Status::Ok) ++got;
    else sleepMs(2);
  }
  EXPECT_EQ(got, 6u);
  EXPECT_EQ(allocs, 0u) << "poll() allocated on the consumer's thread";
  cam.close();
}

// libusb's own allocation per asynchronous submit, measured on this thread with the real library: the
// allocations of libusb_submit_transfer minus those of one plain usbfs ioctl through the same path
// (libusb_clear_halt: one ioctl, no allocation of libusb's own), so the preload's share is taken out.
TEST_F(Emulated, LibusbAllocationsPerSubmitAreMeasured) {
#if defined(USB_TOF_SANITIZED)
  std::printf("skipped: allocation counts are not checked in a sanitizer build\n");
  GTEST_SKIP() << "sanitizer build: the counts are not checked here";
#endif
  libusb_context* ctx = nullptr;
  ASSERT_EQ(libusb_init(&ctx), 0);
  libusb_device_handle* h = libusb_open_device_with_vid_pid(ctx, dp::kDefaultVid, dp::kDefaultPid);
  ASSERT_NE(h, nullptr);
  ASSERT_EQ(libusb_claim_interface(h, 0), 0);
  ASSERT_EQ(
      libusb_control_transfer(h, dp::kRequestTypeOut, static_cast<uint8_t>(dp::Request::Start), 0, 0, nullptr, 0, 1000),
      0);
  constexpr int kRounds = 20;
  static uint8_t buf[64 * 1024];
  libusb_transfer* t = libusb_alloc_transfer(0);
  ASSERT_NE(t, nullptr);
  int done = 0;
  uint64_t submit_allocs = 0, ioctl_allocs = 0;
  for (int i = 0; i < kRounds; ++i) {
    done = 0;
    libusb_fill_bulk_transfer(
        t, h, dp::kBulkInEndpoint, buf, sizeof buf, [](libusb_transfer* x) { *static_cast<int*>(x->user_data) = 1; },
        &done, 0);
    int r = -1;
    submit_allocs += alloc_counter::ofThisThread([&] { r = libusb_submit_transfer(t); });
    ASSERT_EQ(r, 0);
    const int64_t deadline = nowMs() + kWaitMs;
    while (!done && nowMs() < deadline) {
      timeval tv{0, 10'000};
      libusb_handle_events_timeout_completed(ctx, &tv, &done);
    }
    ASSERT_TRUE(done);
    int rc = -1;
    ioctl_allocs += alloc_counter::ofThisThread([&] { rc = libusb_clear_halt(h, dp::kBulkInEndpoint); });
    ASSERT_EQ(rc, 0);
  }
  const double per_submit = double(submit_allocs) / kRounds;
  const double per_ioctl = double(ioctl_allocs) / kRounds;
  std::printf(
      "[alloc] libusb_submit_transfer: %.2f allocations per call (umockdev path); one usbfs ioctl: %.2f; "
      "libusb's own: %.2f per submit\n",
      per_submit, per_ioctl, per_submit - per_ioctl);
  // libusb 1.0.26 allocates the usbfs URB once per submit; the figure is documented in drivers/usb_tof.
  EXPECT_GE(per_submit - per_ioctl, 0.99);
  EXPECT_LE(per_submit - per_ioctl, 1.01);
  libusb_free_transfer(t);
  (void)libusb_control_transfer(h, dp::kRequestTypeOut, static_cast<uint8_t>(dp::Request::Stop), 0, 0, nullptr, 0,
                                1000);
  libusb_release_interface(h, 0);
  libusb_close(h);
  libusb_exit(ctx);
}

}  // namespace
