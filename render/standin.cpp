#include "render/standin.hpp"

#include <cmath>

namespace render {
namespace {

constexpr float kPi = 3.14159265358979f;
constexpr float kDt = 0.045f;  // one executive frame
constexpr int kSubsteps = 6;
constexpr float kGravity = 9.81f;
constexpr float kSphereRadius = 0.04f;
constexpr float kSphereOffset = 0.055f;  // sphere centres from the hand centre along the long axis

struct Key {
  uint32_t frame;
  float x, y, dz;  // dz relative to the wall
};
// The hand enters from the right low over the table, sweeps left through the lower rows, rises, comes
// back over the wall and withdraws to the right.
constexpr Key kKeys[] = {
    {100, 0.40f,  -0.19f, 0.0f  },
    {180, 0.20f,  -0.19f, 0.0f  },
    {300, -0.28f, -0.19f, 0.0f  },
    {360, -0.28f, -0.04f, -0.03f},
    {450, 0.05f,  0.00f,  -0.05f},
    {545, 0.42f,  0.02f,  -0.08f}
};

float hashUnit(uint32_t v) {  // deterministic jitter in [-1, 1]
  v ^= v >> 16;
  v *= 0x7feb352dU;
  v ^= v >> 15;
  v *= 0x846ca68bU;
  v ^= v >> 16;
  return static_cast<float>(v & 0xFFFFu) / 32767.5f - 1.0f;
}

hal::Vec3 handAxis() { return hal::normalized(hal::Vec3{0.7f, 0.15f, 0.7f}); }

}  // namespace

bool scriptedHand(uint32_t frame, uint32_t loop_frames, float wall_z, hal::Vec3* centre) {
  const uint32_t f = loop_frames ? frame % loop_frames : frame;
  constexpr uint32_t n = sizeof kKeys / sizeof kKeys[0];
  if (f < kKeys[0].frame || f > kKeys[n - 1].frame) return false;
  for (uint32_t k = 0; k + 1 < n; ++k) {
    if (f <= kKeys[k + 1].frame) {
      const Key& a = kKeys[k];
      const Key& b = kKeys[k + 1];
      float t = static_cast<float>(f - a.frame) / static_cast<float>(b.frame - a.frame);
      t = t * t * (3 - 2 * t);  // ease in and out
      *centre = {a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), wall_z + a.dz + t * (b.dz - a.dz)};
      return true;
    }
  }
  return false;
}

rt::EyePositions scriptedEyes(uint32_t frame) {
  const float f = static_cast<float>(frame);
  const hal::Vec3 head{0.12f * std::sin(2 * kPi * f / 310.0f), 0.09f + 0.025f * std::sin(2 * kPi * f / 207.0f + 1.0f),
                       -0.62f + 0.05f * std::sin(2 * kPi * f / 155.0f)};
  rt::EyePositions e;
  e.left = head - hal::Vec3{0.032f, 0, 0};
  e.right = head + hal::Vec3{0.032f, 0, 0};
  e.t_ns = static_cast<int64_t>(frame) * 45'000'000;
  e.tracked = 1;
  return e;
}

StandInScene::StandInScene(const StandInConfig& cfg) : cfg_(cfg) { reset(); }

void StandInScene::reset() {
  frame_ = 0;
  hand_frames_ = 0;
  count_ = 0;
  const float s = cfg_.die_size, pitch = s * 1.04f;
  const float x0 = -0.5f * pitch * static_cast<float>(cfg_.columns - 1);
  for (uint32_t r = 0; r < cfg_.rows; ++r) {
    for (uint32_t c = 0; c < cfg_.columns && count_ < kMaxWallDice; ++c) {
      Die& d = dice_[count_++];
      d = Die{};
      d.bx = d.x = x0 + pitch * static_cast<float>(c);
      d.by = d.y = cfg_.table_y + 0.5f * s + s * static_cast<float>(r);
      d.column = static_cast<uint16_t>(c);
      d.row = static_cast<uint16_t>(r);
    }
  }
}

float StandInScene::floorY(const Die& d) const {
  float floor = cfg_.table_y + 0.5f * cfg_.die_size;
  for (uint32_t i = 0; i < count_; ++i) {
    const Die& o = dice_[i];
    if (o.dynamic || o.row >= d.row || std::fabs(o.x - d.x) >= cfg_.die_size) continue;
    floor = std::fmax(floor, o.y + cfg_.die_size);
  }
  return floor;
}

void StandInScene::step(rt::SceneSnapshot* out) {
  const float s = cfg_.die_size;
  hal::Vec3 hand{}, hand_prev{};
  const bool present = scriptedHand(frame_, cfg_.loop_frames, cfg_.wall_z, &hand);
  const bool had = frame_ > 0 && scriptedHand(frame_ - 1, cfg_.loop_frames, cfg_.wall_z, &hand_prev);
  hand_frames_ = present ? hand_frames_ + 1 : 0;
  const hal::Vec3 axis = handAxis();
  const hal::Vec3 spheres[2] = {hand - kSphereOffset * axis, hand + kSphereOffset * axis};
  const hal::Vec3 hand_v = (present && had) ? (1.0f / kDt) * (hand - hand_prev) : hal::Vec3{};

  // The hand strikes dice it overlaps (sphere against the die's box, rotation ignored).
  if (present) {
    for (uint32_t i = 0; i < count_; ++i) {
      Die& d = dice_[i];
      for (const hal::Vec3& c : spheres) {
        const float dx = std::fmax(std::fabs(c.x - d.x) - 0.5f * s, 0.0f);
        const float dy = std::fmax(std::fabs(c.y - d.y) - 0.5f * s, 0.0f);
        const float dz = std::fmax(std::fabs(c.z - cfg_.wall_z) - 0.5f * s, 0.0f);
        if (dx * dx + dy * dy + dz * dz >= kSphereRadius * kSphereRadius) continue;
        const float j = hashUnit(i * 7919u + frame_);
        hal::Vec3 away = hal::normalized(hal::Vec3{d.x - c.x, d.y - c.y, 0});
        d.vx = 1.3f * hand_v.x + 0.5f * away.x;
        d.vy = std::fmax(d.vy, 0.6f + 0.3f * j + 0.3f * away.y);
        d.w = (d.vx > 0 ? -1.0f : 1.0f) * (7.0f + 4.0f * j);
        d.dynamic = true;
      }
    }
  }
  // Dice whose support has gone start to fall.
  for (uint32_t i = 0; i < count_; ++i) {
    Die& d = dice_[i];
    if (!d.dynamic && d.y > floorY(d) + 0.25f * s) {
      d.dynamic = true;
      d.w = 2.0f * hashUnit(i * 104729u + frame_);
    }
  }
  // Integrate.
  const float h = kDt / kSubsteps;
  for (uint32_t i = 0; i < count_; ++i) {
    Die& d = dice_[i];
    if (!d.dynamic) continue;
    for (int k = 0; k < kSubsteps; ++k) {
      d.vy -= kGravity * h;
      d.x += d.vx * h;
      d.y += d.vy * h;
      d.angle += d.w * h;
      const float floor = floorY(d);
      if (d.y <= floor) {
        d.y = floor;
        d.vy = d.vy < 0 ? -0.25f * d.vy : d.vy;
        d.vx *= 0.80f;
        d.w *= 0.6f;
        const float target = 0.5f * kPi * std::round(d.angle / (0.5f * kPi));
        d.angle += 0.25f * (target - d.angle);
      }
      const float edge = 0.55f;
      if (std::fabs(d.x) > edge) {
        d.x = std::copysign(edge, d.x);
        d.vx = -0.3f * d.vx;
      }
    }
  }

  // Publish.
  rt::SceneSnapshot& o = *out;
  o.frame = frame_;
  o.t_capture_ns = static_cast<int64_t>(frame_) * 45'000'000;
  o.t_publish_ns = o.t_capture_ns + 12'000'000;
  o.table_y = cfg_.table_y;
  o.hand = present ? 1 : 0;
  o.track_state =
      !present ? rt::TrackState::NoHand : (hand_frames_ <= 2 ? rt::TrackState::Acquired : rt::TrackState::Tracking);
  o.hand_box = rt::HandBox{};
  o.circle_count = 0;
  o.point_count = 0;
  if (present) {
    rt::HandBox& b = o.hand_box;
    b.centre = hand;
    b.axes[0] = axis;
    b.axes[1] = hal::normalized(hal::cross(hal::Vec3{0, 0, 1}, axis));
    b.axes[2] = hal::cross(b.axes[0], b.axes[1]);
    b.extents = {0.19f, 0.09f, 0.045f};
    for (int k = 0; k < 3; ++k) b.eigenvalues[k] = (b.extents[k] / 6) * (b.extents[k] / 6);
    b.sphere_centres = {spheres[0], spheres[1]};
    b.sphere_radius = kSphereRadius;
    b.points = 240;
    for (const hal::Vec3& c : spheres) {
      const float dz = c.z - cfg_.wall_z;
      if (std::fabs(dz) < kSphereRadius) {
        rt::HandCircle& hc = o.circles[o.circle_count++];
        hc = rt::HandCircle{c.x, c.y, cfg_.wall_z, std::sqrt(kSphereRadius * kSphereRadius - dz * dz), 0, 1};
      }
    }
    // Debug points: an even spread over the hand box's inscribed ellipsoid (golden-angle spiral).
    constexpr uint32_t kPoints = 240;
    for (uint32_t i = 0; i < kPoints; ++i) {
      const float t = (static_cast<float>(i) + 0.5f) / kPoints;
      const float zc = 1 - 2 * t, rr = std::sqrt(1 - zc * zc), ph = 2.39996323f * static_cast<float>(i);
      const hal::Vec3 u{rr * std::cos(ph), rr * std::sin(ph), zc};
      o.points[o.point_count++] = hand + (0.5f * b.extents[0] * u.x) * b.axes[0] +
                                  (0.5f * b.extents[1] * u.y) * b.axes[1] + (0.5f * b.extents[2] * u.z) * b.axes[2];
    }
  }
  o.die_count = count_;
  o.dice_moved = o.dice_fallen = 0;
  for (uint32_t i = 0; i < count_; ++i) {
    const Die& d = dice_[i];
    rt::DieState& ds = o.dice[i];
    ds.x = d.x;
    ds.y = d.y;
    ds.z = cfg_.wall_z;
    ds.angle = d.angle;
    ds.size = s;
    ds.slab = 0;
    const float off_axis = std::fabs(d.angle - 0.5f * kPi * std::round(d.angle / (0.5f * kPi)));
    ds.moved = (std::fabs(d.x - d.bx) > 0.3f * s || std::fabs(d.y - d.by) > 0.3f * s) ? 1 : 0;
    ds.fallen = (d.by - d.y > 0.5f * s || off_axis > 0.3f || std::fabs(d.angle) > 0.7f) ? 1 : 0;
    o.dice_moved += ds.moved;
    o.dice_fallen += ds.fallen;
  }
  o.frame_ms = 11.5f + 1.5f * std::sin(static_cast<float>(frame_) * 0.37f);
  o.deadline_misses = 0;
  ++frame_;
}

}  // namespace render
