// The published scene: what the RT executive hands the renderer once per frame (through a
// fw::LatestSlot<SceneSnapshot>), and the viewer's eye positions the face tracker hands it.
// Plain values in display coordinates (metres; origin at the display centre, x right, y up, z away from the
// viewer into the space behind the panel; a left-handed frame). Fixed size; no pointers.
#pragma once

#include <array>
#include <cstdint>

#include "firmware/config/capacities.hpp"
#include "hal/geometry.hpp"
#include "rt_pipeline/types.hpp"

namespace rt {

// The snapshot's capacities (firmware/config/capacities.hpp).
inline constexpr uint32_t kMaxDice = cfg::kMaxDice;
inline constexpr uint32_t kMaxHandCircles = cfg::kMaxHandCircles;
inline constexpr uint32_t kMaxScenePoints = cfg::kMaxScenePoints;

//! One die: a cube of edge `size` whose centre is (x, y, z); it turns by `angle` (radians, counter-clockwise
//! seen from the viewer) about the display's z axis, because each physics slab is a plane of constant z.
struct DieState {
  float x = 0, y = 0, z = 0;
  float angle = 0;
  float size = 0;
  uint16_t slab = 0;
  uint8_t moved = 0;   //!< displaced from its build position since the last rebuild
  uint8_t fallen = 0;  //!< toppled (turned or dropped well away from its build pose)
};

//! A hand sphere's cross-section with a slab, as the physics stage drives it.
struct HandCircle {
  float x = 0, y = 0, z = 0;
  float radius = 0;
  uint16_t slab = 0;
  uint8_t active = 0;
};

struct SceneSnapshot {
  uint64_t frame = 0;        //!< executive frame number
  int64_t t_capture_ns = 0;  //!< sensor capture time of the frame the scene was computed from
  int64_t t_publish_ns = 0;  //!< monotonic time the executive published it
  float table_y = 0;         //!< table top height
  // The tracked hand (display coordinates), when hand != 0.
  uint8_t hand = 0;
  TrackState track_state = TrackState::NoHand;
  HandBox hand_box{};
  // Physics.
  uint32_t die_count = 0;
  std::array<DieState, kMaxDice> dice{};
  uint32_t circle_count = 0;
  std::array<HandCircle, kMaxHandCircles> circles{};
  uint32_t dice_moved = 0;
  uint32_t dice_fallen = 0;
  // Debug view: the selected cluster's points (display coordinates), subsampled to fit.
  uint32_t point_count = 0;
  std::array<hal::Vec3, kMaxScenePoints> points{};
  // Maintainer overlay figures.
  float frame_ms = 0;
  uint32_t deadline_misses = 0;
};

//! The viewer's eyes in display coordinates, as the head tracker predicts them for the time t_ns.
struct EyePositions {
  hal::Vec3 left{-0.032f, 0.0f, -0.60f};
  hal::Vec3 right{0.032f, 0.0f, -0.60f};
  int64_t t_ns = 0;
  uint8_t tracked = 0;  //!< 0: default viewing position (no face), 1: from a tracked face
};

}  // namespace rt
