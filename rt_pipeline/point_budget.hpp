// The adaptive point budget: how many points the adaptive down-sampling may hand to the neighbour search,
// following the measured detection time so that a slower board (or a hotter, throttled one) holds its
// deadline by looking at fewer points instead of overrunning.
//
// A bounded controller with hysteresis, fed once per detected frame with the detection's time and the
// points it ran on (update()). It keeps the frames since its last change (at most kWindow):
// - lower: once kLowerAfter frames are in and their p99 exceeds `high` x the stage budget (two frames at
//   least: one late frame is not a slower board), the budget
//   becomes what the measured cost per point (its p99) affords at `target` x the stage budget (at least
//   one step of 10% down, at most a halving per change);
// - raise: once kRaiseAfter frames are in, their p99 is under `low` x the stage budget, and the cost per
//   point predicts a larger budget still fits `target`, it rises by at most 25% per change;
// always within [min_points, max_points]. After a change the window starts afresh, so one change is judged
// by frames taken under it only. The down-sampling's strides make the cloud jump (a stride of 2 keeps a
// quarter): the prediction from the cost per point keeps such a jump from oscillating.
//
// On a fast board the p99 never nears `high` x the budget, so the budget stays at max_points and the
// results do not change. Pure arithmetic on a fixed window: no clock (the caller measures), no allocation.
#pragma once

#include <array>
#include <cstdint>

namespace rt {

struct PointBudgetParams {
  bool adaptive = false;         //!< false (the default, as pipeline.adaptive_budget): stays at max_points
  uint32_t min_points = 2'000;   //!< floor
  uint32_t max_points = 10'000;  //!< ceiling (PipelineParams::point_budget)
  int64_t stage_budget_ns = 0;   //!< the detection's budget
  float high = 0.85f;            //!< lower when the recent p99 exceeds this share of the budget
  float target = 0.7f;           //!< what a change aims the p99 at
  float low = 0.55f;             //!< raise only when the recent p99 is under this share
};

class PointBudget {
 public:
  static constexpr uint32_t kWindow = 64;      //!< frames kept since the last change
  static constexpr uint32_t kLowerAfter = 3;   //!< frames under a budget before it may be lowered
  static constexpr uint32_t kRaiseAfter = 45;  //!< and before it may be raised (about 2 s)

  //! False (and nothing changes) unless 1 <= min_points <= max_points, stage_budget_ns > 0 and
  //! 0 < low < target < high <= 1.
  bool configure(const PointBudgetParams& p);
  //! The budget for the next frame.
  uint32_t budget() const { return budget_; }
  //! One detected frame: its detection time and the points it ran on (0: none, no cost sample).
  //! Returns the budget for the next frame.
  uint32_t update(int64_t detect_ns, uint32_t points);
  //! The p99 of the detection times since the last change (0 when none).
  int64_t recentP99Ns() const;
  uint64_t lowered() const { return lowered_; }
  uint64_t raised() const { return raised_; }
  uint32_t lowest() const { return lowest_; }
  const PointBudgetParams& params() const { return p_; }

 private:
  void change(uint32_t b);
  static float p99(const std::array<float, kWindow>& v, uint32_t count);

  PointBudgetParams p_{};
  uint32_t budget_ = 10'000;
  uint32_t lowest_ = 10'000;
  std::array<float, kWindow> ns_{};         // detection times (ns), ring
  std::array<float, kWindow> ns_per_pt_{};  // cost per point (ns), ring
  uint32_t count_ = 0, cost_count_ = 0;     // samples since the last change (the last kWindow are kept)
  uint32_t head_ = 0, cost_head_ = 0;
  uint64_t lowered_ = 0, raised_ = 0;
};

}  // namespace rt
