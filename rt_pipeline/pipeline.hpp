// The per-frame hand detection: steps 1-8 of the method, the PCA box and the tracker, on buffers reserved
// once at start-up: construct the Pipeline (its voxel tables are large, so on the heap or in static
// storage, never on a thread's stack), then reserveFor() the camera's mode (or reserve() for clouds).
// process*() make no heap allocation and run in bounded time.
#pragma once

#include <span>

#include "firmware/base/status.hpp"
#include "hal/clock.hpp"
#include "hal/tof_frame.hpp"
#include "rt_pipeline/clusterer.hpp"
#include "rt_pipeline/hand_tracker.hpp"
#include "rt_pipeline/outlier_filter.hpp"
#include "rt_pipeline/params.hpp"
#include "rt_pipeline/pixel_stage.hpp"
#include "rt_pipeline/types.hpp"
#include "rt_pipeline/voxel_knn.hpp"

namespace rt {

class Pipeline {
 public:
  Pipeline(const PipelineParams& p, const hal::Clock& clock);
  //! Start-up only: every buffer for frames of up to `max_pixels` pixels (0: clouds only) and clouds of
  //! up to `max_points` points (both at most cfg::kMaxFramePixels), neighbour lists for the parameters'
  //! k. InvalidArg out of range, NoSpace when memory ran out.
  fw::Status reserve(uint32_t max_pixels, uint32_t max_points);
  //! reserve() for a camera mode of w x h pixels and the parameters' down-sampling: the whole frame for
  //! `none`, a quarter for `2x2`, the point budget for `adaptive`.
  fw::Status reserveFor(uint16_t w, uint16_t h);
  //! The cloud capacity reserveFor() reserves for a w x h mode under `p`.
  static uint32_t pointsFor(uint16_t w, uint16_t h, const PipelineParams& p);
  uint32_t maxPixels() const { return pixels_.maxPixels(); }
  uint32_t maxPoints() const { return knn_.maxPoints(); }
  //! Replaces the parameters (validated by the caller); restarts background learning and tracking.
  //! The worker count stays as reserve() started it.
  //! The buffers stay as reserved: a frame or cloud beyond them is refused (NoSpace).
  void configure(const PipelineParams& p);
  //! Forgets the background and learns it again from the next `background_frames` frames.
  void relearnBackground();
  void resetTracking() { tracker_.reset(); }
  //! The adaptive down-sampling's point budget from the next frame on (rt::PointBudget's value), within
  //! 100 and the reserved points; the configured point_budget is the ceiling a caller should keep to.
  void setPointBudget(uint32_t points);

  //! A depth frame through steps 1-8. Ok with a result (which may say "no hand"); InvalidArg for a frame
  //! larger than reserved, NoSpace for a `none`/`2x2` cloud larger than reserved.
  fw::Status processFrame(const hal::TofFrameView& f, FrameResult& out);
  //! A point cloud through steps 5-8 (no pixel stages). NoSpace above the point capacity.
  fw::Status processCloud(std::span<const Point> cloud, FrameResult& out);

  const PipelineParams& params() const { return p_; }
  const BackgroundModel& background() const { return bg_; }
  // Per-stage intermediate results of the last frame (maintainer dumps, tests).
  std::span<const Point> cloud() const { return cloud_; }
  //! The pixel stage of the last frame: each cloud point's pixel and the foreground mask.
  const PixelStage& pixels() const { return pixels_; }
  const VoxelKnn& knn() const { return knn_; }
  const OutlierFilter& outliers() const { return sor_; }
  const Clusterer& clusters() const { return clusterer_; }
  //! The worker pool (heartbeats for the supervisor; workers() is 1 when none was started).
  const WorkerPool& workers() const { return pool_; }
  WorkerPool& workers() { return pool_; }

 private:
  fw::Status detect(FrameResult& out);
  uint32_t choose(bool& gated, FrameResult& out) const;

  PipelineParams p_;
  const hal::Clock& clock_;
  BackgroundModel bg_;
  PixelStage pixels_;
  VoxelKnn knn_;
  OutlierFilter sor_;
  Clusterer clusterer_;
  HandTracker tracker_;
  WorkerPool pool_;
  std::span<const Point> cloud_;
};

}  // namespace rt
