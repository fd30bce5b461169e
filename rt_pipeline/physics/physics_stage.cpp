#include "rt_pipeline/physics/physics_stage.hpp"

#include <box2d/box2d.h>

#include <cmath>
#include <cstring>
#include <new>

#include "firmware/base/fw_assert.hpp"
#include "rt_pipeline/physics/box2d_arena.hpp"

namespace rt::phys {
namespace {

constexpr float S = kUnitsPerMetre;
static_assert(sizeof(b2World) <= 112u << 10, "world storage too small for this Box2D");

// Skin Box2D keeps around a polygon (units): stacked dice rest this far apart, so the wall is built so.
constexpr float kSkin = b2_polygonRadius;

struct CircleInput {
  bool hand = false;   // a hand is reported this frame
  float x = 0, y = 0;  // sphere centre in the slab's plane, metres
  float radius = 0;    // cross-section radius, metres (0: the sphere misses the slab)
};

uint64_t fnv(uint64_t h, const void* p, size_t n) {
  const unsigned char* c = static_cast<const unsigned char*>(p);
  for (size_t i = 0; i < n; ++i) {
    h ^= c[i];
    h *= 0x100000001b3ull;
  }
  return h;
}
uint64_t fnvF(uint64_t h, float v) {
  uint32_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  return fnv(h, &bits, sizeof bits);
}

bool finite3(hal::Vec3 v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// The hand box is usable when finite and within a room-sized volume.
bool plausible(const rt::HandBox& b) {
  for (const hal::Vec3& c : b.sphere_centres) {
    if (!finite3(c) || std::fabs(c.x) > 10.0f || std::fabs(c.y) > 10.0f || std::fabs(c.z) > 10.0f) return false;
  }
  return std::isfinite(b.sphere_radius) && b.sphere_radius > 0.0f && b.sphere_radius <= 1.0f;
}

// Radius of the sphere's largest cross-section with the slab |z - slab_z| <= half_depth.
float crossSection(hal::Vec3 c, float r, float slab_z, float half_depth) {
  const float dz = std::fabs(c.z - slab_z) - half_depth;
  if (dz <= 0.0f) return r;
  if (dz >= r) return 0.0f;
  return std::sqrt(r * r - dz * dz);
}

void setCircleRadius(b2Body* b, float radius_m) {
  b2Fixture* f = b->GetFixtureList();
  FW_ASSERT(f && f->GetType() == b2Shape::e_circle);
  static_cast<b2CircleShape*>(f->GetShape())->m_radius = radius_m * S;
}

}  // namespace

const char* rebuildReasonName(RebuildReason r) {
  switch (r) {
    case RebuildReason::Init: return "init";
    case RebuildReason::Idle: return "idle";
    case RebuildReason::Command: return "command";
    case RebuildReason::ArenaExhausted: return "arena_exhausted";
  }
  return "?";
}

PhysicsStage::PhysicsStage() = default;
PhysicsStage::~PhysicsStage() { destroyWorlds(); }

void PhysicsStage::destroyWorlds() {
  for (b2World*& w : worlds_) {
    if (w) w->~b2World();  // frees every body, fixture, contact and pool back to the arena
    w = nullptr;
  }
  for (auto& slab : circle_bodies_) slab.fill(nullptr);
  die_bodies_.fill(nullptr);
  die_count_ = 0;
}

fw::Status PhysicsStage::buildWorlds() {
  destroyWorlds();
  const float size = cfg_.die_size_m * S, half = 0.5f * size;
  const float table_top = cfg_.table_y * S;
  const float table_half = cfg_.table_half_width_m * S;
  const float floor_y = (cfg_.table_y - cfg_.floor_drop_m) * S;
  uint32_t d = 0;
  for (uint32_t s = 0; s < cfg_.slab_count; ++s) {
    const SlabConfig& sc = cfg_.slabs[s];
    b2World* w = new (world_storage_[s]) b2World(b2Vec2(0.0f, -cfg_.gravity_mps2 * S));
    worlds_[s] = w;
    w->SetAllowSleeping(cfg_.allow_sleep);
    w->SetWarmStarting(true);
    w->SetContinuousPhysics(true);
    w->SetSubStepping(false);

    // The table (a thick slab, so that nothing pressed into it passes through) and the floor.
    b2BodyDef sd;
    b2Body* ground = w->CreateBody(&sd);
    b2PolygonShape box;
    box.SetAsBox(table_half, 0.5f * S, b2Vec2(0.0f, table_top - kSkin - 0.5f * S), 0.0f);
    b2FixtureDef gf;
    gf.shape = &box;
    gf.friction = cfg_.friction;
    ground->CreateFixture(&gf);
    box.SetAsBox(table_half + 2.0f * S, 0.5f * S, b2Vec2(0.0f, floor_y - kSkin - 0.5f * S), 0.0f);
    ground->CreateFixture(&gf);

    // The wall: columns x rows dice resting on the table and on each other (skins touching).
    b2PolygonShape die;
    die.SetAsBox(half, half);
    b2FixtureDef df;
    df.shape = &die;
    df.density = cfg_.density / (S * S);  // kg per square metre over square units
    df.friction = cfg_.friction;
    df.restitution = cfg_.restitution;
    const float pitch_x = size + cfg_.die_gap_m * S, pitch_y = size + 2.0f * kSkin;
    for (uint32_t row = 0; row < sc.rows; ++row) {
      for (uint32_t col = 0; col < sc.columns; ++col) {
        b2BodyDef bd;
        bd.type = b2_dynamicBody;
        bd.position.Set(sc.x_centre * S + (float(col) - 0.5f * float(sc.columns - 1)) * pitch_x,
                        table_top + kSkin + half + float(row) * pitch_y);
        b2Body* b = w->CreateBody(&bd);
        b->CreateFixture(&df);
        die_bodies_[d] = b;
        DieState& ds = dice_[d];
        ds = DieState{};
        ds.x = bd.position.x / S;
        ds.y = bd.position.y / S;
        ds.z = sc.z;
        ds.size = cfg_.die_size_m;
        ds.slab = uint16_t(s);
        build_x_[d] = ds.x;
        build_y_[d] = ds.y;
        ++d;
      }
    }

    // The hand circles: kinematic, disabled (no broad-phase proxy, no contacts) until engaged.
    for (uint32_t k = 0; k < kCirclesPerSlab; ++k) {
      b2BodyDef cd;
      cd.type = b2_kinematicBody;
      cd.enabled = false;
      cd.position.Set(0.0f, floor_y - 1.0f * S);
      b2Body* cb = w->CreateBody(&cd);
      b2CircleShape circle;
      circle.m_radius = cfg_.engage_radius_m * S;
      b2FixtureDef cf;
      cf.shape = &circle;
      cf.friction = cfg_.friction;
      cb->CreateFixture(&cf);
      circle_bodies_[s][k] = cb;
      tracks_[s][k] = CircleTrack{};
    }
  }
  die_count_ = d;
  moved_ = fallen_ = 0;
  frames_since_rebuild_ = 0;
  idle_frames_ = 0;
  return Box2dArena::exhausted() ? fw::Status::NoSpace : fw::Status::Ok;
}

fw::Status PhysicsStage::init(const PhysicsConfig& c, fw::ErrorText* what) {
  ready_ = false;
  FW_TRY(validate(c, what));
  cfg_ = c;
  counters_ = PhysicsCounters{};
  rebuild_requested_ = false;
  destroyWorlds();
  Box2dArena::setLimit(cfg_.arena_bytes);
  Box2dArena::clearExhausted();
  Box2dArena::resetHighWater();
  auto noSpace = [&](const char* w) {
    destroyWorlds();
    Box2dArena::clearExhausted();
    return fw::fail(what, fw::Status::NoSpace, "%s", w);
  };
  if (buildWorlds() != fw::Status::Ok) return noSpace("arena_bytes: the walls do not fit the arena limit");

  // Warm-up: a large circle sweeps each wall from one side to the other and back at two heights, so that
  // Box2D's contact pools, trees and solver scratch grow to their high-water mark now, not mid-show.
  const uint32_t n = cfg_.warmup_frames;
  for (uint32_t f = 0; f < n; ++f) {
    const float u = float(f) / float(n > 1 ? n - 1 : 1);  // 0..1
    const float sweep = u < 0.5f ? 2.0f * u : 2.0f - 2.0f * u;
    for (uint32_t s = 0; s < cfg_.slab_count; ++s) {
      const SlabConfig& sc = cfg_.slabs[s];
      const float wall_half = 0.5f * sc.columns * (cfg_.die_size_m + cfg_.die_gap_m);
      const float height = sc.rows * cfg_.die_size_m;
      CircleTrack& t = tracks_[s][0];
      b2Body* b = circle_bodies_[s][0];
      const float r = 1.5f * cfg_.die_size_m;
      const float tx = sc.x_centre + (sweep * 2.0f - 1.0f) * (wall_half + 2.0f * r);
      const float ty = cfg_.table_y + (u < 0.5f ? 0.35f : 0.7f) * height;
      if (!t.active) {
        b->SetEnabled(true);
        b->SetTransform(b2Vec2(tx * S, ty * S), 0.0f);
        setCircleRadius(b, r);
        t.active = true;
        t.radius = r;
      }
      const b2Vec2 p = b->GetPosition();
      b2Vec2 v((tx * S - p.x) / cfg_.frame_dt_s, (ty * S - p.y) / cfg_.frame_dt_s);
      const float vmax = cfg_.max_hand_speed_mps * S;
      if (v.Length() > vmax) v *= vmax / v.Length();
      b->SetLinearVelocity(v);
    }
    solve();
    const uint32_t contacts = contactCount();
    if (contacts > counters_.warmup_contacts) counters_.warmup_contacts = contacts;
    if (Box2dArena::exhausted()) return noSpace("arena_bytes: the warm-up sweep needs more than the arena limit");
  }
  if (buildWorlds() != fw::Status::Ok) return noSpace("arena_bytes: the walls do not fit the arena limit");
  const ArenaStats st = Box2dArena::stats();
  counters_.arena_high_water = st.high_water;
  counters_.arena_limit = st.limit;
  arena_allocs_at_init_ = st.allocs;
  heap_fallbacks_at_init_ = st.heap_fallbacks;
  updateFates();
  ready_ = true;
  return fw::Status::Ok;
}

void PhysicsStage::rebuild(RebuildReason why) {
  switch (why) {
    case RebuildReason::Idle: ++counters_.rebuilds_idle; break;
    case RebuildReason::Command: ++counters_.rebuilds_command; break;
    case RebuildReason::ArenaExhausted: break;  // counted by the caller
    case RebuildReason::Init: break;
  }
  // The walls fitted the arena at init, so after the worlds are destroyed they fit again, unless the
  // limit was lowered since; then the build is served from the reserve and step() reports it.
  (void)buildWorlds();
  updateFates();
}

void PhysicsStage::couple(const rt::FrameResult& r) {
  const bool hand = r.hand && plausible(r.box_display);
  const float half_depth = 0.5f * cfg_.die_size_m;
  const float vmax = cfg_.max_hand_speed_mps * S;
  for (uint32_t s = 0; s < cfg_.slab_count; ++s) {
    for (uint32_t k = 0; k < kCirclesPerSlab; ++k) {
      CircleInput in;
      in.hand = hand;
      if (hand) {
        const hal::Vec3 c = r.box_display.sphere_centres[k];
        in.x = c.x;
        in.y = c.y;
        in.radius = crossSection(c, r.box_display.sphere_radius, cfg_.slabs[s].z, half_depth);
      }
      CircleTrack& t = tracks_[s][k];
      b2Body* b = circle_bodies_[s][k];
      if (!t.active) {
        t.above = (in.hand && in.radius >= cfg_.engage_radius_m) ? uint16_t(t.above + 1) : uint16_t(0);
        if (t.above < cfg_.engage_frames) continue;
        // Engage: the circle appears where the hand enters the slab (along z), at its cross-section.
        b->SetEnabled(true);
        b->SetTransform(b2Vec2(in.x * S, in.y * S), 0.0f);
        b->SetLinearVelocity(b2Vec2(0.0f, 0.0f));
        setCircleRadius(b, in.radius);
        t = CircleTrack{};
        t.active = true;
        t.radius = in.radius;
        t.x = in.x;
        t.y = in.y;
        ++counters_.engagements;
        continue;
      }
      t.below = (!in.hand || in.radius < cfg_.release_radius_m) ? uint16_t(t.below + 1) : uint16_t(0);
      if (t.below >= cfg_.release_frames) {
        b->SetLinearVelocity(b2Vec2(0.0f, 0.0f));
        b->SetEnabled(false);
        t = CircleTrack{};
        ++counters_.releases;
        continue;
      }
      if (!in.hand) {  // hold still while the track may come back
        b->SetLinearVelocity(b2Vec2(0.0f, 0.0f));
        continue;
      }
      // Follow: the velocity that reaches the target at the end of the frame, at most vmax.
      const float rad = in.radius > cfg_.release_radius_m ? in.radius : cfg_.release_radius_m;
      if (rad != t.radius) setCircleRadius(b, rad);
      t.radius = rad;
      const b2Vec2 p = b->GetPosition();
      b2Vec2 v((in.x * S - p.x) / cfg_.frame_dt_s, (in.y * S - p.y) / cfg_.frame_dt_s);
      const float speed = v.Length();
      if (speed > vmax) {
        v *= vmax / speed;
        ++counters_.speed_clamped;
      }
      b->SetLinearVelocity(v);
    }
  }
}

void PhysicsStage::solve() {
  const float dt = cfg_.frame_dt_s / float(cfg_.substeps);
  for (uint32_t s = 0; s < cfg_.slab_count; ++s) {
    for (uint32_t i = 0; i < cfg_.substeps; ++i)
      worlds_[s]->Step(dt, int32(cfg_.velocity_iterations), int32(cfg_.position_iterations));
    for (uint32_t k = 0; k < kCirclesPerSlab; ++k) {
      CircleTrack& t = tracks_[s][k];
      if (!t.active) continue;
      const b2Vec2 p = circle_bodies_[s][k]->GetPosition();
      t.x = p.x / S;
      t.y = p.y / S;
    }
  }
}

void PhysicsStage::updateFates() {
  uint32_t moved = 0, fallen = 0;
  const float moved_d = cfg_.moved_fraction * cfg_.die_size_m;
  const float drop = cfg_.fallen_drop_fraction * cfg_.die_size_m;
  for (uint32_t i = 0; i < die_count_; ++i) {
    const b2Body* b = die_bodies_[i];
    DieState& d = dice_[i];
    const b2Vec2 p = b->GetPosition();
    d.x = p.x / S;
    d.y = p.y / S;
    d.angle = b->GetAngle();
    const float dx = d.x - build_x_[i], dy = d.y - build_y_[i];
    const float turn = std::fabs(d.angle);
    if (dx * dx + dy * dy > moved_d * moved_d || turn > cfg_.moved_angle_rad) d.moved = 1;
    if (turn > cfg_.fallen_angle_rad || d.y < build_y_[i] - drop) d.fallen = d.moved = 1;
    moved += d.moved;
    fallen += d.fallen;
  }
  moved_ = moved;
  fallen_ = fallen;
}

fw::Status PhysicsStage::step(const rt::FrameResult& r) {
  if (!ready_) return fw::Status::NotReady;
  if (rebuild_requested_) {
    rebuild_requested_ = false;
    rebuild(RebuildReason::Command);
  }
  const bool hand = r.hand && plausible(r.box_display);
  if (r.hand && !hand) ++counters_.bad_input;
  idle_frames_ = hand ? 0 : idle_frames_ + 1;
  if (cfg_.rebuild_idle_s > 0.0f && moved_ > 0 && float(idle_frames_) * cfg_.frame_dt_s >= cfg_.rebuild_idle_s) {
    bool any_active = false;
    for (uint32_t s = 0; s < cfg_.slab_count; ++s)
      for (const CircleTrack& t : tracks_[s]) any_active |= t.active;
    if (!any_active) rebuild(RebuildReason::Idle);
  }
  couple(r);
  solve();
  updateFates();
  ++counters_.frames;
  ++frames_since_rebuild_;
  const uint32_t contacts = contactCount();
  if (contacts > counters_.max_contacts) counters_.max_contacts = contacts;
  const ArenaStats st = Box2dArena::stats();
  counters_.arena_high_water = st.high_water;
  counters_.heap_fallbacks = st.heap_fallbacks - heap_fallbacks_at_init_;
  counters_.arena_allocs_after_init = st.allocs - arena_allocs_at_init_;
  if (Box2dArena::exhausted()) {
    // Past the limit (served from the reserve, or by malloc when that was spent too): reset the scene so
    // the pools shrink back to what the walls need, and report it.
    ++counters_.arena_exhausted;
    Box2dArena::clearExhausted();
    rebuild(RebuildReason::ArenaExhausted);
    Box2dArena::clearExhausted();
    return fw::Status::NoSpace;
  }
  return fw::Status::Ok;
}

uint32_t PhysicsStage::contactCount() const {
  uint32_t n = 0;
  for (uint32_t s = 0; s < cfg_.slab_count; ++s)
    if (worlds_[s]) n += uint32_t(worlds_[s]->GetContactCount());
  return n;
}

void PhysicsStage::fill(rt::SceneSnapshot& s) const {
  s.table_y = cfg_.table_y;
  s.die_count = die_count_;
  for (uint32_t i = 0; i < die_count_; ++i) s.dice[i] = dice_[i];
  uint32_t c = 0;
  for (uint32_t sl = 0; sl < cfg_.slab_count; ++sl) {
    for (uint32_t k = 0; k < kCirclesPerSlab; ++k) {
      const CircleTrack& t = tracks_[sl][k];
      rt::HandCircle& h = s.circles[c++];
      h = rt::HandCircle{};
      h.x = t.x;
      h.y = t.y;
      h.z = cfg_.slabs[sl].z;
      h.radius = t.radius;
      h.slab = uint16_t(sl);
      h.active = t.active;
    }
  }
  s.circle_count = c;
  s.dice_moved = moved_;
  s.dice_fallen = fallen_;
}

uint64_t PhysicsStage::stateHash() const {
  uint64_t h = 0xcbf29ce484222325ull;
  for (uint32_t i = 0; i < die_count_; ++i) {
    const b2Body* b = die_bodies_[i];
    const b2Vec2 p = b->GetPosition(), v = b->GetLinearVelocity();
    h = fnvF(h, p.x);
    h = fnvF(h, p.y);
    h = fnvF(h, b->GetAngle());
    h = fnvF(h, v.x);
    h = fnvF(h, v.y);
    h = fnvF(h, b->GetAngularVelocity());
    const uint8_t flags = uint8_t(b->IsAwake()) | uint8_t(dice_[i].moved << 1) | uint8_t(dice_[i].fallen << 2);
    h = fnv(h, &flags, 1);
  }
  for (uint32_t s = 0; s < cfg_.slab_count; ++s) {
    for (const CircleTrack& t : tracks_[s]) {
      const uint8_t a = t.active;
      h = fnv(h, &a, 1);
      h = fnvF(h, t.x);
      h = fnvF(h, t.y);
      h = fnvF(h, t.radius);
    }
  }
  return h;
}

}  // namespace rt::phys
