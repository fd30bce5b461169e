// Configuration of the physics stage: the dice walls (one Box2D world per vertical slab), the solver's fixed
// time step, the hand coupling and the unattended behaviour. Every field has a documented range that
// validate() checks; lengths are metres in display coordinates (x right, y up, z behind the panel).
#pragma once

#include <array>
#include <cstdint>

#include "firmware/base/error_text.hpp"
#include "firmware/base/status.hpp"
#include "firmware/config/capacities.hpp"
#include "rt_pipeline/scene.hpp"

namespace rt::phys {

//! Most slabs (Box2D worlds; firmware/config/capacities.hpp); two hand circles each must fit rt::kMaxHandCircles.
inline constexpr uint32_t kMaxSlabs = cfg::kMaxPhysicsSlabs;
inline constexpr uint32_t kCirclesPerSlab = 2;  //!< one per hand sphere
static_assert(kMaxSlabs * kCirclesPerSlab <= rt::kMaxHandCircles, "hand circles must fit the scene snapshot");

//! Box2D is tuned for bodies of 0.1..10 units (its contact slop is 5 mm-units and a polygon's skin 10):
//! the worlds run at this many units per metre, so that centimetre dice rest with a millimetre skin.
inline constexpr float kUnitsPerMetre = 10.0f;

//! Static storage for Box2D's own allocations and its reserve (firmware/config/capacities.hpp).
inline constexpr uint32_t kArenaBytes = cfg::kPhysicsArenaBytes;
inline constexpr uint32_t kArenaReserveBytes = cfg::kPhysicsArenaReserveBytes;

//! One wall of dice standing on the table in the slab of constant depth `z`.
struct SlabConfig {
  float z = 0.36f;        //!< slab centre depth; the slab is one die deep
  float x_centre = 0.0f;  //!< wall centre
  uint16_t columns = 12;
  uint16_t rows = 7;
};

struct PhysicsConfig {
  uint32_t slab_count = 1;  //!< 1..kMaxSlabs
  std::array<SlabConfig, kMaxSlabs> slabs{};
  // Dice.
  float die_size_m = 0.04f;   //!< edge, 0.01..0.2
  float die_gap_m = 0.002f;   //!< horizontal gap between columns, 0..die_size
  float density = 100.0f;     //!< kg per square metre of the slab's plane, 0.1..10000
  float friction = 0.6f;      //!< 0..2
  float restitution = 0.05f;  //!< 0..1
  // Room.
  float table_y = -0.28f;           //!< table top (drivers/sim kTableY), -2..2
  float table_half_width_m = 1.0f;  //!< the table spans x in +-this; 0.1..5; the walls must fit on it
  float floor_drop_m = 0.75f;       //!< the floor (catching dice pushed off the table) this far below, 0.1..5
  float gravity_mps2 = 9.81f;       //!< 0..50
  // Solver: a 45 ms frame is `substeps` fixed Box2D steps of frame_dt_s / substeps.
  float frame_dt_s = float(cfg::kFramePeriodNs) * 1e-9f;  //!< 0.001..0.1
  uint32_t substeps = 8;                                  //!< 1..16 (small dice stack stably from 8 at 45 ms)
  uint32_t velocity_iterations = 8;                       //!< 1..50
  uint32_t position_iterations = 3;                       //!< 1..50
  bool allow_sleep = true;  //!< resting dice sleep (cheaper steps); off for worst-case timing
  // Hand coupling: a hand sphere whose cross-section with a slab is at least engage_radius_m for
  // engage_frames frames becomes a kinematic circle there; it is released after release_frames frames
  // below release_radius_m or without a hand.
  float engage_radius_m = 0.012f;   //!< 0.001..0.3
  float release_radius_m = 0.006f;  //!< 0..engage_radius_m (strictly less)
  uint32_t engage_frames = 2;       //!< 1..100
  uint32_t release_frames = 3;      //!< 1..100
  //! A circle never moves faster than this (it lags a faster hand rather than jumping); together with the
  //! substeps it bounds the travel per Box2D step to at most one die edge, so nothing tunnels.
  float max_hand_speed_mps = 3.0f;  //!< 0.05..20, and max_hand_speed_mps * frame_dt_s / substeps <= die_size_m
  // What counts as moved / fallen (sticky until the next rebuild).
  float moved_fraction = 0.25f;       //!< moved: centre displaced by this many die edges, 0.01..10
  float moved_angle_rad = 0.15f;      //!< or turned this far, 0.01..3.14
  float fallen_angle_rad = 0.6f;      //!< fallen: turned this far, moved_angle_rad..3.14
  float fallen_drop_fraction = 0.5f;  //!< or dropped this many die edges below its build height, 0.05..10
  // Unattended: rebuild the walls after this long without a hand (when a die moved). 0: never.
  float rebuild_idle_s = 5.0f;  //!< 0 or 0.1..3600
  //! Frames of a synthetic sweep through every wall at init, to grow Box2D's pools to their contact
  //! high-water mark before the first real frame (then the walls are rebuilt). 0..5000.
  uint32_t warmup_frames = 160;
  uint32_t arena_bytes = kArenaBytes;  //!< usable part of the static arena, 4096..kArenaBytes
};

//! Checks every field against its range. InvalidArg with `what` naming the first bad one and its range.
fw::Status validate(const PhysicsConfig& c, fw::ErrorText* what);

//! Dice in a configuration (valid or not, clamped to the fields as given).
uint32_t diceOf(const PhysicsConfig& c);

}  // namespace rt::phys
