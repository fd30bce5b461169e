// The per-frame hand detection: steps 1-8 of the method, the PCA box and the tracker, on buffers reserved
// once (construct the Pipeline at start-up; it is large, so on the heap or in static storage, never on
// a thread's stack). process*() make no heap allocation and run in bounded time.
#pragma once

#include <span>

#include "firmware/base/status.hpp"
#include "hal/clock.hpp"
#include "hal/tof_frame.hpp"
#include "rt_pipeline/clusterer.hpp"
#include "rt_pipeline/hand_tracker.hpp"
#include "rt_pipeline/outlier_filter.hpp"
#include "rt_pipeline/pixel_stage.hpp"
#include "rt_pipeline/types.hpp"
#include "rt_pipeline/voxel_knn.hpp"

namespace rt {

//! Checks every parameter against its documented range. InvalidArg with `what` naming the first bad one.
fw::Status validate(const PipelineParams& p, const char** what);

class Pipeline {
 public:
  Pipeline(const PipelineParams& p, const hal::Clock& clock);
  //! Replaces the parameters (validated by the caller); restarts background learning and tracking.
  void configure(const PipelineParams& p);
  //! Forgets the background and learns it again from the next `background_frames` frames.
  void relearnBackground();
  void resetTracking() { tracker_.reset(); }

  //! A depth frame through steps 1-8. Ok with a result (which may say "no hand"); InvalidArg for a frame
  //! the stages cannot hold.
  fw::Status processFrame(const hal::TofFrameView& f, FrameResult& out);
  //! A point cloud through steps 5-8 (no pixel stages). NoSpace above the point capacity.
  fw::Status processCloud(std::span<const Point> cloud, FrameResult& out);

  const PipelineParams& params() const { return p_; }
  const BackgroundModel& background() const { return bg_; }
  // Per-stage intermediate results of the last frame (maintainer dumps, tests).
  std::span<const Point> cloud() const { return cloud_; }
  const VoxelKnn& knn() const { return knn_; }
  const OutlierFilter& outliers() const { return sor_; }
  const Clusterer& clusters() const { return clusterer_; }

 private:
  fw::Status detect(FrameResult& out);
  uint32_t choose(bool& gated) const;

  PipelineParams p_;
  const hal::Clock& clock_;
  BackgroundModel bg_;
  PixelStage pixels_;
  VoxelKnn knn_;
  OutlierFilter sor_;
  Clusterer clusterer_;
  HandTracker tracker_;
  std::span<const Point> cloud_;
};

}  // namespace rt
