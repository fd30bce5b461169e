// The adaptive point budget's controller (rt_pipeline/point_budget) on injected measurements: no clock,
// so the same on any machine and under emulation. The board is a model: the detection costs a fixed part
// plus a cost per point, and the cloud follows the adaptive down-sampling's strides (the hand's 8,220
// foreground points at stride s give 8,220 / s^2, as rt::PixelStage chooses s).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>

#include "firmware/config/capacities.hpp"
#include "rt_pipeline/point_budget.hpp"

namespace {

constexpr uint32_t kForeground = 8'220;
constexpr int64_t kStageBudgetNs = int64_t{cfg::kBudgetDetectionUs + cfg::kBudgetDetectOtherUs} * 1000;

//! The cloud the adaptive down-sampling hands over under `budget` (the stride rule of rt::PixelStage).
uint32_t cloudFor(uint32_t budget) {
  uint32_t s = 1;
  while (s < 8 && kForeground > budget * s * s) ++s;
  return std::min(kForeground / (s * s), budget);
}

struct Board {
  int64_t fixed_ns;
  double ns_per_point;
  int64_t time(uint32_t points) const { return fixed_ns + int64_t(ns_per_point * points); }
};
// This machine: about 7 ms for the 8k hand cloud. A board four times slower per core.
constexpr Board kFast{400'000, 800.0};
constexpr Board kSlow4{4 * 400'000, 4 * 800.0};

rt::PointBudgetParams params() {
  rt::PointBudgetParams p;
  p.adaptive = true;  // the controller under test (off by default)
  p.stage_budget_ns = kStageBudgetNs;
  return p;
}

struct Outcome {
  uint32_t over_high = 0;  //!< frames whose detection exceeded `high` x the budget
  uint32_t changes = 0;
  uint32_t last_budget = 0;
};

Outcome run(rt::PointBudget& c, const Board& b, uint32_t frames, uint32_t skip = 0) {
  Outcome r;
  for (uint32_t f = 0; f < frames; ++f) {
    const uint32_t before = c.budget();
    const uint32_t pts = cloudFor(c.budget());
    const int64_t t = b.time(pts);
    if (f >= skip && t > int64_t(c.params().high * float(kStageBudgetNs))) ++r.over_high;
    c.update(t, pts);
    r.changes += c.budget() != before;
  }
  r.last_budget = c.budget();
  return r;
}

TEST(PointBudget, RejectsBadLimits) {
  rt::PointBudget c;
  rt::PointBudgetParams p = params();
  p.min_points = 0;
  EXPECT_FALSE(c.configure(p));
  p = params();
  p.min_points = 20'000;
  EXPECT_FALSE(c.configure(p));
  p = params();
  p.stage_budget_ns = 0;
  EXPECT_FALSE(c.configure(p));
  p = params();
  p.low = 0.8f;  // above the target: no hysteresis band
  EXPECT_FALSE(c.configure(p));
  EXPECT_TRUE(c.configure(params()));
  EXPECT_EQ(c.budget(), 10'000u);
}

TEST(PointBudget, AFastBoardStaysAtTheCeiling) {
  rt::PointBudget c;
  ASSERT_TRUE(c.configure(params()));
  const Outcome r = run(c, kFast, 2'000);
  EXPECT_EQ(r.changes, 0u);
  EXPECT_EQ(r.last_budget, 10'000u);
  EXPECT_EQ(c.lowered(), 0u);
  EXPECT_EQ(c.raised(), 0u);
}

TEST(PointBudget, ASlowBoardIsBroughtUnderTheBudgetQuicklyAndStaysThere) {
  rt::PointBudget c;
  ASSERT_TRUE(c.configure(params()));
  // The fixed budget on this board: every frame over `high` (the model's 8k hand at 4x).
  ASSERT_GT(kSlow4.time(cloudFor(10'000)), int64_t(0.85 * kStageBudgetNs));
  const Outcome first = run(c, kSlow4, 22);  // the first second
  EXPECT_LE(first.over_high, 6u) << "frames over the budget before the controller caught up";
  EXPECT_LT(c.budget(), 10'000u);
  const Outcome rest = run(c, kSlow4, 2'000 - 22);
  EXPECT_EQ(rest.over_high, 0u) << "after the first second";
  EXPECT_LE(rest.changes, 1u) << "no oscillation across the stride steps";
  EXPECT_GE(c.budget(), params().min_points);
  EXPECT_LE(c.recentP99Ns(), int64_t(0.85 * kStageBudgetNs));
}

TEST(PointBudget, RaisesBackWhenTheBoardIsFastAgain) {
  rt::PointBudget c;
  ASSERT_TRUE(c.configure(params()));
  run(c, kSlow4, 200);
  ASSERT_LT(c.budget(), 10'000u);
  const uint32_t low = c.budget();
  const Outcome r = run(c, kFast, 600);
  EXPECT_EQ(r.last_budget, 10'000u) << "from " << low;
  EXPECT_GT(c.raised(), 0u);
  EXPECT_EQ(r.over_high, 0u);
}

TEST(PointBudget, OneLateFrameIsNotASlowerBoard) {
  rt::PointBudget c;
  ASSERT_TRUE(c.configure(params()));
  run(c, kFast, 50);
  c.update(kStageBudgetNs * 2, kForeground);  // one preempted frame
  run(c, kFast, 50);
  EXPECT_EQ(c.budget(), 10'000u);
  EXPECT_EQ(c.lowered(), 0u);
  // Two are.
  c.update(kStageBudgetNs * 2, kForeground);
  c.update(kStageBudgetNs * 2, kForeground);
  EXPECT_LT(c.budget(), 10'000u);
  EXPECT_GE(c.budget(), 5'000u) << "at most a halving per change";
}

TEST(PointBudget, NeverLeavesItsLimits) {
  rt::PointBudget c;
  rt::PointBudgetParams p = params();
  p.min_points = 3'000;
  p.max_points = 9'000;
  ASSERT_TRUE(c.configure(p));
  const Board hopeless{kStageBudgetNs * 2, 1e6};  // over the budget whatever the points
  run(c, hopeless, 500);
  EXPECT_EQ(c.budget(), 3'000u);
  EXPECT_EQ(c.lowest(), 3'000u);
  const Board idle{0, 1.0};
  run(c, idle, 2'000);
  EXPECT_EQ(c.budget(), 9'000u);
}

TEST(PointBudget, FixedWhenNotAdaptive) {
  rt::PointBudget c;
  rt::PointBudgetParams p = params();
  p.adaptive = false;
  ASSERT_TRUE(c.configure(p));
  const Outcome r = run(c, kSlow4, 500);
  EXPECT_EQ(r.changes, 0u);
  EXPECT_EQ(c.budget(), 10'000u);
  EXPECT_GT(r.over_high, 400u);
}

TEST(PointBudget, OffByDefaultAsTheConfiguration) {
  // One default for one setting: pipeline.adaptive_budget is off unless a configuration turns it on.
  rt::PointBudget c;
  rt::PointBudgetParams p;
  EXPECT_FALSE(p.adaptive);
  p.stage_budget_ns = kStageBudgetNs;
  ASSERT_TRUE(c.configure(p));
  const Outcome r = run(c, kSlow4, 200);
  EXPECT_EQ(r.changes, 0u);
  EXPECT_EQ(c.budget(), p.max_points);
}

}  // namespace
