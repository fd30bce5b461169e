// The executive on the simulated board: a long paced run whose deadline log agrees with the executive's
// statistics, an injected stall that produces exactly its records blamed on the right stage, and unpaced
// runs that are deterministic and match a paced run frame for frame. Misses are reported as figures; no
// test asserts on wall-clock time.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "firmware/board/sim_board.hpp"
#include "firmware/log/miss_log.hpp"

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

board::SimBoardConfig baseConfig(const std::string& log) {
  board::SimBoardConfig c;
  c.pipeline.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  c.log_path = log.empty() ? nullptr : log.c_str();
  c.journal = false;
  return c;
}

void printStats(const board::SimBoard& b, const char* what) {
  const auto& e = b.executive();
  const auto& k = e.counters();
  std::printf("[ figures  ] %s: %llu frames, %llu misses, %llu frames over a stage budget, %llu periods skipped, "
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
  auto b = std::make_unique<board::SimBoard>();
  board::SimBoardConfig c = baseConfig(log);
  const char* what = "";
  ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what;
  constexpr uint64_t kFrames = 2000;
  b->run(kFrames);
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

// A stall of 60 ms in the knn stage at frames 120 and 121: exactly those frames have knn over 60 ms, they
// missed their deadlines and blame knn; every other frame's knn time is its own.
TEST(SimBoard, InjectedStallProducesExactlyItsRecords) {
  const std::string log = tempPath("stall.log");
  auto b = std::make_unique<board::SimBoard>();
  board::SimBoardConfig c = baseConfig(log);
  c.paced = false;
  const char* what = "";
  ASSERT_EQ(b->init(c, &what), fw::Status::Ok) << what;
  ASSERT_EQ(b->injectStall("knn", 120, 60'000'000, 2), fw::Status::Ok);
  EXPECT_EQ(b->injectStall("no_such_stage", 1, 1, 1), fw::Status::InvalidArg);
  b->run(160);
  printStats(*b, "unpaced 160 frames with a knn stall");
  const fw::log::LogScan s = fw::log::scanLog(readAll(log));
  ASSERT_TRUE(s.header_ok);
  const uint8_t knn = b->slots().knn;
  std::vector<uint64_t> stalled;
  for (const auto& r : s.records) {
    if (r.stage_us[knn] >= 60'000) {
      stalled.push_back(r.frame);
      EXPECT_EQ(r.blamed, knn);
      EXPECT_TRUE(r.flags & fw::log::MissRecord::kMissed);
    }
  }
  EXPECT_EQ(stalled, (std::vector<uint64_t>{120, 121}));
  EXPECT_GE(b->executive().counters().misses, 2u);
  EXPECT_GE(b->executive().stageStats(knn).overruns, 2u);
}

uint64_t unpacedHash(uint64_t frames, uint64_t* hand_frames) {
  auto b = std::make_unique<board::SimBoard>();
  board::SimBoardConfig c = baseConfig("");
  c.paced = false;
  const char* what = "";
  if (b->init(c, &what) != fw::Status::Ok) return 0;
  b->run(frames);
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
  auto p = std::make_unique<board::SimBoard>();
  board::SimBoardConfig c = baseConfig("");
  const char* what = "";
  ASSERT_EQ(p->init(c, &what), fw::Status::Ok);
  p->run(200);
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

}  // namespace
