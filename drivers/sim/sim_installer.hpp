// The simulated installer of the calibration (firmware/calib): a hand script for the simulated ToF camera
// that keeps the hand out of view for a few frames after each new target (the installer moving on), then
// holds the model hand's fingertip at the target (display coordinates, the simulated kiosk's true pose
// puts it in the camera's view), optionally off by a miss, shaking, or leaving the view every 0.9 s; after
// the procedure, verify() plays the built-in script's sweep and rotation (to measure the hand spheres'
// contact error). Header only; `backreach calibrate`, the simulated board's start-up calibration and the
// tests use it.
#pragma once

#include <cmath>
#include <cstdint>

#include "drivers/sim/sim_scene.hpp"
#include "hal/geometry.hpp"

namespace drv::sim {

class SimInstaller final : public HandScript {
 public:
  bool pose(uint32_t f, HandPose& out) const override {
    if (verify_) {
      out = scriptedHandPose(130 + (f - from_));
      return true;
    }
    if (!active_ || f < from_ + gap_) return false;
    hal::Vec3 tip = target_ + miss_;
    const uint32_t k = f - from_ - gap_;
    if (shake_) tip = tip + hal::Vec3{0.02f * std::cos(0.7f * float(k)), 0.02f * std::sin(0.7f * float(k)), 0.0f};
    if (away_ && k % 20 >= 10) return false;
    out = placeFingertip(orient_, tip);
    return true;
  }
  //! From frame `from` on: the fingertip at `target` (+ `miss`), after gap_ frames out of view.
  void aim(uint32_t from, hal::Vec3 target, hal::Vec3 miss = {}, bool shake = false, bool away = false) {
    active_ = true;
    from_ = from;
    target_ = target;
    miss_ = miss;
    shake_ = shake;
    away_ = away;
  }
  //! From frame `from` on: the built-in script's sweep and rotation.
  void verify(uint32_t from) {
    verify_ = true;
    from_ = from;
  }
  //! Out of view again (the procedure is over).
  void leave() { active_ = verify_ = false; }

  uint32_t gap_ = 2;  //!< frames out of view between targets
  HandPose orient_{
      {0, 0, 0},
      0.0f, 0.14f, 0.0f
  };  //!< palm down, fingers away from the viewer

 private:
  bool active_ = false, verify_ = false, shake_ = false, away_ = false;
  uint32_t from_ = 0;
  hal::Vec3 target_{}, miss_{};
};

}  // namespace drv::sim
