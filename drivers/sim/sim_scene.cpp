#include "drivers/sim/sim_scene.hpp"

#include <algorithm>
#include <cmath>

namespace drv::sim {
namespace {

using hal::Vec3;

// Camera axes in display coordinates: x right, y (image down) = down and toward the viewer, z = optical axis,
// down and away from the viewer. With the tilt both R and its inverse are the same symmetric matrix.
// Literals rather than std::cos at static-initialisation time, so that a SimTofCamera constructed at namespace
// scope in another translation unit never sees them zero.
constexpr float kCosT = cfg::kDefaultCameraCosT;
constexpr float kSinT = cfg::kDefaultCameraSinT;

Vec3 camToDispDir(Vec3 d) { return {d.x, -kCosT * d.y - kSinT * d.z, -kSinT * d.y + kCosT * d.z}; }
Vec3 dispToCamDir(Vec3 d) { return camToDispDir(d); }  // R is symmetric and orthogonal: R^-1 = R^T = R
Vec3 dispToCamPoint(Vec3 p) { return dispToCamDir(p - kCameraInDisplay); }

// ---- Script ---------------------------------------------------------------------------------------------
struct Key {
  uint32_t frame;
  Vec3 wrist;  // display coordinates
  float yaw_deg, pitch_deg, roll_deg;
  const char* phase;  // name of the segment that starts at this key
};

// Out of view: the hand rests in front of the display (z < 0), which the camera cannot see.
constexpr Vec3 kRest{0.04f, -0.06f, -0.34f};
// About 0.3 m from the camera (palm centre), the middle of the interaction space.
constexpr Vec3 kCentre{0.00f, -0.02f, 0.20f};
// Lifted toward the camera: palm centre about 0.2 m from it.
constexpr Vec3 kClose{0.00f, 0.06f, 0.12f};

constexpr Key kKeys[] = {
    {0,                 kRest,                   0,   6,  0,   "absent"  },
    {70,                kRest,                   0,   6,  0,   "approach"},
    {130,               kCentre,                 0,   8,  0,   "sweep"   },
    {175,               {-0.13f, -0.02f, 0.22f}, -12, 8,  0,   "sweep"   },
    {265,               {0.13f, 0.00f, 0.22f},   12,  8,  0,   "sweep"   },
    {310,               {0.00f, -0.01f, 0.21f},  0,   8,  0,   "rotate"  },
    {355,               {0.00f, -0.01f, 0.21f},  20,  8,  70,  "rotate"  },
    {420,               {0.00f, -0.01f, 0.21f},  -20, 8,  -50, "rotate"  },
    {455,               {0.00f, -0.01f, 0.21f},  0,   8,  0,   "approach"},
    {480,               kClose,                  0,   14, 0,   "pause"   },
    {520,               kClose,                  0,   14, 0,   "withdraw"},
    {575,               kRest,                   0,   6,  0,   "absent"  },
    {kScriptLoopFrames, kRest,                   0,   6,  0,   "absent"  },
};
constexpr int kNumKeys = sizeof(kKeys) / sizeof(kKeys[0]);
static_assert(kKeys[kNumKeys - 1].frame == kScriptLoopFrames, "the script must end at its loop length");
static_assert(kKeys[1].frame >= 60, "the first absent spell must cover background learning (50 frames)");

int segmentOf(uint32_t f) {
  int k = 0;
  for (int i = 0; i + 1 < kNumKeys; ++i) {  // bounded by the key count
    if (f >= kKeys[i].frame) k = i;
  }
  return k;
}

constexpr float kDeg = 3.14159265358979f / 180.0f;
constexpr float kNearZ = 0.02f;  // spheres closer than this to the camera plane get the whole image

// ---- Screen-space bounds ----------------------------------------------------------------------------------
struct FloatRect {
  float u0, v0, u1, v1;
  bool full;
};

// Conservative image bounds of a sphere wholly in front of the camera: the x/z (and y/z) range of a sphere is
// the range over the disk it projects to in the xz (yz) plane, whose angular half-width is asin(r / rho).
FloatRect sphereBounds(Vec3 c, float r) {
  FloatRect fr{0, 0, 0, 0, false};
  if (c.z - r < kNearZ) {
    fr.full = true;
    return fr;
  }
  const float rho_x = std::sqrt(c.x * c.x + c.z * c.z);
  const float rho_y = std::sqrt(c.y * c.y + c.z * c.z);
  const float ax = std::atan2(c.x, c.z), dx = std::asin(r / rho_x);
  const float ay = std::atan2(c.y, c.z), dy = std::asin(r / rho_y);
  fr.u0 = kFx * std::tan(ax - dx) + kCx;
  fr.u1 = kFx * std::tan(ax + dx) + kCx;
  fr.v0 = kFy * std::tan(ay - dy) + kCy;
  fr.v1 = kFy * std::tan(ay + dy) + kCy;
  return fr;
}

PixelRect toPixelRect(const FloatRect& fr) {
  PixelRect pr;
  if (fr.full) {
    pr.u0 = 0;
    pr.v0 = 0;
    pr.u1 = cfg::kTofWidth - 1;
    pr.v1 = cfg::kTofHeight - 1;
    return pr;
  }
  // One pixel of margin covers the sub-ray offsets (+-0.25 px) and rounding.
  const float u0 = std::floor(fr.u0) - 1.0f, u1 = std::ceil(fr.u1) + 1.0f;
  const float v0 = std::floor(fr.v0) - 1.0f, v1 = std::ceil(fr.v1) + 1.0f;
  if (u1 < 0 || v1 < 0 || u0 > cfg::kTofWidth - 1 || v0 > cfg::kTofHeight - 1) return pr;  // empty
  pr.u0 = static_cast<int16_t>(std::max(u0, 0.0f));
  pr.v0 = static_cast<int16_t>(std::max(v0, 0.0f));
  pr.u1 = static_cast<int16_t>(std::min(u1, static_cast<float>(cfg::kTofWidth - 1)));
  pr.v1 = static_cast<int16_t>(std::min(v1, static_cast<float>(cfg::kTofHeight - 1)));
  return pr;
}

// Inward unit normals of the view frustum's planes (through the camera centre), with a pixel of margin.
struct Frustum {
  Vec3 n[5];
};
Frustum makeFrustum() {
  const float kl = (-1.0f - kCx) / kFx, kr = (cfg::kTofWidth - kCx) / kFx;
  const float kt = (-1.0f - kCy) / kFy, kb = (cfg::kTofHeight - kCy) / kFy;
  Frustum f;
  f.n[0] = hal::normalized({1, 0, -kl});
  f.n[1] = hal::normalized({-1, 0, kr});
  f.n[2] = hal::normalized({0, 1, -kt});
  f.n[3] = hal::normalized({0, -1, kb});
  f.n[4] = {0, 0, 1};
  return f;
}
// A capsule (the hull of its two end spheres) is out of view when both ends lie outside the same plane.
bool capsuleCulled(Vec3 a, Vec3 b, float r) {
  static const Frustum kFrustum = makeFrustum();  // local static: built on first use, no init-order issue
  for (const Vec3& n : kFrustum.n) {
    if (hal::dot(n, a) < -r && hal::dot(n, b) < -r) return true;
  }
  return false;
}

PixelRect capsuleRect(Vec3 a, Vec3 b, float r) {
  if (capsuleCulled(a, b, r)) return PixelRect{};
  const FloatRect ra = sphereBounds(a, r), rb = sphereBounds(b, r);
  FloatRect u{std::min(ra.u0, rb.u0), std::min(ra.v0, rb.v0), std::max(ra.u1, rb.u1), std::max(ra.v1, rb.v1),
              ra.full || rb.full};
  return toPixelRect(u);
}

PixelRect unite(const PixelRect& a, const PixelRect& b) {
  if (a.empty()) return b;
  if (b.empty()) return a;
  PixelRect r;
  r.u0 = std::min(a.u0, b.u0);
  r.v0 = std::min(a.v0, b.v0);
  r.u1 = std::max(a.u1, b.u1);
  r.v1 = std::max(a.v1, b.v1);
  return r;
}

// Rotates unit vector `v` by angle `ang` toward the unit vector `w` (perpendicular to v).
Vec3 turn(Vec3 v, Vec3 w, float ang) { return std::cos(ang) * v + std::sin(ang) * w; }

// Hand frame in display coordinates: f along the forearm, s to the right (little finger, right hand, palm
// down), n out of the palm (down); then rolled about f.
void handFrame(const HandPose& pose, Vec3& f, Vec3& s, Vec3& n) {
  f = {std::sin(pose.yaw_rad) * std::cos(pose.pitch_rad), std::sin(pose.pitch_rad),
       std::cos(pose.yaw_rad) * std::cos(pose.pitch_rad)};
  const Vec3 s0 = hal::normalized({f.z, 0.0f, -f.x});
  const Vec3 up{0, 1, 0};
  const Vec3 n0 = -1.0f * hal::normalized(up - hal::dot(up, f) * f);
  const float cr = std::cos(pose.roll_rad), sr = std::sin(pose.roll_rad);
  s = cr * s0 + sr * n0;
  n = cr * n0 - sr * s0;
}

// Fingers: base on the palm's distal edge (index..little), spread about f, slightly curled toward n.
struct Finger {
  float s_off, spread, len, r;
  uint8_t id;
};
constexpr Finger kFingers[4] = {
    {-0.027f, -0.10f, 0.070f, 0.0090f, kSurfIndex },
    {-0.009f, 0.00f,  0.078f, 0.0095f, kSurfMiddle},
    {0.009f,  0.09f,  0.072f, 0.0090f, kSurfRing  },
    {0.026f,  0.20f,  0.058f, 0.0080f, kSurfLittle}
};
constexpr float kCurl = 0.15f;
// A finger's capsule ends (display coordinates) for a hand frame and wrist.
void fingerEnds(const Finger& fg, Vec3 w, Vec3 f, Vec3 s, Vec3 n, Vec3& base, Vec3& end) {
  const Vec3 palm = w + 0.045f * f;
  base = palm + 0.036f * f + fg.s_off * s;
  const Vec3 dir = hal::normalized(turn(hal::normalized(turn(f, s, fg.spread)), n, kCurl));
  end = base + fg.len * dir;
}

}  // namespace

hal::TofIntrinsics kioskIntrinsics() { return {kFx, kFy, kCx, kCy}; }

hal::Pose kioskCameraToDisplay() { return cfg::defaultCameraToDisplay(); }

hal::Pose kioskDisplayToCamera() {
  hal::Pose p = kioskCameraToDisplay();  // same rotation (symmetric), translation -R t
  p.t = -1.0f * dispToCamDir(kCameraInDisplay);
  return p;
}

BackgroundHit castBackground(Vec3 dir) {
  const Vec3 d = camToDispDir(dir);
  const Vec3 o = kCameraInDisplay;
  BackgroundHit best;
  float best_s = kMaxRangeM;
  if (d.y < -1e-6f) {  // table top, normal +y; it ends at the back board's plane
    const float s = (kTableY - o.y) / d.y;
    const Vec3 p = o + s * d;
    if (s > 0 && s <= best_s && p.z <= kWallZ && std::fabs(p.x) <= 1.0f) {
      best_s = s;
      best = {s, -d.y, kSurfTable};
    }
  }
  if (d.z > 1e-6f) {  // back board, normal -z
    const float s = (kWallZ - o.z) / d.z;
    const Vec3 p = o + s * d;
    if (s > 0 && s <= best_s && std::fabs(p.x) <= kWallHalfWidth && p.y >= kTableY && p.y <= kWallTopY) {
      best_s = s;
      best = {s, d.z, kSurfWall};
    }
  }
  return best;
}

HandPose scriptedHandPose(uint32_t frame_index) {
  const uint32_t f = frame_index % kScriptLoopFrames;
  const int k = segmentOf(f);
  const Key& k0 = kKeys[k];
  const Key& k1 = kKeys[k + 1];
  const float s = static_cast<float>(f - k0.frame) / static_cast<float>(k1.frame - k0.frame);
  const float w = s * s * (3.0f - 2.0f * s);  // cubic ease: zero velocity at every key
  HandPose p;
  p.wrist = k0.wrist + w * (k1.wrist - k0.wrist);
  p.yaw_rad = (k0.yaw_deg + w * (k1.yaw_deg - k0.yaw_deg)) * kDeg;
  p.pitch_rad = (k0.pitch_deg + w * (k1.pitch_deg - k0.pitch_deg)) * kDeg;
  p.roll_rad = (k0.roll_deg + w * (k1.roll_deg - k0.roll_deg)) * kDeg;
  return p;
}

Vec3 fingertipInDisplay(const HandPose& pose) {
  Vec3 f, s, n, base, end;
  handFrame(pose, f, s, n);
  fingerEnds(kFingers[1], pose.wrist, f, s, n, base, end);
  return end + kFingers[1].r * f;  // the capsule's cap is a sphere: its extreme along f
}

HandPose placeFingertip(const HandPose& orient, Vec3 tip) {
  HandPose p = orient;
  p.wrist = {0, 0, 0};
  p.wrist = tip - fingertipInDisplay(p);  // the tip is rigid in the hand frame: shift the wrist
  return p;
}

const char* scriptPhaseName(uint32_t frame_index) { return kKeys[segmentOf(frame_index % kScriptLoopFrames)].phase; }

// ---- Hand model -----------------------------------------------------------------------------------------------

void HandModel::setCapsule(int i, Vec3 a, Vec3 b, float r, uint8_t id) {
  Capsule& c = caps_[i];
  c.a = a;
  c.b = b;
  c.ba = b - a;
  c.r = r;
  c.baba = hal::dot(c.ba, c.ba);
  // With the ray origin fixed at the camera centre, the quadratic's constant term is per capsule, not per ray.
  const float baoa = -hal::dot(c.ba, a);
  c.oaoa_minus_rr_baba = c.baba * hal::dot(a, a) - baoa * baoa - r * r * c.baba;
  c.id = id;
  c.rect = capsuleRect(a, b, r);
}

void HandModel::build(const HandPose& pose) {
  Vec3 f, s, n;
  handFrame(pose, f, s, n);
  const Vec3 w = pose.wrist;
  const Vec3 palm = w + 0.045f * f;
  const Vec3 elbow = w - 0.27f * f;

  // Capsules in camera coordinates.
  const Vec3 thumb_base = palm - 0.025f * f - 0.030f * s;
  const Vec3 thumb_dir = hal::normalized(turn(hal::normalized(turn(f, -1.0f * s, 0.9f)), n, 0.35f));
  setCapsule(0, dispToCamPoint(thumb_base), dispToCamPoint(thumb_base + 0.060f * thumb_dir), 0.0100f, kSurfThumb);
  for (int i = 0; i < 4; ++i) {
    Vec3 base, end;
    fingerEnds(kFingers[i], w, f, s, n, base, end);
    setCapsule(1 + i, dispToCamPoint(base), dispToCamPoint(end), kFingers[i].r, kFingers[i].id);
  }
  setCapsule(5, dispToCamPoint(w - 0.025f * f), dispToCamPoint(w + 0.010f * f), 0.024f, kSurfWrist);
  setCapsule(6, dispToCamPoint(elbow), dispToCamPoint(w - 0.030f * f), 0.030f, kSurfForearm);

  // Palm ellipsoid: semi-axes 4.5 cm along f, 4.2 cm along s, 1.25 cm along n (9 x 8.4 x 2.5 cm).
  palm_c_ = dispToCamPoint(palm);
  const Vec3 ef = dispToCamDir(f), es = dispToCamDir(s), en = dispToCamDir(n);
  palm_e_[0] = (1.0f / 0.045f) * ef;
  palm_e_[1] = (1.0f / 0.042f) * es;
  palm_e_[2] = (1.0f / 0.0125f) * en;
  palm_oc_ = {-hal::dot(palm_c_, palm_e_[0]), -hal::dot(palm_c_, palm_e_[1]), -hal::dot(palm_c_, palm_e_[2])};
  palm_occ_ = hal::dot(palm_oc_, palm_oc_) - 1.0f;
  palm_rect_ = capsuleRect(palm_c_, palm_c_, 0.045f);

  bounds_ = palm_rect_;
  for (const Capsule& c : caps_) bounds_ = unite(bounds_, c.rect);

  wrist_ = dispToCamPoint(w);
  elbow_ = dispToCamPoint(elbow);
  axis_ = ef;
  palm_n_ = en;
}

bool HandModel::hitCapsule(const Capsule& c, Vec3 d, float& t, float& cos_inc) {
  // Ray o + t d with o = 0 against the capsule a..b (after Inigo Quilez's capIntersect).
  const float bard = hal::dot(c.ba, d);
  const float rdoa = -hal::dot(d, c.a);
  const float baoa = -hal::dot(c.ba, c.a);
  const float qa = c.baba - bard * bard;
  const float qb = c.baba * rdoa - baoa * bard;
  const float h = qb * qb - qa * c.oaoa_minus_rr_baba;
  if (h < 0) return false;  // misses the infinite cylinder, so the caps too
  Vec3 centre{};
  if (qa > 1e-10f) {
    const float tb = (-qb - std::sqrt(h)) / qa;
    const float y = baoa + tb * bard;
    if (y > 0 && y < c.baba) {
      if (tb <= 0) return false;
      const Vec3 p = tb * d;
      const Vec3 nrm = (1.0f / c.r) * (p - c.a - (y / c.baba) * c.ba);
      t = tb;
      cos_inc = -hal::dot(nrm, d);
      return true;
    }
    centre = y <= 0 ? c.a : c.b;
  } else {
    // Looking straight down the axis: the nearer cap is the one seen.
    centre = hal::dot(c.a, c.a) < hal::dot(c.b, c.b) ? c.a : c.b;
  }
  const float bc = -hal::dot(d, centre);
  const float cc = hal::dot(centre, centre) - c.r * c.r;
  const float hc = bc * bc - cc;
  if (hc <= 0) return false;
  const float tc = -bc - std::sqrt(hc);
  if (tc <= 0) return false;
  const Vec3 nrm = (1.0f / c.r) * (tc * d - centre);
  t = tc;
  cos_inc = -hal::dot(nrm, d);
  return true;
}

bool HandModel::hitPalm(Vec3 d, float& t, float& cos_inc) const {
  const Vec3 rd{hal::dot(d, palm_e_[0]), hal::dot(d, palm_e_[1]), hal::dot(d, palm_e_[2])};
  const float qa = hal::dot(rd, rd);
  const float qb = hal::dot(palm_oc_, rd);
  const float h = qb * qb - qa * palm_occ_;
  if (h < 0) return false;
  const float tp = (-qb - std::sqrt(h)) / qa;
  if (tp <= 0) return false;
  const Vec3 q = palm_oc_ + tp * rd;  // hit point in the scaled frame (on the unit sphere)
  const Vec3 nrm = hal::normalized(q.x * palm_e_[0] + q.y * palm_e_[1] + q.z * palm_e_[2]);
  t = tp;
  cos_inc = -hal::dot(nrm, d);
  return true;
}

bool HandModel::intersect(Vec3 dir, int u, int v, HandHit& hit) const {
  bool any = false;
  float best = 1e30f;
  float t = 0, ci = 0;
  if (palm_rect_.contains(u, v) && hitPalm(dir, t, ci) && t < best) {
    best = t;
    hit = {t, ci, kSurfPalm};
    any = true;
  }
  for (const Capsule& c : caps_) {
    if (c.rect.contains(u, v) && hitCapsule(c, dir, t, ci) && t < best) {
      best = t;
      hit = {t, ci, c.id};
      any = true;
    }
  }
  if (any) hit.cos_incidence = std::clamp(hit.cos_incidence, 0.0f, 1.0f);
  return any;
}

}  // namespace drv::sim
