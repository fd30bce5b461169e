#include "rt_pipeline/point_budget.hpp"

#include <algorithm>
#include <cmath>

namespace rt {

bool PointBudget::configure(const PointBudgetParams& p) {
  if (p.min_points < 1 || p.min_points > p.max_points || p.stage_budget_ns <= 0) return false;
  if (!(p.low > 0 && p.low < p.target && p.target < p.high && p.high <= 1.0f)) return false;
  p_ = p;
  budget_ = lowest_ = p.max_points;
  lowered_ = raised_ = 0;
  change(budget_);
  return true;
}

void PointBudget::change(uint32_t b) {
  budget_ = b;
  lowest_ = std::min(lowest_, b);
  count_ = cost_count_ = head_ = cost_head_ = 0;
}

float PointBudget::p99(const std::array<float, kWindow>& v, uint32_t count) {
  // The sample of rank ceil(0.99 n) among the n kept (for n up to 100 that is the largest).
  const uint32_t n = std::min(count, kWindow);
  if (n == 0) return 0;
  std::array<float, kWindow> s;
  std::copy_n(v.begin(), n, s.begin());
  const uint32_t rank = uint32_t(std::ceil(0.99 * n)) - 1;
  std::nth_element(s.begin(), s.begin() + rank, s.begin() + n);
  return s[rank];
}

int64_t PointBudget::recentP99Ns() const { return int64_t(p99(ns_, count_)); }

uint32_t PointBudget::update(int64_t detect_ns, uint32_t points) {
  if (!p_.adaptive) return budget_;
  const float t = float(std::max<int64_t>(detect_ns, 0));
  ns_[head_] = t;
  head_ = (head_ + 1) % kWindow;
  ++count_;
  if (points > 0) {
    ns_per_pt_[cost_head_] = t / float(points);
    cost_head_ = (cost_head_ + 1) % kWindow;
    ++cost_count_;
  }
  const float budget_ns = float(p_.stage_budget_ns);
  const float recent = p99(ns_, count_);
  const float cost = p99(ns_per_pt_, cost_count_);
  // What the cost per point affords at the target (the fixed costs are in it too: conservative).
  const float afford = cost > 0 ? p_.target * budget_ns / cost : float(p_.max_points);
  // Two frames over `high` at least: one late frame (a page fault, a preemption) is not a slower board.
  uint32_t over = 0;
  for (uint32_t i = 0; i < std::min(count_, kWindow); ++i) over += ns_[i] > p_.high * budget_ns;
  if (count_ >= kLowerAfter && over >= 2 && recent > p_.high * budget_ns) {
    float b = std::min(afford, float(budget_) * 0.9f);  // at least a step down
    b = std::max(b, float(budget_) * 0.5f);             // at most a halving
    const uint32_t nb = std::clamp(uint32_t(b), p_.min_points, p_.max_points);
    if (nb < budget_) {
      ++lowered_;
      change(nb);
    }
  } else if (count_ >= kRaiseAfter && recent < p_.low * budget_ns && afford > float(budget_)) {
    const float b = std::min(afford, float(budget_) * 1.25f);
    const uint32_t nb = std::clamp(uint32_t(b), p_.min_points, p_.max_points);
    if (nb > budget_) {
      ++raised_;
      change(nb);
    }
  }
  return budget_;
}

}  // namespace rt
