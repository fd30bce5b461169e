// Tracking by detection (the frame-to-frame dependency the paper names).
//
// Each frame's PCA box is detected afresh; the tracker (1) offers the last hand's centre as a gate for
// the next cluster choice, (2) keeps the box axes' signs consistent from frame to frame (PCA's
// eigenvector signs are arbitrary), and (3) smooths centre, extents and axes with the One Euro filter
// (Casiez et al., CHI 2012): a low cut-off when the hand is still (no jitter), rising with speed so a
// fast hand is not lagged. It reports Acquired / Tracking / Coasting (a few frames without detection,
// pose held) / Lost (with the reason of the last failed detection) / NoHand.
#pragma once

#include <cstdint>

#include "rt_pipeline/types.hpp"

namespace rt {

//! One Euro filter on one scalar.
class OneEuro {
 public:
  void reset() { init_ = false; }
  float filter(float x, float dt_s, float min_cutoff_hz, float beta, float dcutoff_hz);
  //! Filtered derivative of the last update (units per second).
  float derivative() const { return dx_; }

 private:
  bool init_ = false;
  float x_ = 0, dx_ = 0;
};

class HandTracker {
 public:
  explicit HandTracker(const PipelineParams& p) : p_(p) {}
  void reset();
  //! True with the predicted centre when a gate should be applied to the next cluster choice.
  bool gate(Point& centre) const;
  //! Feeds this frame's detection (`detected` false: none, for `reason`); fills the tracked fields.
  void update(bool detected, const HandBox& raw, NoHandReason reason, int64_t t_ns, FrameResult& out);
  TrackState state() const { return state_; }

 private:
  void orient(HandBox& box) const;
  //! A hand is being reported (Acquired, Tracking or Coasting).
  bool live() const {
    return state_ == TrackState::Acquired || state_ == TrackState::Tracking || state_ == TrackState::Coasting;
  }
  void resetFilters();
  const PipelineParams& p_;
  TrackState state_ = TrackState::NoHand;
  HandBox last_{};
  int64_t last_t_ns_ = 0;
  uint32_t missed_ = 0;
  OneEuro centre_f_[3], ext_f_[3], axis0_f_[3], axis1_f_[3];
  float speed_ = 0;
};

}  // namespace rt
