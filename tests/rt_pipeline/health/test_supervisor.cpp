// The health supervisor on a fake clock with fake outputs: which checks kick, which withhold, and when.
#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <thread>
#include <vector>

#include "rt_pipeline/health/supervisor.hpp"
#include "tests/rt_pipeline/health/alloc_counter.hpp"
#include "tests/rt_pipeline/health/fakes.hpp"

namespace {

using namespace rt::health;
using health_test::FakeLine;
using health_test::FakeServiceManager;
using health_test::FakeTime;
using health_test::FakeWatchdog;

constexpr int64_t kFrame = cfg::kFramePeriodNs;
constexpr int64_t kSec = 1'000'000'000;

//! A simulated kiosk: the five firmware threads with their default thresholds, systemd (WATCHDOG_USEC =
//! 10 s), /dev/watchdog (10 s granted) and the heartbeat and LED lines, all on one fake clock.
struct Kiosk {
  explicit Kiosk(SupervisorConfig cfg = {}, int64_t sd_interval = 10 * kSec)
      : sup(std::make_unique<Supervisor>(cfg)), wd(t), hb(t), led(t), sm(t, sd_interval) {
    for (const ThreadThresholds& th : {kExecutiveThread, kTofIoThread, kCamIoThread, kRenderThread, kLoggerThread}) {
      const fw::Result<ThreadId> id = sup->registerThread(th);
      EXPECT_TRUE(id.ok());
      ids.push_back(id.value());
    }
    wd.max_s = 10;
    EXPECT_EQ(sup->addWatchdog(wd, 10), fw::Status::Ok);
    EXPECT_EQ(sup->setNotifier(sm), fw::Status::Ok);
    EXPECT_EQ(sup->setHeartbeatLine(hb), fw::Status::Ok);
    EXPECT_EQ(sup->setStatusLed(led), fw::Status::Ok);
  }
  fw::Status start() { return sup->start(t.now_ns); }
  //! Every thread beats now, then the frame's check runs.
  HealthReport frame(uint32_t skip_mask = 0) {
    for (uint32_t i = 0; i < ids.size(); ++i) {
      if (!(skip_mask & (1u << i))) sup->beat(ids[i], t.now_ns);
    }
    const HealthReport r = sup->check(t.now_ns);
    t.now_ns += kFrame;
    return r;
  }
  FakeTime t;
  std::unique_ptr<Supervisor> sup;
  FakeWatchdog wd;
  FakeLine hb;
  FakeLine led;
  FakeServiceManager sm;
  std::vector<ThreadId> ids;
};

TEST(Supervisor, RegistrationValidatesAndIsBounded) {
  Supervisor s;
  EXPECT_EQ(s.registerThread(nullptr, 1, 2).status(), fw::Status::InvalidArg);
  EXPECT_EQ(s.registerThread("", 1, 2).status(), fw::Status::InvalidArg);
  EXPECT_EQ(s.registerThread("a", 0, 2).status(), fw::Status::InvalidArg);
  EXPECT_EQ(s.registerThread("a", 5, 5).status(), fw::Status::InvalidArg);  // fatal must exceed warn
  for (uint32_t i = 0; i < kMaxThreads; ++i) {
    char name[8];
    std::snprintf(name, sizeof name, "t%u", i);
    const fw::Result<ThreadId> id = s.registerThread(name, 10, 20);
    ASSERT_TRUE(id.ok());
    EXPECT_EQ(id.value(), i);
  }
  EXPECT_EQ(s.registerThread("extra", 10, 20).status(), fw::Status::NoSpace);
  EXPECT_EQ(s.findThread("t3").value(), 3u);
  EXPECT_EQ(s.findThread("nope").status(), fw::Status::InvalidArg);
  const fw::Result<ThreadId> long_name = Supervisor().registerThread("a_very_long_thread_name_indeed", 1, 2);
  EXPECT_TRUE(long_name.ok());
  ASSERT_EQ(s.start(0), fw::Status::Ok);
  EXPECT_EQ(s.start(0), fw::Status::Busy);
  EXPECT_EQ(s.registerThread("late", 10, 20).status(), fw::Status::Busy);
  FakeTime t;
  FakeWatchdog wd(t);
  EXPECT_EQ(s.addWatchdog(wd), fw::Status::Busy);
}

TEST(Supervisor, LongNamesAreTruncatedNotOverrun) {
  Supervisor s;
  ASSERT_TRUE(s.registerThread("a_very_long_thread_name_indeed", 1, 2).ok());
  EXPECT_EQ(std::strlen(s.thread(0).name), kThreadNameChars);
  EXPECT_EQ(std::strncmp(s.thread(0).name, "a_very_long_thread_name_indeed", kThreadNameChars), 0);
}

TEST(Supervisor, StartRefusesThresholdsThatDoNotFitTheWatchdogPeriod) {
  Supervisor none;
  EXPECT_EQ(none.start(0), fw::Status::InvalidArg);  // nothing to supervise

  FakeTime t;
  FakeWatchdog wd(t);
  wd.max_s = 2;  // the hardware grants at most 2 s
  Supervisor s;
  ASSERT_TRUE(s.registerThread("slow", 500'000'000, 2 * kSec).ok());
  ASSERT_EQ(s.addWatchdog(wd, 10), fw::Status::Ok);
  EXPECT_EQ(wd.requested_s, 10u);
  EXPECT_EQ(s.supervisionWindowNs(), 2 * kSec);  // the granted timeout, not the requested one
  EXPECT_EQ(s.watchdogKickPeriodNs(0), kSec);
  EXPECT_EQ(s.start(0), fw::Status::InvalidArg);  // 2 s fatal + one frame does not fit in 2 s

  FakeServiceManager sm(t, 3 * kSec);
  Supervisor s2;
  ASSERT_TRUE(s2.registerThread("slow", 500'000'000, 2 * kSec).ok());
  ASSERT_EQ(s2.setNotifier(sm), fw::Status::Ok);
  EXPECT_EQ(s2.systemdKickPeriodNs(), 3 * kSec / 2);
  EXPECT_EQ(s2.start(0), fw::Status::Ok);  // 2 s + 45 ms fits in WATCHDOG_USEC = 3 s
}

TEST(Supervisor, AddWatchdogFallsBackToTheTimeoutInForce) {
  FakeTime t;
  FakeWatchdog fixed(t);
  fixed.set_status = fw::Status::Unsupported;
  fixed.timeout_s = 7;
  Supervisor s;
  ASSERT_EQ(s.addWatchdog(fixed, 10), fw::Status::Ok);
  EXPECT_EQ(s.supervisionWindowNs(), 7 * kSec);

  FakeWatchdog broken(t);
  broken.set_status = fw::Status::IoError;
  broken.get_status = fw::Status::IoError;
  EXPECT_EQ(s.addWatchdog(broken, 10), fw::Status::IoError);
  EXPECT_EQ(s.supervisionWindowNs(), 7 * kSec);  // the broken one was not added
  FakeWatchdog second(t);
  ASSERT_EQ(s.addWatchdog(second, 5), fw::Status::Ok);
  FakeWatchdog third(t);
  EXPECT_EQ(s.addWatchdog(third, 5), fw::Status::NoSpace);
  EXPECT_EQ(s.supervisionWindowNs(), 5 * kSec);
  EXPECT_EQ(s.addWatchdog(third, 0), fw::Status::NoSpace);
}

TEST(Supervisor, ReportsAWatchdogCausedReboot) {
  FakeTime t;
  FakeWatchdog clean(t);
  Supervisor a;
  ASSERT_EQ(a.addWatchdog(clean), fw::Status::Ok);
  EXPECT_FALSE(a.previousBootWasWatchdogReset());
  FakeWatchdog reset(t);
  reset.boot.watchdog_reset = true;
  Supervisor b;
  ASSERT_EQ(b.addWatchdog(reset), fw::Status::Ok);
  EXPECT_TRUE(b.previousBootWasWatchdogReset());
  // It is said in the start-up status line too (systemctl status, the journal).
  FakeServiceManager sm(t, 0);
  ASSERT_EQ(b.setNotifier(sm), fw::Status::Ok);
  ASSERT_TRUE(b.registerThread("a", 100, 1000).ok());
  ASSERT_EQ(b.start(0), fw::Status::Ok);
  EXPECT_EQ(sm.find("STATUS=starting: 1 threads supervised; previous boot ended in a watchdog reset"), 0);
  EXPECT_EQ(sm.countOf("WATCHDOG=1"), 0u);
  EXPECT_EQ(b.check(0).systemd_kicked, false);  // WATCHDOG_USEC unset: systemd supervises nothing
}

TEST(Supervisor, ReadyOnceEveryThreadHasBeaten) {
  Kiosk k;
  ASSERT_EQ(k.start(), fw::Status::Ok);
  EXPECT_EQ(k.sm.find("STATUS=starting: 5 threads supervised"), 0);
  // Everyone but the logger beats: still starting, kicks continue, no READY.
  for (int i = 0; i < 10; ++i) {
    const HealthReport r = k.frame(1u << 4);
    EXPECT_EQ(r.state, State::Starting);
    EXPECT_TRUE(r.kicks_allowed);
  }
  EXPECT_EQ(k.sm.countOf("READY=1"), 0u);
  EXPECT_EQ(k.sm.countOf("STATUS="), 1u);  // only the start-up one
  const HealthReport r = k.frame();
  EXPECT_EQ(r.state, State::Ok);
  EXPECT_TRUE(r.state_changed);
  const int ok = k.sm.find("STATUS=ok: 5 threads alive");
  ASSERT_GE(ok, 0);
  EXPECT_EQ(k.sm.find("READY=1"), ok + 1);  // status first, then ready
  for (int i = 0; i < 100; ++i) k.frame();
  EXPECT_EQ(k.sm.countOf("READY=1"), 1u);
  EXPECT_EQ(k.sup->counters().state_changes, 1u);
}

TEST(Supervisor, KicksRunAtHalfTheGrantedPeriods) {
  Kiosk k;
  ASSERT_EQ(k.start(), fw::Status::Ok);
  const int64_t t0 = k.t.now_ns;
  for (int i = 0; i < 2000; ++i) k.frame();  // 90 s
  const int64_t span = k.t.now_ns - t0;
  // systemd every 5 s (10 s / 2) and /dev/watchdog every 5 s (10 s / 2), to within one frame each.
  const uint64_t expect = static_cast<uint64_t>(span / (5 * kSec));
  EXPECT_GE(k.sm.watchdogs, expect);
  EXPECT_LE(k.sm.watchdogs, expect + 1);
  EXPECT_GE(k.wd.keepalives, expect);
  EXPECT_LE(k.wd.keepalives, expect + 1);
  // The heartbeat line toggles on every check: a square wave of half the frame rate.
  EXPECT_EQ(k.hb.count, 2000u);
  for (uint32_t i = 1; i < 200; ++i) EXPECT_NE(k.hb.value[i], k.hb.value[i - 1]);
  EXPECT_EQ(k.sup->counters().kicks_withheld, 0u);
}

TEST(Supervisor, HeartbeatTogglePeriodIsHonoured) {
  SupervisorConfig cfg;
  cfg.heartbeat_toggle_ns = 500'000'000;  // an external watchdog chip fed at 1 Hz
  Kiosk k(cfg);
  ASSERT_EQ(k.start(), fw::Status::Ok);
  for (int i = 0; i < 400; ++i) k.frame();  // 18 s
  ASSERT_GE(k.hb.count, 30u);
  for (uint32_t i = 1; i < k.hb.count; ++i) {
    const int64_t gap = k.hb.at_ns[i] - k.hb.at_ns[i - 1];
    EXPECT_GE(gap, cfg.heartbeat_toggle_ns);
    EXPECT_LT(gap, cfg.heartbeat_toggle_ns + kFrame);
  }
}

//! Runs a kiosk, hangs one thread at `hang_at`, and checks that every output's last kick comes within
//! the thread's fatal threshold plus one frame of the hang, and that none follows for a minute.
void expectHangStopsKicks(uint32_t victim, bool inject) {
  Kiosk k;
  ASSERT_EQ(k.start(), fw::Status::Ok);
  for (int i = 0; i < 300; ++i) ASSERT_TRUE(k.frame().kicks_allowed);
  const int64_t hang_at = k.t.now_ns;  // the victim's last beat is in the previous frame
  const int64_t last_beat = hang_at - kFrame;
  if (inject) k.sup->hangThread(k.ids[victim]);
  const uint32_t skip = inject ? 0u : (1u << victim);  // injected: beats still called but ignored
  bool fault_seen = false;
  int64_t fault_at = -1;
  for (int i = 0; i < 60 * 23; ++i) {
    const HealthReport r = k.frame(skip);
    if (r.state == State::Fault && !fault_seen) {
      fault_seen = true;
      fault_at = k.t.now_ns - kFrame;
      EXPECT_EQ(r.worst, static_cast<int8_t>(victim));
      EXPECT_FALSE(r.kicks_allowed);
    }
  }
  ASSERT_TRUE(fault_seen);
  const int64_t fatal = k.sup->thread(k.ids[victim]).fatal_ns;
  EXPECT_GT(fault_at - last_beat, fatal);
  EXPECT_LE(fault_at - last_beat, fatal + kFrame);
  const int64_t window = k.sup->supervisionWindowNs();
  for (int64_t last : {k.sm.last_watchdog_ns, k.wd.last_keepalive_ns, k.hb.last_write_ns}) {
    EXPECT_LT(last, fault_at);
    EXPECT_LE(last - last_beat, fatal + kFrame);
    EXPECT_LT(last - hang_at, window);  // stopped within one watchdog period of the hang
  }
  EXPECT_EQ(k.sup->thread(k.ids[victim]).level, Level::Fatal);
  EXPECT_EQ(k.sup->counters().fatals, 1u);
  EXPECT_GT(k.sup->counters().kicks_withheld, 1000u);
  if (inject) {
    EXPECT_GT(k.sup->thread(k.ids[victim]).ignored, 1000u);
    EXPECT_TRUE(k.sup->thread(k.ids[victim]).hang_injected);
  }
  char expect[96];
  std::snprintf(expect, sizeof expect, "STATUS=fault: %s silent", k.sup->thread(k.ids[victim]).name);
  EXPECT_EQ(k.sm.countOf(expect), 1u);
}

TEST(Supervisor, InjectedHangOfTofIoStopsAllKicksWithinOnePeriod) { expectHangStopsKicks(1, true); }
TEST(Supervisor, DeadLoggerStopsAllKicksWithinOnePeriod) { expectHangStopsKicks(4, false); }
TEST(Supervisor, HungRendererStopsAllKicksWithinOnePeriod) { expectHangStopsKicks(3, true); }

TEST(Supervisor, SingleSlowFrameDoesNotStopTheKicks) {
  Kiosk k;
  ASSERT_EQ(k.start(), fw::Status::Ok);
  for (int i = 0; i < 200; ++i) k.frame();
  const uint64_t hb_before = k.hb.count;
  // One frame of the executive takes 400 ms: no check runs meanwhile, the I/O threads keep beating.
  const int64_t slow_end = k.t.now_ns + 400'000'000;
  while (k.t.now_ns < slow_end) {
    for (uint32_t i = 1; i < k.ids.size(); ++i) k.sup->beat(k.ids[i], k.t.now_ns);
    k.t.now_ns += kFrame;
  }
  const HealthReport late = k.frame(1u << 0);  // the check at the end of the slow frame
  EXPECT_EQ(late.state, State::Degraded);
  EXPECT_EQ(late.worst, 0);
  EXPECT_GT(late.worst_age_ns, kExecutiveThread.warn_ns);
  EXPECT_TRUE(late.kicks_allowed);
  EXPECT_TRUE(late.heartbeat_toggled);
  const HealthReport back = k.frame();
  EXPECT_EQ(back.state, State::Ok);
  for (int i = 0; i < 400; ++i) EXPECT_TRUE(k.frame().kicks_allowed);
  EXPECT_EQ(k.sup->counters().kicks_withheld, 0u);
  EXPECT_EQ(k.sup->counters().warnings, 1u);
  EXPECT_EQ(k.sup->counters().fatals, 0u);
  EXPECT_EQ(k.hb.count, hb_before + 402);  // one toggle per check, the slow one included
  EXPECT_EQ(k.sm.countOf("STATUS=degraded: executive late"), 1u);
  // systemd and /dev/watchdog never went longer than half their period plus the slow frame unkicked.
  EXPECT_GE(k.sm.watchdogs, 5u);
  EXPECT_GE(k.wd.keepalives, 5u);
}

TEST(Supervisor, WarningAndFatalThresholdsAreExclusiveBounds) {
  FakeTime t;
  Supervisor s;
  const ThreadId a = s.registerThread("a", 100, 1000).value();
  ASSERT_EQ(s.start(0), fw::Status::Ok);
  s.beat(a, 0);
  EXPECT_EQ(s.check(100).state, State::Ok);  // age == warn: still Ok
  EXPECT_EQ(s.thread(a).level, Level::Ok);
  EXPECT_EQ(s.check(101).state, State::Degraded);
  EXPECT_EQ(s.thread(a).level, Level::Warning);
  EXPECT_EQ(s.check(1000).state, State::Degraded);  // age == fatal: still Warning
  EXPECT_EQ(s.check(1001).state, State::Fault);
  EXPECT_EQ(s.thread(a).level, Level::Fatal);
  EXPECT_EQ(s.thread(a).age_ns, 1001);
  EXPECT_EQ(s.thread(a).warnings, 1u);
  EXPECT_EQ(s.thread(a).fatals, 1u);
  EXPECT_EQ(s.counters().warnings, 1u);
  EXPECT_EQ(s.counters().fatals, 1u);
  EXPECT_EQ(s.counters().checks, 4u);
}

TEST(Supervisor, WarningsAreCountedPerEpisode) {
  Supervisor s;
  const ThreadId a = s.registerThread("a", 100, 1000).value();
  ASSERT_EQ(s.start(0), fw::Status::Ok);
  int64_t t = 0;
  for (int episode = 0; episode < 3; ++episode) {
    s.beat(a, t);
    s.check(t + 50);
    s.check(t + 200);  // late
    s.check(t + 300);  // still the same episode
    t += 400;
  }
  EXPECT_EQ(s.thread(a).warnings, 3u);
  EXPECT_EQ(s.counters().warnings, 3u);
}

TEST(Supervisor, AThreadThatNeverStartsBecomesFatal) {
  FakeTime t;
  FakeServiceManager sm(t, 10 * kSec);
  Supervisor s;
  const ThreadId a = s.registerThread("a", 100, 1000).value();
  const ThreadId b = s.registerThread("b", 100, 1000).value();
  ASSERT_EQ(s.setNotifier(sm), fw::Status::Ok);
  ASSERT_EQ(s.start(0), fw::Status::Ok);
  for (int64_t now = 0; now <= 1000; now += 50) {
    s.beat(a, now);
    EXPECT_EQ(s.check(now).state, State::Starting);
  }
  EXPECT_EQ(s.thread(b).level, Level::Starting);
  s.beat(a, 1050);
  const HealthReport r = s.check(1050);
  EXPECT_EQ(r.state, State::Fault);
  EXPECT_EQ(r.worst, static_cast<int8_t>(b));
  EXPECT_EQ(sm.countOf("READY=1"), 0u);  // never became ready
}

TEST(Supervisor, FaultLatchesUntilRestart) {
  Kiosk k;
  ASSERT_EQ(k.start(), fw::Status::Ok);
  for (int i = 0; i < 50; ++i) k.frame();
  for (int i = 0; i < 50; ++i) k.frame(1u << 1);  // tof_io silent for 2.25 s
  EXPECT_EQ(k.sup->state(), State::Fault);
  const uint64_t kicks = k.sm.watchdogs + k.wd.keepalives + k.hb.count;
  const HealthReport r = k.frame();  // tof_io beats again
  EXPECT_EQ(r.state, State::Fault);
  EXPECT_EQ(r.dead, 0u);
  for (int i = 0; i < 500; ++i) EXPECT_FALSE(k.frame().kicks_allowed);
  EXPECT_EQ(k.sm.watchdogs + k.wd.keepalives + k.hb.count, kicks);
}

TEST(Supervisor, UnlatchedFaultResumesKicksWhenTheThreadRecovers) {
  SupervisorConfig cfg;
  cfg.latch_fault = false;
  Kiosk k(cfg);
  ASSERT_EQ(k.start(), fw::Status::Ok);
  for (int i = 0; i < 50; ++i) k.frame();
  for (int i = 0; i < 50; ++i) k.frame(1u << 1);
  EXPECT_EQ(k.sup->state(), State::Fault);
  const uint64_t toggles = k.hb.count;
  const HealthReport r = k.frame();
  EXPECT_EQ(r.state, State::Ok);
  EXPECT_TRUE(r.kicks_allowed);
  EXPECT_EQ(k.hb.count, toggles + 1);
  EXPECT_EQ(k.sm.countOf("READY=1"), 1u);  // not sent again
}

//! The LED's on-times and off-times (ns) observed between t0 and t1 from the line's writes.
struct Blink {
  int64_t min_on = INT64_MAX, max_on = 0, min_off = INT64_MAX, max_off = 0;
  uint32_t edges = 0;
};
Blink observe(const FakeLine& led, int64_t t0, int64_t t1) {
  Blink b;
  int64_t prev_t = -1;
  bool prev_v = false;
  for (uint32_t i = 0; i < led.count && i < FakeLine::kMaxWrites; ++i) {
    if (led.at_ns[i] < t0 || led.at_ns[i] > t1) continue;
    if (prev_t >= 0) {
      const int64_t d = led.at_ns[i] - prev_t;
      if (prev_v) {
        b.min_on = std::min(b.min_on, d);
        b.max_on = std::max(b.max_on, d);
      } else {
        b.min_off = std::min(b.min_off, d);
        b.max_off = std::max(b.max_off, d);
      }
      ++b.edges;
    }
    prev_t = led.at_ns[i];
    prev_v = led.value[i];
  }
  return b;
}

TEST(Supervisor, StatusLedShowsOkDegradedAndFaultPatterns) {
  Kiosk k;
  ASSERT_EQ(k.start(), fw::Status::Ok);
  for (int i = 0; i < 10; ++i) k.frame();
  // Ok: steady on, no writes at all once on.
  const uint32_t writes_ok = k.led.count;
  const int64_t ok_from = k.t.now_ns;
  for (int i = 0; i < 200; ++i) ASSERT_EQ(k.frame().state, State::Ok);
  EXPECT_TRUE(k.led.level);
  EXPECT_EQ(k.led.count, writes_ok);
  EXPECT_EQ(observe(k.led, ok_from, k.t.now_ns).edges, 0u);

  // Degraded (the renderer alive but its heartbeat always 500 ms old): slow blink, 1 s on / 1 s off.
  const int64_t deg_from = k.t.now_ns;
  for (int i = 0; i < 400; ++i) {
    k.sup->beat(k.ids[3], k.t.now_ns - 500'000'000);
    ASSERT_EQ(k.frame(1u << 3).state, State::Degraded);
  }
  const Blink slow = observe(k.led, deg_from + 2 * kSec, k.t.now_ns);
  EXPECT_GE(slow.edges, 10u);
  EXPECT_GE(slow.min_on, kSec - kFrame);
  EXPECT_LE(slow.max_on, kSec + kFrame);
  EXPECT_GE(slow.min_off, kSec - kFrame);
  EXPECT_LE(slow.max_off, kSec + kFrame);

  // Fault: fast blink, 4 Hz (125 ms on / 125 ms off, quantised to the 45 ms checks).
  k.sup->hangThread(k.ids[2]);
  for (int i = 0; i < 60; ++i) k.frame();
  ASSERT_EQ(k.sup->state(), State::Fault);
  const int64_t fault_from = k.t.now_ns;
  for (int i = 0; i < 200; ++i) k.frame();
  const Blink fast = observe(k.led, fault_from, k.t.now_ns);
  EXPECT_GE(fast.edges, 60u);
  EXPECT_GE(fast.min_on, kLedSlotNs - kFrame);
  EXPECT_LE(fast.max_on, kLedSlotNs + kFrame);
  EXPECT_GE(fast.min_off, kLedSlotNs - kFrame);
  EXPECT_LE(fast.max_off, kLedSlotNs + kFrame);
}

TEST(Supervisor, StartingBlipsTheLed) {
  Kiosk k;
  ASSERT_EQ(k.start(), fw::Status::Ok);
  for (int i = 0; i < 90; ++i) ASSERT_EQ(k.frame(1u << 4).state, State::Starting);  // 4 s
  const Blink b = observe(k.led, 0, k.t.now_ns);
  EXPECT_GE(b.edges, 3u);
  EXPECT_LE(b.max_on, kLedSlotNs + kFrame);              // short on
  EXPECT_GE(b.min_off, 2 * kSec - kLedSlotNs - kFrame);  // long off
}

TEST(Supervisor, OutputFailuresAreCountedAndRetried) {
  Kiosk k;
  ASSERT_EQ(k.start(), fw::Status::Ok);
  k.wd.fail_keepalives = 3;
  k.hb.fail_writes = 2;
  k.led.fail_writes = 1;
  for (int i = 0; i < 10; ++i) k.frame();
  EXPECT_EQ(k.sup->counters().output_errors, 6u);
  EXPECT_EQ(k.wd.keepalives, 1u);  // the fourth try, at the fourth check
  EXPECT_EQ(k.wd.last_keepalive_ns, 3 * kFrame);
  EXPECT_EQ(k.hb.count, 8u);
  EXPECT_TRUE(k.led.level);
  k.sm.fail_next = 1;  // the next message (STATUS= of the next state change) fails
  k.sup->hangThread(k.ids[0]);
  for (int i = 0; i < 30; ++i) k.frame();
  EXPECT_EQ(k.sup->counters().output_errors, 7u);
}

TEST(Supervisor, ShutdownStopsEverythingCleanly) {
  Kiosk k;
  ASSERT_EQ(k.start(), fw::Status::Ok);
  for (int i = 0; i < 10; ++i) k.frame();
  const uint64_t keepalives = k.wd.keepalives;
  const uint32_t toggles = k.hb.count;
  k.sup->shutdown();
  EXPECT_TRUE(k.wd.magic_closed);
  EXPECT_FALSE(k.led.level);
  EXPECT_EQ(k.sm.countOf("STOPPING=1"), 1u);
  EXPECT_EQ(k.sup->state(), State::Stopped);
  for (int i = 0; i < 200; ++i) {
    const HealthReport r = k.frame();
    EXPECT_EQ(r.state, State::Stopped);
    EXPECT_FALSE(r.kicks_allowed);
  }
  EXPECT_EQ(k.wd.keepalives, keepalives);
  EXPECT_EQ(k.hb.count, toggles);
  k.sup->shutdown();  // idempotent
  EXPECT_EQ(k.sm.countOf("STOPPING=1"), 1u);
  EXPECT_EQ(k.sup->start(k.t.now_ns), fw::Status::Busy);
}

TEST(Supervisor, CheckBeforeStartKicksNothing) {
  Kiosk k;
  for (int i = 0; i < 10; ++i) EXPECT_EQ(k.frame().state, State::Stopped);
  EXPECT_EQ(k.wd.keepalives, 0u);
  EXPECT_EQ(k.hb.count, 0u);
  EXPECT_EQ(k.sm.count, 0u);
}

TEST(Supervisor, BadIdsAndInjectedHangsAreCounted) {
  Supervisor s;
  const ThreadId a = s.registerThread("a", 100, 1000).value();
  ASSERT_EQ(s.start(0), fw::Status::Ok);
  s.beat(7, 10);
  s.beat(200, 10);
  s.hangThread(a);
  s.beat(a, 10);
  s.beat(a, 20);
  s.hangThread(9);  // unknown: ignored
  s.check(30);
  EXPECT_EQ(s.counters().bad_beats, 2u);
  EXPECT_EQ(s.counters().ignored_beats, 2u);
  EXPECT_EQ(s.thread(a).beats, 0u);
  s.resumeThread(a);
  s.beat(a, 40);
  EXPECT_EQ(s.check(50).state, State::Ok);
  EXPECT_EQ(s.thread(a).beats, 1u);
  EXPECT_FALSE(s.thread(a).hang_injected);
}

TEST(Supervisor, SameInputsGiveTheSameReports) {
  auto run = [](std::vector<HealthReport>& out) {
    Kiosk k;
    ASSERT_EQ(k.start(), fw::Status::Ok);
    for (uint32_t i = 0; i < 600; ++i) {
      const uint32_t skip = (i % 7 == 0 ? 1u : 0u) | (i > 300 && i < 350 ? 1u << 3 : 0u) | (i > 400 ? 1u << 2 : 0u);
      out.push_back(k.frame(skip));
    }
  };
  std::vector<HealthReport> a, b;
  run(a);
  run(b);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(HealthReport)), 0);
}

TEST(Supervisor, BeatsFromOtherThreadsAreSeen) {
  Supervisor s;
  std::array<ThreadId, 4> ids{};
  for (uint32_t i = 0; i < ids.size(); ++i) {
    char name[8];
    std::snprintf(name, sizeof name, "w%u", i);
    ids[i] = s.registerThread(name, 1'000'000, 2'000'000).value();
  }
  std::atomic<int64_t> now{0};
  std::atomic<bool> stop{false};
  ASSERT_EQ(s.start(0), fw::Status::Ok);
  std::vector<std::thread> workers;
  for (uint32_t i = 0; i < ids.size(); ++i) {
    workers.emplace_back([&, i] {
      while (!stop.load()) {
        s.beat(ids[i], now.load());
        std::this_thread::yield();
      }
    });
  }
  // The RT side advances time in 10 us steps and waits until every worker has beaten at the new time
  // before checking: every check must then see every thread alive.
  uint32_t faults = 0;
  for (int step = 1; step <= 200; ++step) {
    now.store(step * 10'000);
    for (uint32_t i = 0; i < ids.size(); ++i) {
      const uint64_t b0 = s.thread(ids[i]).beats;
      while (s.thread(ids[i]).beats < b0 + 2) std::this_thread::yield();
    }
    faults += s.check(now.load()).state == State::Fault;
  }
  stop.store(true);
  for (std::thread& w : workers) w.join();
  EXPECT_EQ(faults, 0u);
  EXPECT_EQ(s.state(), State::Ok);
}

TEST(HealthAlloc, CounterSeesAllocations) {
  health_test::armAllocCounter();
  // volatile: the compiler may not elide the allocations.
  void* volatile p = std::malloc(32);
  int* volatile q = new int(4);
  char* volatile d = strdup("inside libc");  // libc's own allocation is seen too
  const uint64_t n = health_test::disarmAllocCounter();
  std::free(p);
  delete q;
  std::free(d);
  EXPECT_EQ(n, 3u);
}

TEST(HealthAlloc, CheckAndBeatMakeNoHeapAllocation) {
  Kiosk k;
  ASSERT_EQ(k.start(), fw::Status::Ok);
  for (int i = 0; i < 20; ++i) k.frame();
  // Measured across every state and transition: Ok, a slow frame (Degraded), recovery, a hang (Fault),
  // withheld kicks, LED blinking, STATUS= text formatting, bad ids and injected hangs.
  health_test::armAllocCounter();
  for (int i = 0; i < 200; ++i) k.frame();
  k.t.now_ns += 300'000'000;
  k.frame(0x1f);  // the check after a 300 ms stall, before anyone beat again
  for (int i = 0; i < 50; ++i) k.frame();
  k.sup->beat(99, k.t.now_ns);
  k.sup->hangThread(k.ids[1]);
  for (int i = 0; i < 200; ++i) k.frame();
  const ThreadHealth th = k.sup->thread(k.ids[1]);
  const uint64_t allocs = health_test::disarmAllocCounter();
  EXPECT_EQ(th.level, Level::Fatal);
  EXPECT_EQ(k.sup->state(), State::Fault);
  EXPECT_GE(k.sup->counters().state_changes, 4u);
  EXPECT_EQ(allocs, 0u) << "heap allocations in Supervisor::check/beat";
}

}  // namespace
