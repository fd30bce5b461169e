// Stand-ins for the renderer's two inputs, so that it can be run, looked at and tested on its own:
//   - StandInScene: a scripted wall of dice on the table that a scripted hand sweeps through, knocking
//     dice off and letting the ones above tumble down (simple kinematics with gravity, ground contact and
//     per-column support; no die-die collisions). It is NOT the physics stage (rt_pipeline/physics): it
//     only produces plausible rt::SceneSnapshot values with the same fields and coordinates.
//   - scriptedEyes(): a viewer swaying left and right, up and down, closer and farther.
// Both are deterministic functions of the frame number (one frame = 45 ms), with the loop length of the
// simulated ToF camera (620 frames, hand present in frames 100..545).
#pragma once

#include <array>
#include <cstdint>

#include "firmware/config/capacities.hpp"
#include "rt_pipeline/scene.hpp"

namespace render {

struct StandInConfig {
  uint32_t columns = 6;
  uint32_t rows = 4;
  float die_size = 0.045f;  //!< edge (metres)
  float wall_z = 0.50f;     //!< depth of the wall (one physics slab)
  float table_y = -0.28f;   //!< the kiosk's table top
  uint32_t loop_frames = 620;
};

class StandInScene {
 public:
  static constexpr uint32_t kMaxWallDice = cfg::kMaxStandInDice;
  explicit StandInScene(const StandInConfig& cfg = {});
  //! Rebuilds the wall and restarts the script at frame 0.
  void reset();
  //! Fills `out` with the current frame's scene, then advances one frame (45 ms).
  void step(rt::SceneSnapshot* out);
  uint32_t frame() const { return frame_; }
  uint32_t dieCount() const { return count_; }

 private:
  struct Die {
    float x, y, vx, vy, angle, w;
    float bx, by;  // build position
    uint16_t column, row;
    bool dynamic;
  };
  StandInConfig cfg_;
  std::array<Die, kMaxWallDice> dice_{};
  uint32_t count_ = 0;
  uint32_t frame_ = 0;
  uint32_t hand_frames_ = 0;
  float floorY(const Die& d) const;
};

//! The scripted viewer: eye positions (display coordinates) for `frame`, 64 mm apart, tracked.
rt::EyePositions scriptedEyes(uint32_t frame);

//! The scripted hand's centre for `frame`; false when the hand is absent.
bool scriptedHand(uint32_t frame, uint32_t loop_frames, float wall_z, hal::Vec3* centre);

}  // namespace render
