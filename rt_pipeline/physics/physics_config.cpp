#include "rt_pipeline/physics/physics_config.hpp"

#include <cmath>

namespace rt::phys {

uint32_t diceOf(const PhysicsConfig& c) {
  uint32_t n = 0;
  const uint32_t slabs = c.slab_count < kMaxSlabs ? c.slab_count : kMaxSlabs;
  for (uint32_t s = 0; s < slabs; ++s) n += uint32_t{c.slabs[s].columns} * c.slabs[s].rows;
  return n;
}

fw::Status validate(const PhysicsConfig& c, fw::ErrorText* what) {
  auto bad = [&](const char* w) { return fw::fail(what, fw::Status::InvalidArg, "%s", w); };
  auto in = [](float v, float lo, float hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  if (c.slab_count < 1 || c.slab_count > kMaxSlabs) return bad("slab_count: 1..4");
  if (!in(c.die_size_m, 0.01f, 0.2f)) return bad("die_size_m: 0.01..0.2");
  if (!in(c.die_gap_m, 0.0f, c.die_size_m)) return bad("die_gap_m: 0..die_size_m");
  if (!in(c.density, 0.1f, 10000.0f)) return bad("density: 0.1..10000");
  if (!in(c.friction, 0.0f, 2.0f)) return bad("friction: 0..2");
  if (!in(c.restitution, 0.0f, 1.0f)) return bad("restitution: 0..1");
  if (!in(c.table_y, -2.0f, 2.0f)) return bad("table_y: -2..2");
  if (!in(c.table_half_width_m, 0.1f, 5.0f)) return bad("table_half_width_m: 0.1..5");
  if (!in(c.floor_drop_m, 0.1f, 5.0f)) return bad("floor_drop_m: 0.1..5");
  if (!in(c.gravity_mps2, 0.0f, 50.0f)) return bad("gravity_mps2: 0..50");
  if (!in(c.frame_dt_s, 0.001f, 0.1f)) return bad("frame_dt_s: 0.001..0.1");
  if (c.substeps < 1 || c.substeps > 16) return bad("substeps: 1..16");
  if (c.velocity_iterations < 1 || c.velocity_iterations > 50) return bad("velocity_iterations: 1..50");
  if (c.position_iterations < 1 || c.position_iterations > 50) return bad("position_iterations: 1..50");
  if (!in(c.engage_radius_m, 0.001f, 0.3f)) return bad("engage_radius_m: 0.001..0.3");
  if (!in(c.release_radius_m, 0.0f, c.engage_radius_m) || c.release_radius_m >= c.engage_radius_m)
    return bad("release_radius_m: 0..engage_radius_m (strictly less)");
  if (c.engage_frames < 1 || c.engage_frames > 100) return bad("engage_frames: 1..100");
  if (c.release_frames < 1 || c.release_frames > 100) return bad("release_frames: 1..100");
  if (!in(c.max_hand_speed_mps, 0.05f, 20.0f)) return bad("max_hand_speed_mps: 0.05..20");
  if (c.max_hand_speed_mps * c.frame_dt_s / float(c.substeps) > c.die_size_m)
    return bad("max_hand_speed_mps: at most die_size_m * substeps / frame_dt_s (one die edge per Box2D step)");
  if (!in(c.moved_fraction, 0.01f, 10.0f)) return bad("moved_fraction: 0.01..10");
  if (!in(c.moved_angle_rad, 0.01f, 3.14f)) return bad("moved_angle_rad: 0.01..3.14");
  if (!in(c.fallen_angle_rad, c.moved_angle_rad, 3.14f)) return bad("fallen_angle_rad: moved_angle_rad..3.14");
  if (!in(c.fallen_drop_fraction, 0.05f, 10.0f)) return bad("fallen_drop_fraction: 0.05..10");
  if (!(c.rebuild_idle_s == 0.0f || in(c.rebuild_idle_s, 0.1f, 3600.0f))) return bad("rebuild_idle_s: 0 or 0.1..3600");
  if (c.warmup_frames > 5000) return bad("warmup_frames: 0..5000");
  if (c.arena_bytes < 4096 || c.arena_bytes > kArenaBytes) return bad("arena_bytes: 4096..2097152");
  for (uint32_t s = 0; s < c.slab_count; ++s) {
    const SlabConfig& w = c.slabs[s];
    if (!in(w.z, 0.0f, 3.0f)) return bad("slab z: 0..3 (behind the display)");
    if (w.columns < 1 || w.columns > 64 || w.rows < 1 || w.rows > 64) return bad("slab columns, rows: 1..64");
    const float half = 0.5f * (w.columns * (c.die_size_m + c.die_gap_m));
    if (!std::isfinite(w.x_centre) || std::fabs(w.x_centre) + half > c.table_half_width_m)
      return bad("slab x_centre: the wall must stand on the table (|x_centre| + width/2 <= table_half_width_m)");
  }
  if (diceOf(c) > rt::kMaxDice) return bad("dice: at most 256 over all slabs (columns * rows)");
  return fw::Status::Ok;
}

}  // namespace rt::phys
