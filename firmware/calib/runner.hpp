// One frame of the installer's calibration on the detection pipeline, for every caller of the procedure
// (`backreach calibrate`, the kiosk's start-up calibration, the tests): the pipeline learns the background
// first (the hand out of view), then each frame's hand gives a fingertip (fingertipCap, on the side the
// hand reaches into the space behind the display as the configured pose sees it) that is fed to the
// Procedure. The caller owns the camera, the clock, the display and the Procedure's targets; the runner
// owns no memory of its own (no heap; bounded work per frame).
#pragma once

#include "firmware/calib/calibration.hpp"
#include "rt_pipeline/pipeline.hpp"

namespace fw::calib {

struct RunStep {
  bool learning = false;  //!< the pipeline is still learning the background: keep the hand out of view
  bool learned = false;   //!< this frame ended the background (not fed to the procedure): show the first target
  bool hand = false;      //!< a fingertip was found this frame (`tip`, camera coordinates)
  hal::Vec3 tip{};
  Procedure::Event event = Procedure::Event::None;
};

//! The pose's inverse (display -> camera for a camera -> display pose).
hal::Pose inversePose(const hal::Pose& p);

//! The first of `targets` (display coordinates) outside the view of the camera at `prior` (camera -> display)
//! with `intr` and a `width` x `height` image, with 8 % of the width clear around it for the hand;
//! targets.size() when every target is in view.
uint32_t firstTargetOutOfView(std::span<const hal::Vec3> targets, const hal::Pose& prior,
                              const hal::TofIntrinsics& intr, uint32_t width, uint32_t height);

class Runner {
 public:
  //! `prior` is the configured camera -> display pose (the procedure's); `pipeline` must have been reserved.
  Runner(rt::Pipeline& pipeline, Procedure& procedure, const FingertipParams& fp, const hal::Pose& prior);
  //! One camera frame at `t_ns`. Errors are the pipeline's.
  fw::Status step(const hal::TofFrameView& frame, int64_t t_ns, RunStep& out);
  //! The last frame's detection (display coordinates in box_display).
  const rt::FrameResult& result() const { return res_; }
  bool learning() const { return learning_; }
  //! The direction the hand reaches in (camera coordinates): the display's +z through the prior.
  hal::Vec3 reach() const { return reach_; }

 private:
  rt::Pipeline& pipeline_;
  Procedure& procedure_;
  FingertipParams fp_;
  hal::Vec3 reach_{};
  bool learning_ = true;
  rt::FrameResult res_{};
};

}  // namespace fw::calib
