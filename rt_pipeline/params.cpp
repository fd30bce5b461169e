// rt_params: the parameter check and the enum names (params.hpp, types.hpp).
#include "rt_pipeline/params.hpp"

#include <cmath>

#include "firmware/config/capacities.hpp"
#include "rt_pipeline/worker_pool.hpp"

namespace rt {

const char* downsampleName(DownsampleMode m) {
  switch (m) {
    case DownsampleMode::None: return "none";
    case DownsampleMode::TwoByTwo: return "2x2";
    case DownsampleMode::Adaptive: return "adaptive";
  }
  return "?";
}
const char* clusterRuleName(ClusterRule r) {
  switch (r) {
    case ClusterRule::Largest: return "largest";
    case ClusterRule::Nearest: return "nearest";
    case ClusterRule::InVolume: return "volume";
  }
  return "?";
}
const char* noHandReasonName(NoHandReason r) {
  switch (r) {
    case NoHandReason::None: return "none";
    case NoHandReason::LearningBackground: return "learning_background";
    case NoHandReason::NoForeground: return "no_foreground";
    case NoHandReason::NoCluster: return "no_cluster";
    case NoHandReason::TooFewPoints: return "too_few_points";
  }
  return "?";
}
const char* rejectReasonName(RejectReason r) {
  switch (r) {
    case RejectReason::TooFewPoints: return "too_few_points";
    case RejectReason::TooSmall: return "smaller_than_a_hand";
    case RejectReason::OutsideVolume: return "outside_volume";
  }
  return "?";
}
const char* trackStateName(TrackState s) {
  switch (s) {
    case TrackState::NoHand: return "no_hand";
    case TrackState::Acquired: return "acquired";
    case TrackState::Tracking: return "tracking";
    case TrackState::Coasting: return "coasting";
    case TrackState::Lost: return "lost";
  }
  return "?";
}
const char* stageName(uint8_t s) {
  static constexpr const char* kNames[kStageCount] = {"pixels", "knn", "outliers", "cluster", "hand_box"};
  return s < kStageCount ? kNames[s] : "?";
}

fw::Status validate(const PipelineParams& p, fw::ErrorText* what) {
  auto bad = [&](const char* w) { return fw::fail(what, fw::Status::InvalidArg, "%s", w); };
  auto finite = [](float v) { return std::isfinite(v); };
  if (!finite(p.min_range_m) || !finite(p.max_range_m) || p.min_range_m < 0 || p.max_range_m <= p.min_range_m)
    return bad("range: need 0 <= min_range_m < max_range_m");
  if (p.background_frames < 1 || p.background_frames > 1000) return bad("background_frames: 1..1000");
  if (!finite(p.background_margin_m) || p.background_margin_m < 0 || p.background_margin_m > 1)
    return bad("background_margin_m: 0..1");
  if (p.point_budget < 100 || p.point_budget > cfg::kMaxPointBudget) return bad("point_budget: 100..40000");
  if (p.k < 1 || p.k > cfg::kMaxK) return bad("k: 1..64");
  if (p.k0 >= p.k) return bad("k0: 0..k-1");
  if (!finite(p.alpha) || p.alpha < -10 || p.alpha > 10) return bad("alpha: -10..10");
  if (!finite(p.cluster_tolerance_m) || p.cluster_tolerance_m <= 0 || p.cluster_tolerance_m > 1)
    return bad("cluster_tolerance_m: (0, 1]");
  if (p.min_cluster_points < 1) return bad("min_cluster_points: >= 1");
  if (p.min_hand_points < 3) return bad("min_hand_points: >= 3");
  if (!(p.min_hand_size_m >= 0.0f && p.min_hand_size_m <= 1.0f)) return bad("min_hand_size_m: 0..1");
  if (!finite(p.gate_m) || p.gate_m <= 0) return bad("gate_m: > 0");
  if (p.lost_after_frames < 1 || p.lost_after_frames > 1000) return bad("lost_after_frames: 1..1000");
  if (!finite(p.smooth_min_cutoff_hz) || p.smooth_min_cutoff_hz <= 0 || !finite(p.smooth_beta) || p.smooth_beta < 0 ||
      !finite(p.smooth_dcutoff_hz) || p.smooth_dcutoff_hz <= 0)
    return bad("smoothing: min_cutoff_hz > 0, beta >= 0, dcutoff_hz > 0");
  if (p.workers < 1 || p.workers > WorkerPool::kMaxWorkers) return bad("workers: 1..8");
  if (p.worker_timeout_ns < 1'000'000 || p.worker_timeout_ns > 10'000'000'000)
    return bad("worker_timeout_ns: 1 ms..10 s");
  if (!(p.volume.min.x < p.volume.max.x && p.volume.min.y < p.volume.max.y && p.volume.min.z < p.volume.max.z))
    return bad("volume: min < max on every axis");
  return fw::Status::Ok;
}

}  // namespace rt
