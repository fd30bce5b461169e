// The physics stage: walls of dice in Box2D worlds (one per vertical slab of constant depth behind the
// display), toppled by the tracked hand's two spheres.
//
// Each slab is a 2.5-D layout: Box2D's plane is the wall's plane (x right, y up), the slab is one die deep
// around its depth z. A hand sphere (rt::HandBox::sphere_centres / sphere_radius, display coordinates)
// whose cross-section with a slab is large enough becomes a kinematic circle there, of the cross-section's
// radius, moved every frame by setting its velocity toward the sphere's centre (clamped to a top speed,
// never teleported), with hysteresis on engaging and releasing. A frame is a fixed number of fixed Box2D
// steps with fixed iteration counts, so the same hand path gives the same state on the same architecture.
//
// Memory: the worlds are placement-constructed in this object; everything Box2D allocates comes from the
// static arena (box2d_arena.hpp), warmed up at init by a synthetic sweep through every wall. step() makes
// no heap allocation and its work is bounded by the fixed body count, substeps and iterations.
// Construct it at start-up on the heap or in static storage (it holds the worlds, about 100 KiB each).
#pragma once

#include <array>
#include <cstdint>

#include "firmware/base/error_text.hpp"
#include "firmware/base/status.hpp"
#include "rt_pipeline/physics/physics_config.hpp"
#include "rt_pipeline/scene.hpp"
#include "rt_pipeline/types.hpp"

class b2World;
class b2Body;

namespace rt::phys {

enum class RebuildReason : uint8_t { Init, Idle, Command, ArenaExhausted };
const char* rebuildReasonName(RebuildReason r);

struct PhysicsCounters {
  uint64_t frames = 0;            //!< step() calls that ran the solver
  uint64_t rebuilds_idle = 0;     //!< walls rebuilt after rebuild_idle_s without a hand
  uint64_t rebuilds_command = 0;  //!< walls rebuilt by requestRebuild()
  uint64_t arena_exhausted = 0;   //!< steps that ran past the arena limit: scene reset
  uint64_t heap_fallbacks = 0;    //!< Box2D allocations served by malloc since init (arena and reserve spent)
  uint64_t bad_input = 0;         //!< frames whose hand box was not finite or out of range: treated as no hand
  uint64_t engagements = 0;       //!< circles engaged
  uint64_t releases = 0;          //!< circles released
  uint64_t speed_clamped = 0;     //!< circle-frames where the hand was faster than max_hand_speed_mps
  uint32_t warmup_contacts = 0;   //!< most contacts seen in the init sweep
  uint32_t max_contacts = 0;      //!< most contacts seen in one frame since init
  uint64_t arena_high_water = 0;  //!< arena bytes at their peak (init sweep included)
  uint64_t arena_limit = 0;
  uint64_t arena_allocs_after_init = 0;  //!< Box2D allocations (all served by the arena) since init
};

//! The hand-coupling state of one circle (a hand sphere in a slab).
struct CircleTrack {
  bool active = false;
  uint16_t above = 0;  //!< consecutive frames at or above the engage radius
  uint16_t below = 0;  //!< consecutive frames below the release radius or without a hand
  float radius = 0;    //!< metres
  float x = 0, y = 0;  //!< body position, metres
};

class PhysicsStage {
 public:
  PhysicsStage();
  ~PhysicsStage();
  PhysicsStage(const PhysicsStage&) = delete;
  PhysicsStage& operator=(const PhysicsStage&) = delete;

  //! Validates `c` (InvalidArg, `what` names the field), builds the walls, runs the warm-up sweep and
  //! rebuilds. NoSpace when the walls or the warm-up do not fit the arena limit.
  fw::Status init(const PhysicsConfig& c, fw::ErrorText* what = nullptr);
  bool ready() const { return ready_; }

  //! One frame: couples the hand of `r` (FrameResult::hand, box_display) and advances every world by
  //! frame_dt_s. Ok; NotReady before init(); NoSpace when the step ran past the arena limit (counted, and
  //! the walls were rebuilt). A pending rebuild (requested or idle) runs at the start of the step.
  fw::Status step(const rt::FrameResult& r);
  //! The walls are rebuilt at the start of the next step().
  void requestRebuild() { rebuild_requested_ = true; }

  //! Writes the physics part of the snapshot: table_y, dice, circles and counts.
  void fill(rt::SceneSnapshot& s) const;
  //! A 64-bit hash of the bit patterns of every die's pose and velocities and every circle's state.
  uint64_t stateHash() const;

  const PhysicsCounters& counters() const { return counters_; }
  const PhysicsConfig& config() const { return cfg_; }
  uint32_t dieCount() const { return die_count_; }
  const rt::DieState& die(uint32_t i) const { return dice_[i]; }
  uint32_t movedCount() const { return moved_; }
  uint32_t fallenCount() const { return fallen_; }
  const CircleTrack& circle(uint32_t slab, uint32_t sphere) const { return tracks_[slab][sphere]; }
  //! Contacts over all worlds now (touching or not).
  uint32_t contactCount() const;
  uint64_t framesSinceRebuild() const { return frames_since_rebuild_; }

 private:
  void destroyWorlds();
  fw::Status buildWorlds();
  void couple(const rt::FrameResult& r);
  void solve();
  void updateFates();
  void rebuild(RebuildReason why);

  PhysicsConfig cfg_{};
  bool ready_ = false;
  bool rebuild_requested_ = false;
  PhysicsCounters counters_{};
  uint64_t arena_allocs_at_init_ = 0;
  uint64_t heap_fallbacks_at_init_ = 0;
  uint64_t frames_since_rebuild_ = 0;
  uint64_t idle_frames_ = 0;

  // Worlds, placement-constructed into world_storage_.
  static constexpr size_t kWorldStorageBytes = 112u << 10;
  alignas(16) unsigned char world_storage_[kMaxSlabs][kWorldStorageBytes];
  std::array<b2World*, kMaxSlabs> worlds_{};
  std::array<std::array<b2Body*, kCirclesPerSlab>, kMaxSlabs> circle_bodies_{};
  std::array<std::array<CircleTrack, kCirclesPerSlab>, kMaxSlabs> tracks_{};
  std::array<b2Body*, rt::kMaxDice> die_bodies_{};
  std::array<rt::DieState, rt::kMaxDice> dice_{};
  std::array<float, rt::kMaxDice> build_x_{}, build_y_{};
  uint32_t die_count_ = 0;
  uint32_t moved_ = 0, fallen_ = 0;
};

}  // namespace rt::phys
