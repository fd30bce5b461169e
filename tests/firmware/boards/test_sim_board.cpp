// The executive on the simulated board: a long paced run whose deadline log agrees with the executive's
// statistics, an injected stall that produces exactly its records blamed on the right stage, and unpaced
// runs that are deterministic and match a paced run frame for frame. Misses are reported as figures; no
// test asserts on wall-clock time.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <ctime>
#include <thread>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "firmware/boards/config_binding.hpp"
#include "firmware/boards/system.hpp"
#include "firmware/config/last_good.hpp"
#include "firmware/log/miss_log.hpp"
#include "rt_pipeline/types.hpp"

namespace {

std::string tempPath(const char* name) {
  char tmpl[] = "/tmp/backreach-board-XXXXXX";
  const char* d = mkdtemp(tmpl);
  return std::string(d ? d : "/tmp") + "/" + name;
}

std::vector<uint8_t> readAll(const std::string& path) {
  std::vector<uint8_t> out;
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return out;
  uint8_t buf[65536];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out.insert(out.end(), buf, buf + n);
  std::fclose(f);
  return out;
}

boards::BoardConfig baseConfig(const std::string& log) {
  boards::BoardConfig c;
  c.pipeline.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  c.log_path = log.empty() ? nullptr : log.c_str();
  c.journal = false;
  return c;
}

void printStats(const boards::System& b, const char* what) {
  const auto& e = b.executive();
  const auto& k = e.counters();
  std::printf(
      "[ figures  ] %s: %llu frames, %llu misses, %llu frames over a stage budget, %llu periods skipped, "
      "%llu without a sensor frame; frame median %.2f ms p99 %.2f ms max %.2f ms; sensor->publish median %.2f ms\n",
      what, (unsigned long long)k.frames, (unsigned long long)k.misses, (unsigned long long)k.overrun_frames,
      (unsigned long long)k.skipped_periods, (unsigned long long)k.no_frame, e.frameTime().quantileNs(0.5) / 1e6,
      e.frameTime().quantileNs(0.99) / 1e6, e.frameTime().maxNs() / 1e6, e.latency().quantileNs(0.5) / 1e6);
  for (uint32_t s = 0; s < e.stageCount(); ++s) {
    const auto& st = e.stageStats(uint8_t(s));
    std::printf("[ figures  ]   %-9s budget %6lld us  median %7.0f us  p99 %7.0f us  max %7.0f us  overruns %llu\n",
                e.stageName(uint8_t(s)), (long long)(e.stageBudgetNs(uint8_t(s)) / 1000), st.time.quantileNs(0.5) / 1e3,
                st.time.quantileNs(0.99) / 1e3, st.time.maxNs() / 1e3, (unsigned long long)st.overruns);
  }
}

// 2,000 frames at the real 45 ms cadence (90 s): every frame with a miss or an overrun is in the log, and
// the log's counts per stage agree with the executive's.
TEST(SimBoard, PacedRunLogAgreesWithTheStatistics) {
  const std::string log = tempPath("paced.log");
  auto b = std::make_unique<boards::System>();
  boards::BoardConfig c = baseConfig(log);
  fw::ErrorText what;
  ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what.text;
  constexpr uint64_t kFrames = 2000;
  EXPECT_EQ(b->run(kFrames), fw::Status::Ok);
  const auto& e = b->executive();
  const auto& k = e.counters();
  printStats(*b, "paced 2000 frames");
  ASSERT_EQ(k.frames, kFrames);
  EXPECT_GT(b->handFrames(), 500u);  // the hand script ran through (about 72% of the loop)

  const fw::log::LogScan s = fw::log::scanLog(readAll(log));
  ASSERT_TRUE(s.header_ok);
  EXPECT_EQ(s.bad_records, 0u);
  EXPECT_EQ(s.trailing_bytes, 0u);
  ASSERT_EQ(s.header.stage_count, e.stageCount());
  // Every record the executive made is in the file, except those the ring dropped (which it counted).
  EXPECT_EQ(s.records.size() + k.records_dropped, k.records);
  EXPECT_EQ(b->log()->counters().written, s.records.size());
  if (k.records_dropped == 0) {
    uint64_t missed = 0, no_frame = 0, skipped = 0;
    std::vector<uint64_t> over_strict(e.stageCount(), 0), over_loose(e.stageCount(), 0);
    for (const auto& r : s.records) {
      missed += (r.flags & fw::log::MissRecord::kMissed) ? 1 : 0;
      no_frame += (r.flags & fw::log::MissRecord::kNoFrame) ? 1 : 0;
      skipped += r.skipped_periods;
      for (uint32_t i = 0; i < e.stageCount(); ++i) {
        // Records hold whole microseconds: a stage 0.4 us over its budget reads as exactly the budget.
        over_strict[i] += r.stage_us[i] > s.header.budget_us[i];
        over_loose[i] += r.stage_us[i] >= s.header.budget_us[i];
      }
    }
    EXPECT_EQ(missed, k.misses);
    EXPECT_EQ(skipped, k.skipped_periods);
    EXPECT_LE(no_frame, k.no_frame);  // frames without a sensor frame are recorded only when late
    for (uint32_t i = 0; i < e.stageCount(); ++i) {
      EXPECT_LE(over_strict[i], e.stageStats(uint8_t(i)).overruns) << e.stageName(uint8_t(i));
      EXPECT_GE(over_loose[i], e.stageStats(uint8_t(i)).overruns) << e.stageName(uint8_t(i));
    }
  }
  // Frames are released on the 45 ms grid: record release times are whole periods apart.
  for (size_t i = 1; i < s.records.size(); ++i)
    EXPECT_EQ((s.records[i].t_release_ns - s.records[0].t_release_ns) % 45'000'000, 0) << "record " << i;
}

// A stall of 400 ms in the cluster stage at frames 120 and 121: exactly those frames have a cluster time
// over 400 ms, they missed their deadlines and blame cluster (400 ms is far above any stage's natural time,
// even under emulation, so the blame is the stall's).
TEST(SimBoard, InjectedStallProducesExactlyItsRecords) {
  const std::string log = tempPath("stall.log");
  auto b = std::make_unique<boards::System>();
  boards::BoardConfig c = baseConfig(log);
  c.paced = false;
  fw::ErrorText what;
  ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what.text;
  ASSERT_EQ(b->injectStall("cluster", 120, 400'000'000, 2), fw::Status::Ok);
  EXPECT_EQ(b->injectStall("no_such_stage", 1, 1, 1), fw::Status::InvalidArg);
  EXPECT_EQ(b->run(160), fw::Status::Ok);
  printStats(*b, "unpaced 160 frames with a cluster stall");
  const fw::log::LogScan s = fw::log::scanLog(readAll(log));
  ASSERT_TRUE(s.header_ok);
  const uint8_t cluster = b->slots().cluster;
  std::vector<uint64_t> stalled;
  for (const auto& r : s.records) {
    if (r.stage_us[cluster] >= 400'000) {
      stalled.push_back(r.frame);
      EXPECT_EQ(r.blamed, cluster);
      EXPECT_TRUE(r.flags & fw::log::MissRecord::kMissed);
    }
  }
  EXPECT_EQ(stalled, (std::vector<uint64_t>{120, 121}));
  EXPECT_GE(b->executive().counters().misses, 2u);
  EXPECT_GE(b->executive().stageStats(cluster).overruns, 2u);
}

uint64_t unpacedHash(uint64_t frames, uint64_t* hand_frames) {
  auto b = std::make_unique<boards::System>();
  boards::BoardConfig c = baseConfig("");
  c.paced = false;
  fw::ErrorText what;
  if (b->init(c, &what) != fw::Status::Ok) return 0;
  EXPECT_EQ(b->run(frames), fw::Status::Ok);
  *hand_frames = b->handFrames();
  return b->resultHash();
}

TEST(SimBoard, UnpacedRunsAreDeterministic) {
  uint64_t h1 = 0, h2 = 0;
  const uint64_t a = unpacedHash(200, &h1), bb = unpacedHash(200, &h2);
  EXPECT_EQ(a, bb);
  EXPECT_EQ(h1, h2);
  EXPECT_GT(h1, 50u);
}

TEST(SimBoard, APacedRunMatchesTheUnpacedRun) {
  uint64_t h1 = 0;
  const uint64_t a = unpacedHash(200, &h1);
  // Paced, the same frames reach the pipeline when no frame came late or went missing.
  auto p = std::make_unique<boards::System>();
  boards::BoardConfig c = baseConfig("");
  fw::ErrorText what;
  ASSERT_EQ(p->init(c, &what), fw::Status::Ok);
  EXPECT_EQ(p->run(200), fw::Status::Ok);
  printStats(*p, "paced 200 frames");
  const auto& k = p->executive().counters();
  if (k.misses || k.no_frame) {
    GTEST_SKIP() << "the paced run lost frames on this machine (" << k.misses << " misses, " << k.no_frame
                 << " frames without a new sensor frame), so its frames differ from the unpaced run's; "
                    "SimBoard.UnpacedRunsAreDeterministic checks the unpaced runs";
  }
  EXPECT_EQ(p->resultHash(), a);
  EXPECT_EQ(p->handFrames(), h1);
}

int64_t monoNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

// The board under a service manager: a datagram socket the test binds stands in for systemd's notify
// socket. A single 300 ms frame leaves the WATCHDOG=1 kicks going; a hung sensor thread stops them within
// its fatal threshold plus a frame, and they do not resume.
TEST(SimBoard, KicksStopWhenAThreadHangsAndContinueThroughASlowFrame) {
  const std::string sock = tempPath("notify.sock");
  const int fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  ASSERT_GE(fd, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", sock.c_str());
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  setenv("NOTIFY_SOCKET", sock.c_str(), 1);
  setenv("WATCHDOG_USEC", "6000000", 1);  // kicks every 3 s; above the logger's 5 s fatal threshold + a frame
  struct Msg {
    int64_t t;
    std::string text;
  };
  std::vector<Msg> msgs;
  std::atomic<bool> listening{true};
  std::thread listener([&] {
    char buf[512];
    while (listening.load()) {
      const ssize_t n = recv(fd, buf, sizeof buf - 1, 0);
      if (n > 0) msgs.push_back({monoNs(), std::string(buf, size_t(n))});
      else usleep(2000);
    }
  });
  auto b = std::make_unique<boards::System>();
  const std::string log = tempPath("kicks.log");
  boards::BoardConfig c = baseConfig(log);
  c.hang_count = 1;
  std::snprintf(c.hangs[0].thread, sizeof c.hangs[0].thread, "tof_io");
  c.hangs[0].frame = 100;
  fw::ErrorText what;
  ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what.text;
  ASSERT_EQ(b->injectStall("knn", 30, 300'000'000, 1), fw::Status::Ok);
  const int64_t t0 = monoNs();
  EXPECT_EQ(b->run(240), fw::Status::Ok);  // 10.8 s
  usleep(50'000);
  listening = false;
  listener.join();
  {
    char buf[512];
    ssize_t n;
    while ((n = recv(fd, buf, sizeof buf - 1, 0)) > 0) msgs.push_back({monoNs(), std::string(buf, size_t(n))});
  }
  close(fd);
  unsetenv("NOTIFY_SOCKET");
  unsetenv("WATCHDOG_USEC");

  const auto& hc = b->supervisor().counters();
  std::printf(
      "[ figures  ] %zu notify messages; WATCHDOG=1 sent %llu, kicks withheld in %llu checks, warnings %llu, fatals %llu\n",
      msgs.size(), (unsigned long long)hc.systemd_kicks, (unsigned long long)hc.kicks_withheld,
      (unsigned long long)hc.warnings, (unsigned long long)hc.fatals);
  // When the slow frame ended (its record in the deadline log) and when the hang began (the board says).
  int64_t slow_end = -1;
  for (const auto& r : fw::log::scanLog(readAll(log)).records)
    if (r.frame == 30) slow_end = r.t_end_ns;
  ASSERT_GT(slow_end, 0) << "the slow frame is in the log";
  const int64_t hang_at = b->hangInjectedAtNs();
  ASSERT_GT(hang_at, slow_end);
  bool ready = false;
  std::vector<int64_t> kicks;
  for (const auto& m : msgs) {
    ready |= m.text.find("READY=1") != std::string::npos;
    if (m.text.find("WATCHDOG=1") != std::string::npos) kicks.push_back(m.t);
  }
  EXPECT_TRUE(ready) << "READY=1 once every thread had beaten";
  ASSERT_GE(kicks.size(), 2u);
  // The slow frame did not stop the kicks: one came after it and before the hang.
  bool kick_between = false;
  for (int64_t k : kicks) kick_between |= k > slow_end && k < hang_at;
  EXPECT_TRUE(kick_between);
  // After the hang, no kick once tof_io's 2 s fatal threshold has passed (checks run once per frame, so
  // allow the longest frame of the run, and the listener's polling).
  const int64_t limit = hang_at + rt::health::kTofIoThread.fatal_ns + b->executive().frameTime().maxNs() + 50'000'000;
  EXPECT_LT(kicks.back(), limit) << "last kick " << (kicks.back() - hang_at) / 1e6 << " ms after the hang";
  (void)t0;
  EXPECT_EQ(b->lastHealth().state, rt::health::State::Fault);
  EXPECT_GE(hc.kicks_withheld, 40u);
  EXPECT_EQ(hc.fatals, 1u);
  bool stopping = false;
  for (const auto& m : msgs) stopping |= m.text.find("STOPPING=1") != std::string::npos;
  EXPECT_TRUE(stopping);
}

TEST(SimBoard, AWatchdogPeriodShorterThanTheFatalThresholdsIsRefused) {
  const std::string sock = tempPath("notify2.sock");
  setenv("NOTIFY_SOCKET", sock.c_str(), 1);
  setenv("WATCHDOG_USEC", "1000000", 1);  // 1 s: a hung sensor thread (2 s) would not be caught in time
  auto b = std::make_unique<boards::System>();
  fw::ErrorText what;
  EXPECT_EQ(b->init(baseConfig(""), &what), fw::Status::InvalidArg);
  EXPECT_NE(std::string(what.text).find("watchdog period"), std::string::npos) << what.text;
  unsetenv("NOTIFY_SOCKET");
  unsetenv("WATCHDOG_USEC");
}

// The kiosk started with a configuration file that does not load (a fuzzing reproducer): it runs on the
// last good copy, as `backreach run` does, sends READY=1 and a STATUS= that carries the notice, and keeps
// kicking the service manager's watchdog.
TEST(SimBoard, StartedWithABadConfigurationItRunsOnTheLastGoodOneAndKeepsKicking) {
  const std::string cfg = tempPath("backreach.toml");
  const std::string state = cfg.substr(0, cfg.rfind('/'));
  {
    FILE* f = std::fopen(cfg.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    std::fputs("[board]\nframes = 77\n[log]\ndeadline_log = \"\"\n", f);
    std::fclose(f);
  }
  fw::ErrorText why;
  ASSERT_EQ(fw::config::saveLastGood(cfg.c_str(), state.c_str(), &why), fw::Status::Ok) << why.text;
  {
    FILE* f = std::fopen(cfg.c_str(), "wb");  // the file then becomes one of the reproducers
    ASSERT_NE(f, nullptr);
    std::fputs("a=1978-05-27 2\n", f);
    std::fclose(f);
  }
  auto st = std::make_unique<fw::config::StartupConfig>();
  ASSERT_EQ(fw::config::loadForStartup(cfg.c_str(), state.c_str(), "/nonexistent.toml", *st), fw::Status::Ok);
  ASSERT_EQ(st->source, fw::config::ConfigSource::LastGood);
  ASSERT_EQ(st->config.frames, 77u);
  ASSERT_NE(st->notice[0], 0);

  const std::string sock = tempPath("notify-lastgood.sock");
  const int fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  ASSERT_GE(fd, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", sock.c_str());
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  setenv("NOTIFY_SOCKET", sock.c_str(), 1);
  setenv("WATCHDOG_USEC", "3000000", 1);  // kicks every 1.5 s; above tof_io's 2 s fatal threshold + a frame
  boards::BoardConfig c = boards::boardConfigOf(st->config);  // st outlives the board: c points into it
  c.journal = false;
  c.status_notice = c.render.notice = st->notice;
  c.display = boards::DisplayOutput::None;  // the supervision is what is under test (and qemu renders slowly)
  auto b = std::make_unique<boards::System>();
  fw::ErrorText what;
  ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what.text;
  std::vector<std::string> msgs;
  std::atomic<bool> listening{true};
  std::thread listener([&] {
    char buf[512];
    while (listening.load()) {
      const ssize_t n = recv(fd, buf, sizeof buf - 1, 0);
      if (n > 0) msgs.emplace_back(buf, size_t(n));
      else usleep(2000);
    }
  });
  EXPECT_EQ(b->run(st->config.frames), fw::Status::Ok);  // 77 paced frames: 3.5 s
  usleep(50'000);
  listening = false;
  listener.join();
  close(fd);
  unsetenv("NOTIFY_SOCKET");
  unsetenv("WATCHDOG_USEC");
  bool ready = false, status_with_notice = false;
  uint32_t kicks = 0;
  for (const std::string& m : msgs) {
    ready |= m.find("READY=1") != std::string::npos;
    kicks += m.find("WATCHDOG=1") != std::string::npos;
    status_with_notice |= m.find("STATUS=") != std::string::npos && m.find(st->notice) != std::string::npos;
  }
  EXPECT_TRUE(ready);
  EXPECT_TRUE(status_with_notice) << (msgs.empty() ? std::string("no message") : msgs.front());
  EXPECT_GE(kicks, 2u);
  EXPECT_NE(b->lastHealth().state, rt::health::State::Fault);  // (a slow frame under qemu may leave it degraded)
  EXPECT_EQ(b->executive().counters().frames, 77u);
}

// health.executive_fatal_ms: one frame stalled 1.2 s is a hang for the default 1 s threshold (the fault latches)
// and not for 3 s (an emulated CPU's slow frames). The stall dominates any frame time, host or qemu.
TEST(SimBoard, TheExecutiveFatalThresholdIsConfigurable) {
  for (const uint32_t fatal_ms : {1000u, 3000u}) {
    boards::BoardConfig c = baseConfig("");
    c.paced = false;
    c.display = boards::DisplayOutput::None;
    c.executive_fatal_ms = fatal_ms;
    auto b = std::make_unique<boards::System>();
    fw::ErrorText what;
    ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what.text;
    ASSERT_EQ(b->injectStall("knn", 20, 1'200'000'000, 1), fw::Status::Ok);
    EXPECT_EQ(b->run(40), fw::Status::Ok);
    const auto& h = b->supervisor();
    const auto exec = h.findThread(rt::health::kExecutiveThread.name);
    ASSERT_TRUE(exec.ok());
    EXPECT_EQ(h.thread(exec.value()).fatal_ns, int64_t{fatal_ms} * rt::health::kMs);
    std::printf("[ figures  ] executive_fatal_ms %u: fatals %llu, state %s\n", fatal_ms,
                (unsigned long long)h.counters().fatals, rt::health::stateName(b->lastHealth().state));
    if (fatal_ms == 1000u) {
      EXPECT_EQ(b->lastHealth().state, rt::health::State::Fault);
      EXPECT_GE(h.counters().fatals, 1u);
    } else {
      EXPECT_NE(b->lastHealth().state, rt::health::State::Fault);
      EXPECT_EQ(h.counters().fatals, 0u);
    }
  }
}

// The pool workers are beaten for by the executive's frame, so a slow frame that the executive's allowance
// accepts must not grade them as hung: a 1.2 s frame with executive_fatal_ms 3000 leaves two workers
// healthy (they once kept their own 1 s threshold, and the fault latched). A worker whose beats really stop
// still faults, within the raised threshold. The stalls dominate any frame time, host or qemu.
TEST(SimBoard, PoolWorkersFollowTheExecutivesFatalThreshold) {
  for (const bool hang : {false, true}) {
    boards::BoardConfig c = baseConfig("");
    c.paced = false;
    c.display = boards::DisplayOutput::None;
    c.workers = 3;
    c.executive_fatal_ms = 3000;
    if (hang) {
      c.hang_count = 1;
      std::snprintf(c.hangs[0].thread, sizeof c.hangs[0].thread, "worker2");
      c.hangs[0].frame = 10;
    }
    auto b = std::make_unique<boards::System>();
    fw::ErrorText what;
    ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what.text;
    ASSERT_EQ(b->injectStall("knn", 20, 1'200'000'000, 1), fw::Status::Ok);
    // Three frames of 1.2 s: each within the executive's 3 s, together past 3 s since worker2's last beat.
    if (hang) {
      ASSERT_EQ(b->injectStall("physics", 25, 1'200'000'000, 3), fw::Status::Ok);
    }
    EXPECT_EQ(b->run(40), fw::Status::Ok);
    const auto& h = b->supervisor();
    const auto w1 = h.findThread("worker1"), w2 = h.findThread("worker2");
    ASSERT_TRUE(w1.ok());
    ASSERT_TRUE(w2.ok());
    EXPECT_EQ(h.thread(w1.value()).fatal_ns, 3000 * rt::health::kMs);
    std::printf("[ figures  ] %s: fatals %llu, state %s, worker2 %s\n", hang ? "worker2 hung" : "slow frame",
                (unsigned long long)h.counters().fatals, rt::health::stateName(b->lastHealth().state),
                rt::health::levelName(h.thread(w2.value()).level));
    if (hang) {
      EXPECT_EQ(b->lastHealth().state, rt::health::State::Fault);
      EXPECT_EQ(h.thread(w2.value()).level, rt::health::Level::Fatal);
      EXPECT_EQ(h.thread(w1.value()).fatals, 0u) << "worker1 kept beating";
    } else {
      EXPECT_NE(b->lastHealth().state, rt::health::State::Fault);
      EXPECT_EQ(h.counters().fatals, 0u);
    }
  }
}

// health.min_fatal_ms: an emulated CPU starves every thread, not only the executive. Unpaced, the frame
// source beats for the sensor I/O thread, so a 2.5 s frame silences tof_io past its own 2 s threshold: with
// only the executive's allowance raised the fault latches; with min_fatal_ms 5000 it does not (the margin
// covers a frame's own time under qemu). The stall dominates any frame time, host or qemu.
struct MinFatalRun {
  rt::health::State state;
  rt::health::ThreadHealth io, exec;
  uint64_t fatals;
};
MinFatalRun minFatalRun(uint32_t exec_ms, uint32_t min_ms, bool hang) {
  boards::BoardConfig c = baseConfig("");
  c.paced = false;
  c.display = boards::DisplayOutput::None;
  c.executive_fatal_ms = exec_ms;
  c.min_fatal_ms = min_ms;
  if (hang) {
    c.hang_count = 1;
    std::snprintf(c.hangs[0].thread, sizeof c.hangs[0].thread, "tof_io");
    c.hangs[0].frame = 22;
  }
  auto b = std::make_unique<boards::System>();
  fw::ErrorText what;
  MinFatalRun r{};
  EXPECT_EQ(b->init(c, &what), fw::Status::Ok) << what.text;
  if (hang) {
    // Three frames of 2 s: each within every threshold, together past 5 s since tof_io's last beat.
    EXPECT_EQ(b->injectStall("physics", 25, 2'000'000'000, 3), fw::Status::Ok);
  } else {
    EXPECT_EQ(b->injectStall("knn", 20, 2'500'000'000, 1), fw::Status::Ok);
  }
  EXPECT_EQ(b->run(hang ? 30 : 25), fw::Status::Ok);
  const auto& h = b->supervisor();
  const auto io = h.findThread(rt::health::kTofIoThread.name), ex = h.findThread(rt::health::kExecutiveThread.name);
  EXPECT_TRUE(io.ok() && ex.ok());
  r.state = b->lastHealth().state;
  r.io = h.thread(io.value());
  r.exec = h.thread(ex.value());
  r.fatals = h.counters().fatals;
  std::printf(
      "[ figures  ] executive_fatal_ms %u, min_fatal_ms %u%s: tof_io fatal at %lld ms (%u fatals), executive "
      "at %lld ms, state %s\n",
      exec_ms, min_ms, hang ? ", tof_io hung" : "", (long long)(r.io.fatal_ns / rt::health::kMs), r.io.fatals,
      (long long)(r.exec.fatal_ns / rt::health::kMs), rt::health::stateName(r.state));
  return r;
}

TEST(SimBoard, TheMinimumFatalThresholdCoversEveryThread) {
  const MinFatalRun only_exec = minFatalRun(5000, 0, false);
  EXPECT_EQ(only_exec.io.fatal_ns, rt::health::kTofIoThread.fatal_ns);
  EXPECT_EQ(only_exec.state, rt::health::State::Fault);
  EXPECT_GE(only_exec.io.fatals, 1u) << "the sensor I/O thread kept its 2 s";
  EXPECT_EQ(only_exec.exec.fatals, 0u);

  const MinFatalRun all = minFatalRun(1000, 5000, false);
  EXPECT_EQ(all.io.fatal_ns, 5000 * rt::health::kMs);
  EXPECT_EQ(all.exec.fatal_ns, 5000 * rt::health::kMs) << "the executive's 1 s raised too";
  EXPECT_NE(all.state, rt::health::State::Fault);
  EXPECT_EQ(all.fatals, 0u);
}

// ... and a thread that really hangs still stops the kicks once the raised threshold has passed.
TEST(SimBoard, AHungThreadFaultsPastTheMinimumFatalThreshold) {
  const MinFatalRun hung = minFatalRun(1000, 5000, true);
  EXPECT_EQ(hung.state, rt::health::State::Fault);
  EXPECT_EQ(hung.io.level, rt::health::Level::Fatal);
  EXPECT_EQ(hung.exec.fatals, 0u) << "each frame within the executive's threshold";
}

// ---- A slower board: the adaptive point budget -----------------------------------------------------------

//! Per sensor frame of a run: whether a hand was tracked, and its box centre (display coordinates).
struct Tracked {
  std::vector<int8_t> hand;
  std::vector<hal::Vec3> centre;
  std::vector<uint32_t> budget;
  uint32_t first_hand = UINT32_MAX;
};
void recordResult(void* ctx, uint64_t, const rt::FrameResult& r) {
  auto* t = static_cast<Tracked*>(ctx);
  if (r.seq >= t->hand.size()) return;  // reserved beforehand: no allocation on the executive's thread
  t->hand[r.seq] = r.hand;
  t->centre[r.seq] = r.box_display.centre;
  t->budget[r.seq] = r.counts.point_budget;
  if (r.hand && r.seq < t->first_hand) t->first_hand = r.seq;
}

struct SlowRun {
  Tracked t;
  uint64_t misses = 0, late_misses = 0, other_misses = 0, detect_overruns = 0, frames = 0;
  uint32_t lowest = 0;
};

SlowRun slowRun(uint32_t frames, bool paced, float slowdown, bool adaptive) {
  SlowRun out;
  out.t.hand.assign(frames + 64, -1);
  out.t.centre.assign(frames + 64, {});
  out.t.budget.assign(frames + 64, 0);
  const std::string log = paced ? tempPath("slow.log") : std::string();  // outlives the board (log_path)
  auto b = std::make_unique<boards::System>();
  boards::BoardConfig c = baseConfig(log);
  c.paced = paced;
  c.detect_slowdown = slowdown;
  c.point_budget.adaptive = adaptive;
  c.on_result = &recordResult;
  c.on_result_ctx = &out.t;
  fw::ErrorText what;
  EXPECT_EQ(b->init(c, &what), fw::Status::Ok) << what.text;
  EXPECT_EQ(b->run(frames), fw::Status::Ok);
  printStats(*b, slowdown <= 1 ? "fast, unpaced" : adaptive ? "slow x4, adaptive budget" : "slow x4, fixed budget");
  const auto& e = b->executive();
  out.misses = e.counters().misses;
  out.frames = e.counters().frames;
  out.lowest = b->app().pointBudget().lowest();
  b.reset();  // the logger thread has written every record once the board is gone
  if (paced) {
    // Misses after the first second with a hand (the controller's time to react), from the log.
    const fw::log::LogScan s = fw::log::scanLog(readAll(log));
    EXPECT_TRUE(s.header_ok) << log;
    const uint64_t settle = uint64_t(out.t.first_hand == UINT32_MAX ? 0 : out.t.first_hand) + 22;
    // A miss counts against the detection when its detection stages alone took longer than their budget
    // (a loaded machine's scheduling stall of 50 ms, with every stage short, is not the board's speed;
    // those are reported as other_misses).
    const int64_t detect_budget_us = cfg::kBudgetDetectionUs + cfg::kBudgetDetectOtherUs;
    for (const auto& r : s.records) {
      int64_t detect_us = 0;
      for (uint32_t i = 0; i < r.stage_count; ++i) {
        const std::string n = s.header.names[i].data();
        if (n == "detect" || n == "knn" || n == "outliers" || n == "cluster" || n == "pixels" || n == "hand_box")
          detect_us += r.stage_us[i];
      }
      if ((r.flags & fw::log::MissRecord::kMissed) && r.frame >= settle) {
        if (detect_us > detect_budget_us) ++out.late_misses;
        else ++out.other_misses;
      }
      if (r.blamed != fw::log::kNoStage && r.frame >= settle) {
        const std::string n = s.header.names[r.blamed].data();
        out.detect_overruns +=
            n == "detect" || n == "knn" || n == "outliers" || n == "cluster" || n == "pixels" || n == "hand_box";
      }
    }
    std::printf(
        "[ figures  ] first hand at sensor frame %u; after its first second: misses with the detection over "
        "its budget %llu, other misses (scheduling) %llu, frames blaming a detection stage %llu; lowest "
        "budget %u\n",
        out.t.first_hand, (unsigned long long)out.late_misses, (unsigned long long)out.other_misses,
        (unsigned long long)out.detect_overruns, out.lowest);
  }
  return out;
}

// Under the sanitizers every frame is several times slower too, so the "fast" run is not fast.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define BACKREACH_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(undefined_behavior_sanitizer)
#define BACKREACH_SANITIZED 1
#endif
#endif
bool emulatedOrArm() {
#if defined(__aarch64__) || defined(BACKREACH_EMULATED) || defined(BACKREACH_SANITIZED)
  return true;
#else
  return false;
#endif
}

// A board four times slower (slow:detect:x4: the detection spins for three times its measured time) on a
// paced run with the hand. The fixed budget overruns the detection's budget on the hand frames; the
// adaptive one brings it under within the first second with a hand and then holds: no deadline miss, the
// hand tracked on every frame the fast run tracked it, the box within 1 cm of the fast run's. It measures
// wall-clock time, so it runs on x86-64 hosts only: under qemu (or on a slower arm64 board) the emulated
// board is already far slower than the x4 it models, and the comparison would say nothing.
TEST(SimBoard, ASlowBoardHoldsItsDeadlineWithTheAdaptiveBudget) {
  if (emulatedOrArm())
    GTEST_SKIP() << "skipped: wall-clock timing of a paced run (plain host builds only; under emulation or the "
                    "sanitizers every frame is slower than the x4 board it models). PointBudget's own tests use "
                    "injected measurements.";
  constexpr uint32_t kFrames = 240;  // 10.8 s paced: 50 frames of background, then the hand at about 100
  const SlowRun fast = slowRun(kFrames, false, 1.0f, true);
  ASSERT_NE(fast.t.first_hand, UINT32_MAX) << "the fast run must see the hand";
  ASSERT_GT(fast.lowest, 9'999u) << "a fast board stays at the ceiling";
  const SlowRun slow = slowRun(kFrames, true, 4.0f, true);
  ASSERT_NE(slow.t.first_hand, UINT32_MAX);
  EXPECT_LT(slow.lowest, 10'000u) << "the budget must come down on a board four times slower";
  EXPECT_EQ(slow.late_misses, 0u) << "deadline misses with the detection over its budget after the first second";
  const uint32_t settle = slow.t.first_hand + 22;
  uint32_t untracked = 0, far = 0, compared = 0;
  float worst = 0;
  for (uint32_t s = settle; s < kFrames; ++s) {
    if (fast.t.hand[s] != 1 || slow.t.hand[s] < 0) continue;
    ++compared;
    if (slow.t.hand[s] != 1) {
      ++untracked;
      continue;
    }
    const float d = hal::norm(slow.t.centre[s] - fast.t.centre[s]);
    worst = std::max(worst, d);
    far += d > 0.01f;
  }
  std::printf(
      "[ figures  ] %u frames compared after the first second: %u untracked, %u with the box over 1 cm "
      "from the fast run's (worst %.1f mm)\n",
      compared, untracked, far, worst * 1e3);
  EXPECT_GT(compared, 100u);
  EXPECT_EQ(untracked, 0u);
  EXPECT_EQ(far, 0u);
}

// The same board with the budget fixed at 10,000 points: the detection overruns its budget on the hand
// frames (a detection stage is blamed). Whether the frame also misses its 45 ms deadline depends on the
// machine: on the 2-core x86-64 build machine four times its detection still ends within the period, so
// misses are reported, not asserted.
TEST(SimBoard, ASlowBoardOverrunsWithTheFixedBudget) {
  if (emulatedOrArm()) GTEST_SKIP() << "skipped: wall-clock timing of a paced run (plain host builds only; see above)";
  const SlowRun slow = slowRun(200, true, 4.0f, false);
  EXPECT_EQ(slow.lowest, 10'000u);
  EXPECT_GT(slow.detect_overruns, 40u) << "frames after the first second whose detection overran its budget";
  EXPECT_EQ(slow.lowest, 10'000u) << "fixed";
  std::printf("[ figures  ] fixed budget on the x4 board: %llu misses in %llu frames\n",
              (unsigned long long)slow.misses, (unsigned long long)slow.frames);
}

}  // namespace

namespace {

// The detection's pool workers are supervised like the other threads: registered as worker1, worker2, beaten
// for by the executive while they are idle after the detection, and graded Fatal when their beats stop.
TEST(SimBoard, PoolWorkersAreSupervisedThreads) {
  auto b = std::make_unique<boards::System>();
  boards::BoardConfig c = baseConfig("");
  c.workers = 3;
  c.hang_count = 1;
  std::snprintf(c.hangs[0].thread, sizeof c.hangs[0].thread, "worker2");
  c.hangs[0].frame = 20;
  fw::ErrorText what;
  ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what.text;
  EXPECT_EQ(b->run(80), fw::Status::Ok);  // 3.6 s paced: the hang's 1 s fatal threshold passes
  const auto& s = b->supervisor();
  const auto w1 = s.findThread("worker1"), w2 = s.findThread("worker2");
  ASSERT_TRUE(w1.ok());
  ASSERT_TRUE(w2.ok());
  EXPECT_FALSE(s.findThread("worker3").ok()) << "three workers: the executive and two threads";
  EXPECT_GT(s.thread(w1.value()).beats, 40u) << "beaten for every frame it was idle";
  EXPECT_NE(s.thread(w1.value()).level, rt::health::Level::Fatal);
  EXPECT_EQ(s.thread(w2.value()).level, rt::health::Level::Fatal) << "its beats stopped at frame 20";
  EXPECT_EQ(b->lastHealth().state, rt::health::State::Fault);
}

}  // namespace
