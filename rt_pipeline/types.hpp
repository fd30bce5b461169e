// Value types shared by the per-frame stages: parameters, per-stage counts and the hand result.
#pragma once

#include <array>
#include <cstdint>

#include "hal/geometry.hpp"

namespace rt {

using Point = hal::Vec3;

enum class DownsampleMode : uint8_t { None, TwoByTwo, Adaptive };
enum class ClusterRule : uint8_t { Largest, Nearest, InVolume };

const char* downsampleName(DownsampleMode m);
const char* clusterRuleName(ClusterRule r);

//! An axis-aligned box (metres), in display coordinates when a camera pose is configured.
struct Volume {
  Point min{-0.5f, -0.5f, 0.0f};
  Point max{0.5f, 0.5f, 0.6f};
  bool contains(Point p) const {
    return p.x >= min.x && p.x <= max.x && p.y >= min.y && p.y <= max.y && p.z >= min.z && p.z <= max.z;
  }
};

//! Every tunable of the detection. Defaults are the paper's where it gives one.
struct PipelineParams {
  // Step 1: weak pixels.
  uint16_t amplitude_min = 200;  //!< pixels with amplitude below this are discarded (no amplitude plane: none)
  float min_range_m = 0.05f;     //!< range gate on z (metres); 0..max accepted
  float max_range_m = 3.0f;
  // Step 2: static background.
  bool background = true;             //!< z-test against the learned background (frames only, not clouds)
  uint32_t background_frames = 50;    //!< frames accumulated (minimum depth per pixel)
  float background_margin_m = 0.03f;  //!< foreground iff z < background_z - margin
  // Step 3: down-sampling.
  DownsampleMode downsample = DownsampleMode::Adaptive;
  uint32_t point_budget = 10'000;  //!< adaptive mode: most points handed to the neighbour search
  // Step 5: neighbours.
  uint32_t k = 30;
  // Step 6: statistical outlier removal.
  bool outliers = true;
  uint32_t k0 = 10;    //!< nearest neighbours ignored in the mean distance (0 = PCL's SOR)
  float alpha = 0.1f;  //!< discard if D_i > mean(D) + alpha * std(D)
  // Step 7: clustering over the neighbour lists.
  float cluster_tolerance_m = 0.015f;
  uint32_t min_cluster_points = 30;  //!< smaller clusters are counted, not reported
  // Step 8: which cluster is the hand.
  ClusterRule rule = ClusterRule::Largest;
  Volume volume{};  //!< for ClusterRule::InVolume
  // Hand box. A cluster is a hand candidate when it has enough points for the box fit and is physically
  // hand-sized: the point count depends on the down-sampling stride (a 3 cm speck at stride 2 can have as
  // many points as a hand at stride 3), the size does not.
  uint32_t min_hand_points = 80;  //!< fewer points (in the down-sampled cloud) than this: "no hand"
  float min_hand_size_m = 0.05f;  //!< a bounding-box diagonal below this: too small for a hand (0: any)
  // Tracking by detection.
  bool tracking = true;
  float gate_m = 0.15f;               //!< clusters whose centroid is this far from the last hand are not preferred
  uint32_t lost_after_frames = 3;     //!< frames without a detection before the track is declared lost
  float smooth_min_cutoff_hz = 1.5f;  //!< One Euro filter on the box centre and axes
  float smooth_beta = 30.0f;          //!< larger: less lag for a fast hand
  float smooth_dcutoff_hz = 1.0f;
  // Worker threads for the neighbour search and the per-point statistics (rt::WorkerPool, started by
  // Pipeline::reserve(), the calling thread included; 1: no thread). Results are bit-identical for any
  // count. A run whose workers do not finish within worker_timeout_ns is a stage fault (Timeout).
  uint32_t workers = 1;
  int64_t worker_timeout_ns = 40'000'000;
  // Camera pose relative to the display (identity: results stay in camera coordinates).
  hal::Pose camera_to_display{};
};

//! The PCA box and its spheres.
struct HandBox {
  Point centre{};
  std::array<Point, 3> axes{};         //!< unit, right-handed; axes[0] the longest (most variance)
  std::array<float, 3> extents{};      //!< full lengths along axes (6 sqrt(lambda))
  std::array<float, 3> eigenvalues{};  //!< lambda per axis, descending
  std::array<Point, 2> sphere_centres{};
  float sphere_radius = 0;
  uint32_t points = 0;
};

enum class NoHandReason : uint8_t { None, LearningBackground, NoForeground, NoCluster, TooFewPoints };

//! Why the cluster choice passed over a cluster the rule would otherwise have weighed.
enum class RejectReason : uint8_t { TooFewPoints, TooSmall, OutsideVolume };
const char* rejectReasonName(RejectReason r);
//! A cluster the choice passed over (FrameResult::rejected).
struct RejectedCluster {
  uint32_t cluster = 0;  //!< index into the frame's clusters
  uint32_t points = 0;
  float size_m = 0;   //!< bounding-box diagonal
  float range_m = 0;  //!< centroid distance from the camera
  RejectReason why = RejectReason::TooFewPoints;
};
inline constexpr uint32_t kMaxRejected = 4;  //!< the first ones, in cluster order; the rest are counted
enum class TrackState : uint8_t { NoHand, Acquired, Tracking, Coasting, Lost };
const char* noHandReasonName(NoHandReason r);
const char* trackStateName(TrackState s);

//! Stage indices for the per-stage counts and timings.
enum Stage : uint8_t { kStagePixels = 0, kStageKnn, kStageOutliers, kStageCluster, kStageHandBox, kStageCount };
const char* stageName(uint8_t s);

struct StageCounts {
  uint32_t input_pixels = 0;  //!< pixels in the frame (clouds: points read)
  uint32_t valid = 0;         //!< with a finite depth inside the range gate
  uint32_t amplitude = 0;     //!< after step 1
  uint32_t background = 0;    //!< after step 2
  uint32_t cloud = 0;         //!< after step 3/4
  uint32_t point_budget = 0;  //!< the adaptive down-sampling's limit this frame ran under
  uint32_t downsample_stride = 1;
  uint32_t inliers = 0;         //!< after step 6
  uint32_t clusters = 0;        //!< clusters of at least min_cluster_points
  uint32_t small_clusters = 0;  //!< smaller ones, dropped
  uint32_t selected = 0;        //!< points of the chosen cluster (step 8)
};

struct FrameResult {
  uint32_t seq = 0;
  int64_t t_capture_ns = 0;
  StageCounts counts{};
  std::array<int64_t, kStageCount> stage_ns{};
  bool detected = false;  //!< this frame's raw detection
  NoHandReason reason = NoHandReason::None;
  HandBox raw{};  //!< the frame's own PCA box (camera coordinates)
  TrackState state = TrackState::NoHand;
  bool hand = false;      //!< a tracked hand is reported (Acquired, Tracking or Coasting)
  HandBox box{};          //!< the tracked (smoothed, sign-consistent) box, camera coordinates
  HandBox box_display{};  //!< the same in display coordinates
  int32_t cluster_index = -1;
  bool gated = false;  //!< the chosen cluster came from inside the tracking gate
  //! Clusters the choice passed over in the pass that made it (too few points, too small for a hand...).
  std::array<RejectedCluster, kMaxRejected> rejected{};
  uint32_t rejected_count = 0;  //!< all of them (rejected holds the first kMaxRejected)
};

}  // namespace rt
