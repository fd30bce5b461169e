// Synthetic tracker output for the physics tests and benchmark: a hand whose fingertip sphere follows a
// scripted path through a dice wall (display coordinates), the forearm sphere well in front of the walls.
#pragma once

#include <cstdint>

#include "hal/geometry.hpp"
#include "rt_pipeline/physics/physics_config.hpp"
#include "rt_pipeline/types.hpp"

namespace phys_test {

rt::FrameResult noHand(uint32_t seq = 0);
//! A tracked hand whose sphere 0 is centred at `tip` (radius `radius`); sphere 1 sits at z = 0.
rt::FrameResult handAt(hal::Vec3 tip, float radius, uint32_t seq = 0);

//! Frames of the scripted path: 10 without a hand, 30 approaching slab 0 from the front, centred half
//! a die above the wall's top, 70 sweeping right across the wall's centre, 30 withdrawing, then no hand.
inline constexpr uint32_t kScriptFrames = 160;
inline constexpr uint32_t kScriptSweepEnd = 110;  //!< the sphere is inside slab 0 until here
inline constexpr uint32_t kScriptHandEnd = 140;   //!< no hand from here on
inline constexpr float kScriptRadius = 0.05f;
rt::FrameResult scripted(uint32_t f, const rt::phys::PhysicsConfig& c);
//! The x range the scripted sphere centre covers inside the slab.
inline constexpr float kScriptX0 = -0.06f, kScriptX1 = 0.10f;

//! A hand sphere (radius kScriptRadius) inside slab 0 at the wall's mid-height, sweeping from one end of
//! the wall to the other and back every `period` frames.
rt::FrameResult sweep(uint32_t f, const rt::phys::PhysicsConfig& c, uint32_t period = 200);

}  // namespace phys_test
