// The installer's calibration library: target layout, fingertip, stillness, the rigid fit with known poses
// and noise, and the procedure's every refusal.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "firmware/calib/calibration.hpp"

namespace {

using fw::calib::Fit;
using fw::calib::Procedure;
using fw::calib::Refusal;
using hal::Vec3;

constexpr float kDeg = 3.14159265358979f / 180.0f;

// A camera -> display pose like the kiosk's (a camera above the display looking down behind it), with
// extra rotations (degrees) about x, y, z and position p: R = Rz Ry Rx * tilt * diag(1,-1,1)-like reflection.
hal::Pose makePose(float tilt_deg, float yaw_deg, float roll_deg, Vec3 p) {
  const float a = tilt_deg * kDeg, b = yaw_deg * kDeg, c = roll_deg * kDeg;
  const float rx[3][3] = {
      {1, 0,           0           },
      {0, std::cos(a), -std::sin(a)},
      {0, std::sin(a), std::cos(a) }
  };
  const float ry[3][3] = {
      {std::cos(b),  0, std::sin(b)},
      {0,            1, 0          },
      {-std::sin(b), 0, std::cos(b)}
  };
  const float rz[3][3] = {
      {std::cos(c), -std::sin(c), 0},
      {std::sin(c), std::cos(c),  0},
      {0,           0,            1}
  };
  float t1[3][3] = {}, t2[3][3] = {};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) t1[i][j] += ry[i][k] * rx[k][j];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) t2[i][j] += rz[i][k] * t1[k][j];
  hal::Pose pose;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) pose.r[i][j] = t2[i][j] * (j == 1 ? -1.0f : 1.0f);  // camera y is down
  pose.t = p;
  return pose;
}

hal::Pose inverse(const hal::Pose& p) {
  hal::Pose q;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) q.r[i][j] = p.r[j][i];
  q.t = -1.0f * q.rotate(p.t);
  return q;
}

const hal::Pose kTrue = makePose(57.0f, 2.5f, -1.5f, {0.012f, 0.255f, 0.028f});
const hal::Pose kPrior = makePose(55.0f, 0.0f, 0.0f, {0.0f, 0.24f, 0.04f});

// Targets: a 3x3 grid at two depths behind the display.
uint32_t targets(Vec3* out) {
  fw::calib::LayoutParams lp;
  lp.depth_guide = true;
  return fw::calib::layoutTargets(lp, {out, fw::calib::kMaxTargets});
}

TEST(CalibLayout, GlassGridSpreadsOverTheDisplay) {
  Vec3 t[fw::calib::kMaxTargets];
  fw::calib::LayoutParams lp;
  lp.width_m = 0.6f;
  lp.height_m = 0.4f;
  lp.margin = 0.1f;
  ASSERT_EQ(fw::calib::layoutTargets(lp, t), 9u);
  float xmin = 1, xmax = -1, ymin = 1, ymax = -1;
  for (uint32_t i = 0; i < 9; ++i) {
    EXPECT_EQ(t[i].z, 0.0f);
    xmin = std::min(xmin, t[i].x), xmax = std::max(xmax, t[i].x);
    ymin = std::min(ymin, t[i].y), ymax = std::max(ymax, t[i].y);
  }
  EXPECT_NEAR(xmin, -0.24f, 1e-6f);  // 0.3 * (1 - 2 * 0.1)
  EXPECT_NEAR(xmax, 0.24f, 1e-6f);
  EXPECT_NEAR(ymin, -0.16f, 1e-6f);
  EXPECT_NEAR(ymax, 0.16f, 1e-6f);
  EXPECT_NEAR(t[4].x, 0.0f, 1e-6f);  // the middle one at the centre
  EXPECT_NEAR(t[4].y, 0.0f, 1e-6f);
}

TEST(CalibLayout, DepthGuideGivesTwoDepths) {
  Vec3 t[fw::calib::kMaxTargets];
  fw::calib::LayoutParams lp;
  lp.depth_guide = true;
  lp.depth_near_m = 0.12f;
  lp.depth_far_m = 0.3f;
  ASSERT_EQ(fw::calib::layoutTargets(lp, t), 18u);
  for (uint32_t i = 0; i < 9; ++i) EXPECT_EQ(t[i].z, 0.12f);
  for (uint32_t i = 9; i < 18; ++i) EXPECT_EQ(t[i].z, 0.3f);
}

TEST(CalibLayout, RefusesWhatDoesNotFit) {
  Vec3 t[8];
  fw::calib::LayoutParams lp;
  EXPECT_EQ(fw::calib::layoutTargets(lp, t), 0u);  // 9 > 8
  lp.columns = 1;
  Vec3 u[fw::calib::kMaxTargets];
  EXPECT_EQ(fw::calib::layoutTargets(lp, u), 0u);
  lp.columns = 3;
  lp.width_m = 0;
  EXPECT_EQ(fw::calib::layoutTargets(lp, u), 0u);
}

// ---- The fit ----------------------------------------------------------------------------------------------

struct Pairs {
  Vec3 cam[fw::calib::kMaxTargets];
  Vec3 disp[fw::calib::kMaxTargets];
  uint32_t n = 0;
};

Pairs pairsFor(const hal::Pose& cam_to_disp, float noise_m, uint32_t seed) {
  Pairs p;
  p.n = targets(p.disp);
  const hal::Pose inv = inverse(cam_to_disp);
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, noise_m);
  for (uint32_t i = 0; i < p.n; ++i) p.cam[i] = inv.apply(p.disp[i]) + Vec3{g(rng), g(rng), g(rng)};
  return p;
}

TEST(CalibFit, RecoversAKnownPoseExactly) {
  const Pairs p = pairsFor(kTrue, 0.0f, 1);
  Fit f;
  Refusal r;
  char msg[fw::calib::kMessageChars];
  ASSERT_EQ(fw::calib::fitRigid({p.cam, p.n}, {p.disp, p.n}, {}, f, r, msg), fw::Status::Ok) << msg;
  const fw::calib::PoseDelta d = fw::calib::poseDelta(f.camera_to_display, kTrue);
  EXPECT_LT(d.distance_mm, 0.05f);
  EXPECT_LT(d.angle_deg, 0.01f);
  EXPECT_LT(f.rms_mm, 0.05f);
  EXPECT_EQ(f.pairs, p.n);
  // A reflection, as every camera -> display pose.
  const auto& m = f.camera_to_display.r;
  const float det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                    m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                    m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  EXPECT_NEAR(det, -1.0f, 1e-5f);
}

TEST(CalibFit, NoiseGivesASmallErrorAndAnHonestResidual) {
  // 1.5 mm per axis of measurement noise over 18 targets.
  const Pairs p = pairsFor(kTrue, 0.0015f, 7);
  Fit f;
  Refusal r;
  char msg[fw::calib::kMessageChars];
  ASSERT_EQ(fw::calib::fitRigid({p.cam, p.n}, {p.disp, p.n}, {}, f, r, msg), fw::Status::Ok) << msg;
  const fw::calib::PoseDelta d = fw::calib::poseDelta(f.camera_to_display, kTrue);
  EXPECT_LT(d.distance_mm, 2.0f);
  EXPECT_LT(d.angle_deg, 0.5f);
  // The residual of 3-D noise of sigma 1.5 mm: about sqrt(3) * 1.5 = 2.6 mm, less the fit's 6 degrees of freedom.
  EXPECT_GT(f.rms_mm, 1.5f);
  EXPECT_LT(f.rms_mm, 3.5f);
  EXPECT_GE(f.worst_mm, f.rms_mm);
  EXPECT_NEAR(f.residual_mm[f.worst_index], f.worst_mm, 1e-6f);
}

TEST(CalibFit, PoseDeltaMeasuresAKnownOffset) {
  const hal::Pose a = makePose(55.0f, 0.0f, 0.0f, {0.0f, 0.24f, 0.04f});
  const hal::Pose b = makePose(58.0f, 0.0f, 0.0f, {0.03f, 0.24f, 0.0f});
  const fw::calib::PoseDelta d = fw::calib::poseDelta(b, a);
  EXPECT_NEAR(d.angle_deg, 3.0f, 1e-3f);
  EXPECT_NEAR(d.distance_mm, 50.0f, 1e-3f);
  EXPECT_NEAR(d.translation_mm.x, 30.0f, 1e-3f);
  EXPECT_NEAR(d.translation_mm.z, -40.0f, 1e-3f);
}

TEST(CalibFit, RefusesTooFewPairs) {
  const Pairs p = pairsFor(kTrue, 0.0f, 1);
  Fit f;
  Refusal r;
  char msg[fw::calib::kMessageChars];
  EXPECT_EQ(fw::calib::fitRigid({p.cam, 5}, {p.disp, 5}, {}, f, r, msg), fw::Status::InvalidArg);
  EXPECT_EQ(r, Refusal::TooFewTargets);
  EXPECT_NE(std::strstr(msg, "too few targets: 5 taken, at least 6"), nullptr) << msg;
}

TEST(CalibFit, RefusesTargetsTooCloseTogether) {
  Pairs p;
  p.n = 8;
  const hal::Pose inv = inverse(kTrue);
  for (uint32_t i = 0; i < p.n; ++i) {
    p.disp[i] = {0.01f * float(i % 3), 0.01f * float(i / 3), 0.2f + 0.005f * float(i % 2)};  // a 3 cm patch
    p.cam[i] = inv.apply(p.disp[i]);
  }
  Fit f;
  Refusal r;
  char msg[fw::calib::kMessageChars];
  EXPECT_EQ(fw::calib::fitRigid({p.cam, p.n}, {p.disp, p.n}, {}, f, r, msg), fw::Status::InvalidArg);
  EXPECT_EQ(r, Refusal::TooClose);
  EXPECT_NE(std::strstr(msg, "too close together"), nullptr) << msg;
  EXPECT_NE(std::strstr(msg, "spread the targets"), nullptr) << msg;
}

TEST(CalibFit, RefusesCollinearTargets) {
  Pairs p;
  p.n = 8;
  const hal::Pose inv = inverse(kTrue);
  for (uint32_t i = 0; i < p.n; ++i) {
    p.disp[i] = {-0.2f + 0.05f * float(i), 0.001f * float(i % 2), 0.2f};  // a line, 1 mm wobble
    p.cam[i] = inv.apply(p.disp[i]);
  }
  Fit f;
  Refusal r;
  char msg[fw::calib::kMessageChars];
  EXPECT_EQ(fw::calib::fitRigid({p.cam, p.n}, {p.disp, p.n}, {}, f, r, msg), fw::Status::InvalidArg);
  EXPECT_EQ(r, Refusal::Collinear);
  EXPECT_NE(std::strstr(msg, "one line"), nullptr) << msg;
}

TEST(CalibFit, RefusesCollapsedCameraPoints) {
  // Good targets, but the camera saw the same point for all (a fingertip stuck on the table, say).
  Pairs p = pairsFor(kTrue, 0.0f, 1);
  for (uint32_t i = 0; i < p.n; ++i) p.cam[i] = Vec3{0.0f, 0.1f, 0.4f} + Vec3{0.001f * float(i % 2), 0, 0};
  Fit f;
  Refusal r;
  char msg[fw::calib::kMessageChars];
  EXPECT_EQ(fw::calib::fitRigid({p.cam, p.n}, {p.disp, p.n}, {}, f, r, msg), fw::Status::InvalidArg);
  EXPECT_EQ(r, Refusal::TooClose);
  EXPECT_NE(std::strstr(msg, "fingertip points the camera saw"), nullptr) << msg;
}

// ---- Fingertip and stillness -------------------------------------------------------------------------------

TEST(CalibFingertip, ExtremeAlongTheLongAxisOnTheReachSide) {
  // A "hand": points along x from -0.1 to 0.1 (a forearm and fingers), plus one far point of another label.
  rt::Point cloud[202];
  uint32_t labels[202];
  for (int i = 0; i <= 200; ++i) {
    cloud[i] = {-0.1f + 0.001f * float(i), 0.002f * float(i % 3), 0.4f};
    labels[i] = 0;
  }
  cloud[201] = {0.5f, 0.0f, 0.4f};
  labels[201] = 1;
  rt::HandBox box;
  box.centre = {0, 0, 0.4f};
  box.axes[0] = {-1, 0, 0};  // the sign of the PCA axis is arbitrary: the reach direction decides
  Vec3 tip;
  ASSERT_TRUE(fw::calib::fingertipOf(cloud, labels, 0, box, {1, 0, 0}, 0.0f, 0.0f, tip));
  EXPECT_NEAR(tip.x, 0.1f, 1e-5f);  // the other label's far point is ignored
  ASSERT_TRUE(fw::calib::fingertipOf(cloud, labels, 0, box, {-1, 0, 0.2f}, 0.0f, 0.0f, tip));
  EXPECT_NEAR(tip.x, -0.1f, 1e-5f);
  // A band of 4 mm: the mean of the 5 points from 0.096 to 0.100.
  ASSERT_TRUE(fw::calib::fingertipOf(cloud, labels, 0, box, {1, 0, 0}, 0.0045f, 0.0f, tip));
  EXPECT_NEAR(tip.x, 0.098f, 1e-4f);
  EXPECT_FALSE(fw::calib::fingertipOf(cloud, labels, 7, box, {1, 0, 0}, 0.0f, 0.0f, tip));
}

TEST(CalibFingertip, CorrectsForTheRoundedEndTheCameraSees) {
  // A finger of radius 9 mm ending in a sphere at c, pointing along f, seen from the camera at the origin:
  // the visible extreme along f is on the silhouette, c + r u (u: f made perpendicular to the ray).
  const float r = 0.009f;
  const Vec3 c{0.02f, 0.1f, 0.4f};
  const Vec3 f = hal::normalized({0.0f, -0.5f, 1.0f});
  const Vec3 d = hal::normalized(c);
  const Vec3 u = hal::normalized(f - hal::dot(f, d) * d);
  rt::Point cloud[41];
  for (int i = 0; i < 40; ++i) cloud[i] = c - (0.004f * float(i + 1)) * f;  // the finger's body behind the end
  cloud[40] = c + r * u;
  rt::HandBox box;
  box.centre = c - 0.08f * f;
  box.axes[0] = f;
  Vec3 tip;
  ASSERT_TRUE(fw::calib::fingertipOf(cloud, nullptr, 0, box, f, 0.0f, 0.0f, tip));
  const Vec3 truth = c + r * f;
  EXPECT_GT(hal::norm(tip - truth), 0.003f);  // uncorrected: the silhouette point, millimetres short
  ASSERT_TRUE(fw::calib::fingertipOf(cloud, nullptr, 0, box, f, 0.0f, r, tip));
  EXPECT_LT(hal::norm(tip - truth), 0.0005f);
}

// A finger of radius r pointing along f, its end a sphere at c, as a camera at the origin sees it (the visible
// side of the cap and of the cylinder behind it, on a grid of rays), a shorter neighbouring finger 19 mm to the
// side, a few flying pixels beyond the tip, and depth noise.
struct FingerCloud {
  rt::Point pts[4000];
  uint32_t n = 0;
  void add(Vec3 p) {
    if (n < 4000) pts[n++] = p;
  }
};
void addFinger(FingerCloud& fc, Vec3 c, Vec3 f, float r, float length, std::mt19937& rng, float sigma) {
  std::normal_distribution<float> g(0.0f, sigma);
  Vec3 s = hal::normalized(hal::cross(f, {0, 0, 1}));
  for (float along = -length; along <= r; along += 0.0015f)
    for (float across = -r; across <= r; across += 0.0015f)
      for (float up = -r; up <= r; up += 0.0015f) {
        // Sample the capsule's surface and keep the points that face the camera.
        Vec3 q, nrm;
        if (along <= 0) {
          if (std::fabs(across * across + up * up - r * r) > 0.0022f * r) continue;
          nrm = hal::normalized(across * s + up * hal::cross(f, s));
          q = c + along * f + r * nrm;
        } else {
          const float rr = along * along + across * across + up * up;
          if (std::fabs(rr - r * r) > 0.0022f * r) continue;
          nrm = hal::normalized(along * f + across * s + up * hal::cross(f, s));
          q = c + r * nrm;
        }
        if (hal::dot(nrm, q) >= 0) continue;      // facing away from the camera
        fc.add(q + g(rng) * hal::normalized(q));  // depth noise along the ray
      }
}

TEST(CalibFingertip, TheCapFitFindsTheTipThatTheExtremePointMisses) {
  const float r = 0.009f;
  const Vec3 c{0.01f, 0.05f, 0.32f};
  const Vec3 f = hal::normalized({0.0f, -0.85f, 0.53f});  // the hand reaches away and down, as in the kiosk
  const Vec3 truth = c + r * f;
  std::mt19937 rng(7);
  FingerCloud fc;
  addFinger(fc, c, f, r, 0.05f, rng, 0.0015f);
  const Vec3 side = hal::normalized(hal::cross(f, {0, 0, 1}));
  addFinger(fc, c + 0.019f * side - 0.006f * f, f, r, 0.05f, rng, 0.0015f);
  for (int k = 1; k <= 2; ++k) fc.add(truth + (0.01f * float(k)) * hal::normalized(truth));  // flying pixels
  ASSERT_GT(fc.n, 200u);
  rt::HandBox box;
  box.centre = c - 0.1f * f;
  box.axes[0] = -1.0f * f;  // either sign: the reach decides
  Vec3 tip;
  ASSERT_TRUE(fw::calib::fingertipOf({fc.pts, fc.n}, nullptr, 0, box, f, 0.0f, 0.0f, tip));
  const float extreme_err = hal::norm(tip - truth);
  fw::calib::FingertipParams fp;
  fp.finger_radius_m = r;
  fp.band_m = r;
  uint32_t used = 0;
  ASSERT_TRUE(fw::calib::fingertipCap({fc.pts, fc.n}, nullptr, 0, box, f, fp, tip, &used));
  const float cap_err = hal::norm(tip - truth);
  EXPECT_GT(extreme_err, 0.004f);  // the extreme single point: a flying pixel, centimetres off
  EXPECT_LT(cap_err, 0.0015f) << "cap fit " << cap_err * 1e3f << " mm, extreme point " << extreme_err * 1e3f << " mm";
  EXPECT_GE(used, 20u);
  // Too few points: no fingertip.
  EXPECT_FALSE(fw::calib::fingertipCap({fc.pts, 3}, nullptr, 0, box, f, fp, tip));
}

TEST(CalibStillness, TakesAHeldPointAfterTheHoldTime) {
  fw::calib::StillnessDetector s(0.01f, 1'000'000'000, 8);
  using E = fw::calib::StillnessDetector::Event;
  const int64_t dt = 45'000'000;
  EXPECT_EQ(s.add(0, {0, 0, 0.4f}), E::Started);
  int64_t t = dt;
  int still_at = -1;
  for (int i = 1; i < 40 && still_at < 0; ++i, t += dt) {
    const float j = (i % 2 ? 0.003f : -0.003f);
    if (s.add(t, {j, 0, 0.4f}) == E::Still) still_at = i;
  }
  EXPECT_EQ(still_at, 23);  // 1 s / 45 ms = 22.2: the 23rd period after the start
  EXPECT_NEAR(s.mean().z, 0.4f, 1e-6f);
  EXPECT_LT(std::fabs(s.mean().x), 0.0002f);
}

TEST(CalibStillness, AMoveStartsTheHoldOver) {
  fw::calib::StillnessDetector s(0.01f, 1'000'000'000, 8);
  using E = fw::calib::StillnessDetector::Event;
  EXPECT_EQ(s.add(0, {0, 0, 0.4f}), E::Started);
  EXPECT_EQ(s.add(500'000'000, {0.002f, 0, 0.4f}), E::None);
  EXPECT_EQ(s.add(900'000'000, {0.03f, 0, 0.4f}), E::Moved);
  EXPECT_EQ(s.samples(), 1u);
  EXPECT_EQ(s.add(1'100'000'000, {0.03f, 0, 0.4f}), E::None);  // 1.1 s after the start, 0.2 s after the move
  EXPECT_NEAR(s.progress(1'400'000'000), 0.5f, 1e-6f);
}

TEST(CalibStillness, NeedsTheMinimumOfSamples) {
  fw::calib::StillnessDetector s(0.01f, 1'000'000'000, 8);
  using E = fw::calib::StillnessDetector::Event;
  EXPECT_EQ(s.add(0, {0, 0, 0.4f}), E::Started);
  EXPECT_EQ(s.add(2'000'000'000, {0, 0, 0.4f}), E::None);  // held long enough, but only 2 samples
}

TEST(CalibStillness, DropsASingleStraySampleWithoutEndingTheHold) {
  fw::calib::StillnessDetector s(0.01f, 1'000'000'000, 3, 1);  // one stray allowed
  using E = fw::calib::StillnessDetector::Event;
  EXPECT_EQ(s.add(0, {0, 0, 0.4f}), E::Started);
  EXPECT_EQ(s.add(100'000'000, {0.001f, 0, 0.4f}), E::None);
  EXPECT_EQ(s.add(200'000'000, {0.025f, 0, 0.4f}), E::None);  // another finger's end: dropped
  EXPECT_EQ(s.samples(), 2u);
  EXPECT_EQ(s.add(300'000'000, {-0.001f, 0, 0.4f}), E::None);
  EXPECT_EQ(s.add(1'000'000'000, {0, 0, 0.4f}), E::Still);
  EXPECT_LT(std::fabs(s.mean().x), 1e-6f);  // the stray is not in the mean
  // Two strays in a row are a move; the hold starts over from the second.
  s.reset();
  EXPECT_EQ(s.add(0, {0, 0, 0.4f}), E::Started);
  EXPECT_EQ(s.add(100'000'000, {0, 0, 0.4f}), E::None);
  EXPECT_EQ(s.add(200'000'000, {0.03f, 0, 0.4f}), E::None);
  EXPECT_EQ(s.add(300'000'000, {0.03f, 0, 0.4f}), E::Moved);
  EXPECT_EQ(s.samples(), 1u);
  // Without strays allowed the first one is a move.
  fw::calib::StillnessDetector strict(0.01f, 1'000'000'000, 3);
  EXPECT_EQ(strict.add(0, {0, 0, 0.4f}), E::Started);
  EXPECT_EQ(strict.add(100'000'000, {0, 0, 0.4f}), E::None);
  EXPECT_EQ(strict.add(200'000'000, {0.03f, 0, 0.4f}), E::Moved);
}

// ---- The procedure -------------------------------------------------------------------------------------------

struct DriveResult {
  Procedure::Event last = Procedure::Event::None;
  int64_t t = 0;
  uint32_t retakes_seen = 0;
  uint32_t lost_seen = 0;
  uint32_t moved_seen = 0;
  uint32_t far_seen = 0;
};

constexpr int64_t kDt = 45'000'000;

// Feeds frames until the procedure finishes (or max_frames): `tipOf(target, take, frame)` gives the fingertip
// (hand present when it returns true).
template <typename F>
DriveResult drive(Procedure& pr, F tipOf, uint32_t max_frames = 20000) {
  DriveResult r;
  uint32_t takes[fw::calib::kMaxTargets] = {};
  uint32_t frame_in_target = 0, cur = pr.current();
  for (uint32_t f = 0; f < max_frames && !pr.finished(); ++f, r.t += kDt) {
    if (pr.current() != cur) cur = pr.current(), frame_in_target = 0;
    Vec3 tip{};
    const bool hand = tipOf(cur, takes[cur], frame_in_target++, tip);
    r.last = pr.feed(r.t, hand, tip);
    if (r.last == Procedure::Event::Taken || r.last == Procedure::Event::Retake || r.last == Procedure::Event::Done)
      ++takes[pr.lastTaken()];
    if (r.last == Procedure::Event::Retake) ++r.retakes_seen, frame_in_target = 0, cur = pr.current();
    if (r.last == Procedure::Event::Lost) ++r.lost_seen;
    if (r.last == Procedure::Event::Moved) ++r.moved_seen;
    if (r.last == Procedure::Event::FarFromTarget) ++r.far_seen;
  }
  return r;
}

struct Sensor {
  hal::Pose inv = inverse(kTrue);
  std::mt19937 rng{3};
  std::normal_distribution<float> g{0.0f, 0.0015f};
  Vec3 noisy(Vec3 disp) { return inv.apply(disp) + Vec3{g(rng), g(rng), g(rng)}; }
};

TEST(CalibProcedure, RecoversTheTruePoseFromNoisyHolds) {
  Vec3 t[fw::calib::kMaxTargets];
  const uint32_t n = targets(t);
  Procedure pr({}, {t, n}, kPrior);
  ASSERT_EQ(pr.checkLayout(), fw::Status::Ok);
  Sensor s;
  // 10 frames of approach (no hand), then the fingertip held with 1.5 mm noise per frame.
  const DriveResult r = drive(pr, [&](uint32_t i, uint32_t, uint32_t k, Vec3& tip) {
    if (k < 10) return false;
    tip = s.noisy(pr.target(i));
    return true;
  });
  ASSERT_EQ(r.last, Procedure::Event::Done) << pr.message();
  EXPECT_EQ(pr.takenCount(), n);
  EXPECT_EQ(r.retakes_seen, 0u);
  const fw::calib::PoseDelta d = fw::calib::poseDelta(pr.fit().camera_to_display, kTrue);
  EXPECT_LT(d.distance_mm, 1.0f);
  EXPECT_LT(d.angle_deg, 0.2f);
  EXPECT_LT(pr.fit().rms_mm, 1.5f);  // 23 samples averaged per target
  // And the prior was off by a few cm and degrees.
  const fw::calib::PoseDelta prior = fw::calib::poseDelta(kPrior, kTrue);
  EXPECT_GT(prior.distance_mm, 15.0f);
  EXPECT_GT(prior.angle_deg, 2.0f);
}

TEST(CalibProcedure, AsksAgainForAnOutlierAndThenSucceeds) {
  Vec3 t[fw::calib::kMaxTargets];
  const uint32_t n = targets(t);
  Procedure pr({}, {t, n}, kPrior);
  Sensor s;
  // Target 5's first take is 3 cm off (the installer touched the wrong mark).
  const DriveResult r = drive(pr, [&](uint32_t i, uint32_t take, uint32_t, Vec3& tip) {
    tip = s.noisy(pr.target(i) + (i == 4 && take == 0 ? Vec3{0.03f, 0, 0} : Vec3{}));
    return true;
  });
  ASSERT_EQ(r.last, Procedure::Event::Done) << pr.message();
  EXPECT_EQ(r.retakes_seen, 1u);
  EXPECT_EQ(pr.retakes(), 1u);
  const fw::calib::PoseDelta d = fw::calib::poseDelta(pr.fit().camera_to_display, kTrue);
  EXPECT_LT(d.distance_mm, 1.0f);
  EXPECT_LT(d.angle_deg, 0.2f);
}

TEST(CalibProcedure, RefusesWhenTheResidualStaysTooLarge) {
  Vec3 t[fw::calib::kMaxTargets];
  const uint32_t n = targets(t);
  Procedure pr({}, {t, n}, kPrior);
  Sensor s;
  // Target 3 is always 3 cm off (a depth guide mark in the wrong place).
  const DriveResult r = drive(pr, [&](uint32_t i, uint32_t, uint32_t, Vec3& tip) {
    tip = s.noisy(pr.target(i) + (i == 2 ? Vec3{0, 0.03f, 0} : Vec3{}));
    return true;
  });
  ASSERT_EQ(r.last, Procedure::Event::Refused);
  EXPECT_EQ(pr.refusal(), Refusal::ResidualTooLarge);
  EXPECT_EQ(r.retakes_seen, 3u);
  EXPECT_NE(std::strstr(pr.message(), "residual stays too large after 3 retakes"), nullptr) << pr.message();
  EXPECT_NE(std::strstr(pr.message(), "at target 3"), nullptr) << pr.message();
  EXPECT_NE(std::strstr(pr.message(), "rigidly mounted"), nullptr) << pr.message();
}

TEST(CalibProcedure, RefusesWhenTheHandIsLostDuringHolds) {
  Vec3 t[fw::calib::kMaxTargets];
  const uint32_t n = targets(t);
  Procedure pr({}, {t, n}, kPrior);
  Sensor s;
  // At target 2 the hand is seen for 10 frames, then gone for 20, over and over.
  const DriveResult r = drive(pr, [&](uint32_t i, uint32_t, uint32_t k, Vec3& tip) {
    tip = s.noisy(pr.target(i));
    return i != 1 || k % 30 < 10;
  });
  ASSERT_EQ(r.last, Procedure::Event::Refused);
  EXPECT_EQ(pr.refusal(), Refusal::HandLost);
  EXPECT_EQ(pr.current(), 1u);
  EXPECT_EQ(r.lost_seen, 3u);  // the fourth loss refuses
  EXPECT_NE(std::strstr(pr.message(), "hand lost during target 2, 4 times"), nullptr) << pr.message();
  EXPECT_NE(std::strstr(pr.message(), "in the camera's view"), nullptr) << pr.message();
}

TEST(CalibProcedure, RefusesWhenNoHandComes) {
  Vec3 t[fw::calib::kMaxTargets];
  const uint32_t n = targets(t);
  Procedure pr({}, {t, n}, kPrior);
  const DriveResult r = drive(pr, [&](uint32_t, uint32_t, uint32_t, Vec3&) { return false; });
  ASSERT_EQ(r.last, Procedure::Event::Refused);
  EXPECT_EQ(pr.refusal(), Refusal::HandLost);
  EXPECT_NEAR(double(r.t) * 1e-9, 20.0, 0.1);  // the target timeout
  EXPECT_NE(std::strstr(pr.message(), "hand lost at target 1"), nullptr) << pr.message();
}

TEST(CalibProcedure, RefusesWhenTheHandKeepsMoving) {
  Vec3 t[fw::calib::kMaxTargets];
  const uint32_t n = targets(t);
  Procedure pr({}, {t, n}, kPrior);
  Sensor s;
  // At target 1 the fingertip circles 2 cm around the target, one turn per 10 frames.
  const DriveResult r = drive(pr, [&](uint32_t i, uint32_t, uint32_t k, Vec3& tip) {
    const float a = 0.628f * float(k);
    tip = s.noisy(pr.target(i) + Vec3{0.02f * std::cos(a), 0.02f * std::sin(a), 0});
    return true;
  });
  ASSERT_EQ(r.last, Procedure::Event::Refused);
  EXPECT_EQ(pr.refusal(), Refusal::HandMoved);
  EXPECT_GT(r.moved_seen, 50u);
  EXPECT_NE(std::strstr(pr.message(), "kept moving at target 1"), nullptr) << pr.message();
  EXPECT_NE(std::strstr(pr.message(), "hold it still"), nullptr) << pr.message();
}

TEST(CalibProcedure, DoesNotTakeAHoldFarFromTheTarget) {
  Vec3 t[fw::calib::kMaxTargets];
  const uint32_t n = targets(t);
  Procedure pr({}, {t, n}, kPrior);
  Sensor s;
  // The hand rests 25 cm to the side of target 1.
  const DriveResult r = drive(pr, [&](uint32_t i, uint32_t, uint32_t, Vec3& tip) {
    tip = s.noisy(pr.target(i) + Vec3{0.25f, 0, 0});
    return true;
  });
  ASSERT_EQ(r.last, Procedure::Event::Refused);
  EXPECT_EQ(pr.refusal(), Refusal::HandMoved);
  EXPECT_GT(r.far_seen, 5u);
  EXPECT_EQ(pr.takenCount(), 0u);
  EXPECT_NE(std::strstr(pr.message(), "from where the configured pose puts target 1"), nullptr) << pr.message();
}

TEST(CalibProcedure, ChecksTheLayout) {
  Vec3 t[fw::calib::kMaxTargets];
  const uint32_t n = targets(t);
  {
    Procedure pr({}, {t, 4}, kPrior);
    EXPECT_EQ(pr.checkLayout(), fw::Status::InvalidArg);
    EXPECT_EQ(pr.refusal(), Refusal::TooFewTargets);
    EXPECT_NE(std::strstr(pr.message(), "the layout has 4, at least 6"), nullptr) << pr.message();
  }
  {
    fw::calib::LayoutParams lp;
    lp.width_m = 0.06f;
    lp.height_m = 0.04f;
    Vec3 u[fw::calib::kMaxTargets];
    const uint32_t m = fw::calib::layoutTargets(lp, u);
    Procedure pr({}, {u, m}, kPrior);
    EXPECT_EQ(pr.checkLayout(), fw::Status::InvalidArg);
    EXPECT_EQ(pr.refusal(), Refusal::TooClose);
    EXPECT_NE(std::strstr(pr.message(), "too close together"), nullptr) << pr.message();
  }
  {
    Vec3 line[8];
    for (int i = 0; i < 8; ++i) line[i] = {-0.2f + 0.05f * float(i), 0.0f, 0.2f};
    Procedure pr({}, line, kPrior);
    EXPECT_EQ(pr.checkLayout(), fw::Status::InvalidArg);
    EXPECT_EQ(pr.refusal(), Refusal::Collinear);
    EXPECT_NE(std::strstr(pr.message(), "two rows and two columns"), nullptr) << pr.message();
  }
  Procedure ok({}, {t, n}, kPrior);
  EXPECT_EQ(ok.checkLayout(), fw::Status::Ok);
}

}  // namespace
