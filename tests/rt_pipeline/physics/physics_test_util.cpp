#include "tests/rt_pipeline/physics/physics_test_util.hpp"

namespace phys_test {
namespace {
float smooth(float u) {
  u = u < 0 ? 0 : (u > 1 ? 1 : u);
  return u * u * (3.0f - 2.0f * u);
}
}  // namespace

rt::FrameResult noHand(uint32_t seq) {
  rt::FrameResult r;
  r.seq = seq;
  return r;
}

rt::FrameResult handAt(hal::Vec3 tip, float radius, uint32_t seq) {
  rt::FrameResult r;
  r.seq = seq;
  r.detected = r.hand = true;
  r.state = rt::TrackState::Tracking;
  r.box_display.sphere_centres[0] = tip;
  r.box_display.sphere_centres[1] = {tip.x, tip.y, 0.0f};
  r.box_display.sphere_radius = radius;
  r.box_display.centre = 0.5f * (tip + r.box_display.sphere_centres[1]);
  return r;
}

rt::FrameResult scripted(uint32_t f, const rt::phys::PhysicsConfig& c) {
  const rt::phys::SlabConfig& s = c.slabs[0];
  const float top = c.table_y + s.rows * c.die_size_m;
  const float y = top + 0.5f * c.die_size_m;  // grazing the top rows
  const float z_out = s.z - 0.25f;
  if (f < 10 || f >= kScriptHandEnd) return noHand(f);
  if (f < 40) return handAt({kScriptX0, y, z_out + smooth(float(f - 10) / 30.0f) * (s.z - z_out)}, kScriptRadius, f);
  if (f < kScriptSweepEnd)
    return handAt({kScriptX0 + smooth(float(f - 40) / 70.0f) * (kScriptX1 - kScriptX0), y, s.z}, kScriptRadius, f);
  return handAt({kScriptX1, y, s.z - smooth(float(f - kScriptSweepEnd) / 30.0f) * (s.z - z_out)}, kScriptRadius, f);
}

rt::FrameResult sweep(uint32_t f, const rt::phys::PhysicsConfig& c, uint32_t period) {
  const rt::phys::SlabConfig& s = c.slabs[0];
  const float half = 0.5f * s.columns * (c.die_size_m + c.die_gap_m);
  const float u = float(f % period) / float(period);
  const float x = s.x_centre - half + 2.0f * half * (u < 0.5f ? 2.0f * u : 2.0f - 2.0f * u);
  return handAt({x, c.table_y + 0.5f * s.rows * c.die_size_m, s.z}, kScriptRadius, f);
}

}  // namespace phys_test
