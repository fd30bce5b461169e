// The webcam's pose from head positions at marked stations (firmware/calib/webcam_pose): synthetic face
// boxes from a known webcam pose through the face tracker's own head model (rt::face::headInCamera), with
// the tracker's jitter, a viewer whose face is wider than the model's and a head placed only to about a
// centimetre at each mark; and each refusal with its message.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "drivers/sim/sim_rng.hpp"
#include "firmware/calib/webcam_pose.hpp"
#include "firmware/config/config_file.hpp"
#include "rt_pipeline/face/head_pose.hpp"

namespace {

using fw::calib::WebcamRefusal;

hal::Vec3 inverseApply(const hal::Pose& p, hal::Vec3 d) {
  const hal::Vec3 q{d.x - p.t.x, d.y - p.t.y, d.z - p.t.z};
  return {p.r[0][0] * q.x + p.r[1][0] * q.y + p.r[2][0] * q.z, p.r[0][1] * q.x + p.r[1][1] * q.y + p.r[2][1] * q.z,
          p.r[0][2] * q.x + p.r[1][2] * q.y + p.r[2][2] * q.z};
}

float dist(hal::Vec3 a, hal::Vec3 b) {
  return std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z));
}

float angleDeg(const hal::Pose& a, const hal::Pose& b) {
  double tr = 0;  // trace(Ra Rb^T)
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) tr += double(a.r[i][j]) * double(b.r[i][j]);
  const double c = std::fmax(-1.0, std::fmin(1.0, (tr - 1.0) * 0.5));
  return static_cast<float>(std::acos(c) * 180.0 / 3.14159265358979323846);
}

hal::Pose spec(float x, float y, float z, float rx, float ry, float rz) {
  fw::config::PoseSpec s;
  s.position_m[0] = x, s.position_m[1] = y, s.position_m[2] = z;
  s.rotation_deg[0] = rx, s.rotation_deg[1] = ry, s.rotation_deg[2] = rz;
  return fw::config::poseFromSpec(s);
}

// The configured pose: the file's default (top edge, facing the viewer).
const hal::Pose kConfigured = spec(0.0f, 0.20f, 0.0f, 0.0f, 180.0f, 0.0f);

struct Viewer {
  float face_scale = 1.05f;   //!< the viewer's face / the model's (0.18 m)
  float width_sd_px = 4.0f;   //!< box width jitter: ~14 mm of distance at 0.6 m (README: raw z sd 13.7 mm)
  float centre_sd_px = 1.2f;  //!< box position jitter (raw x/y sd 1.1-1.2 mm)
  float sway_sd_m = 0.003f;   //!< the head is not perfectly still
};

// The tracker's head readings (camera coordinates) for a head at `head` (display coordinates) seen by a
// webcam at `truth`: a face box projected and rounded to pixels, then the tracker's own headInCamera with
// the calibration the kiosk has (`cal`: configured intrinsics and face model).
std::vector<hal::Vec3> readings(const hal::Pose& truth, hal::Vec3 head, uint32_t count, const Viewer& v,
                                drv::sim::SplitMix64& rng, const rt::face::HeadCalibration& cal,
                                const rt::face::WebcamIntrinsics& true_k = {}) {
  std::vector<hal::Vec3> out;
  const rt::face::HeadModel model{};
  for (uint32_t i = 0; i < count; ++i) {
    const hal::Vec3 h{head.x + v.sway_sd_m * rng.gauss(), head.y + v.sway_sd_m * rng.gauss(),
                      head.z + v.sway_sd_m * rng.gauss()};
    const hal::Vec3 c = inverseApply(truth, h);
    const float wf = true_k.fx * model.face_width_m * v.face_scale / c.z + v.width_sd_px * rng.gauss();
    const float u = true_k.fx * c.x / c.z + true_k.cx, vv = true_k.fy * c.y / c.z + true_k.cy;
    rt::face::FaceBox b;
    b.w = b.h = static_cast<int32_t>(std::lround(wf));
    b.x = static_cast<int32_t>(std::lround(u + 0.5f - 0.5f * wf + v.centre_sd_px * rng.gauss()));
    b.y = static_cast<int32_t>(std::lround(vv + 0.5f - model.eye_line * wf + v.centre_sd_px * rng.gauss()));
    const auto r = rt::face::headInCamera(b, cal);
    if (r.ok()) out.push_back(r.value());
  }
  return out;
}

struct Solved {
  fw::Status st = fw::Status::Ok;
  WebcamRefusal why = WebcamRefusal::None;
  fw::calib::WebcamPoseFit fit{};
  char msg[fw::calib::kMessageChars] = {};
};

Solved solve(const std::vector<hal::Vec3>* sets, const hal::Vec3* points, uint32_t n,
             const fw::calib::WebcamPoseParams& p = {}) {
  std::vector<fw::calib::WebcamStation> st(n);
  for (uint32_t i = 0; i < n; ++i) st[i].display_point = points[i], st[i].head_camera = sets[i];
  Solved r;
  r.st = fw::calib::solveWebcamPose(st, kConfigured, p, r.fit, r.why, r.msg);
  return r;
}

rt::face::HeadCalibration configuredCal() {
  rt::face::HeadCalibration cal;
  cal.cam_to_display = kConfigured;
  return cal;
}

TEST(WebcamPose, StationsOnTheAxis) {
  const float d[2] = {0.6f, 1.0f};
  hal::Vec3 pts[3];
  ASSERT_EQ(fw::calib::webcamStationsOnAxis(d, pts), 2u);
  EXPECT_EQ(pts[0].x, 0.0f);
  EXPECT_EQ(pts[0].y, 0.0f);
  EXPECT_FLOAT_EQ(pts[0].z, -0.6f);
  EXPECT_FLOAT_EQ(pts[1].z, -1.0f);
}

// Exact boxes (no jitter, no sway, the head on the marks): the pose and the viewer's face scale come back.
TEST(WebcamPose, ExactReadingsGiveThePoseAndTheFaceScale) {
  const hal::Pose truth = spec(0.03f, 0.23f, -0.01f, 5.0f, 183.0f, 0.0f);
  const hal::Vec3 pts[2] = {
      {0, 0, -0.6f},
      {0, 0, -1.0f}
  };
  Viewer v;
  v.width_sd_px = v.centre_sd_px = v.sway_sd_m = 0;
  drv::sim::SplitMix64 rng(1);
  const auto cal = configuredCal();
  const std::vector<hal::Vec3> sets[2] = {readings(truth, pts[0], 20, v, rng, cal),
                                          readings(truth, pts[1], 20, v, rng, cal)};
  const Solved r = solve(sets, pts, 2);
  ASSERT_EQ(r.st, fw::Status::Ok) << r.msg;
  std::printf("[ figures  ] exact boxes: position error %.1f mm, rotation error %.2f deg, scale %.4f, rms %.1f mm\n",
              dist(r.fit.cam_to_display.t, truth.t) * 1e3, angleDeg(r.fit.cam_to_display, truth), r.fit.scale,
              r.fit.rms_m * 1e3);
  // Only the rounding of the boxes to whole pixels is left (a pixel is 3.6 mm of distance at 0.6 m).
  EXPECT_LT(dist(r.fit.cam_to_display.t, truth.t), 0.005f);
  EXPECT_LT(angleDeg(r.fit.cam_to_display, truth), 0.5f);
  EXPECT_NEAR(r.fit.scale, 1.05f, 0.01f);
  EXPECT_FALSE(r.fit.full_rotation);
  EXPECT_GT(r.fit.turned_deg, 4.0f);  // it did turn from the configured pose (5.8 degrees apart)
  // The configured pose itself is 3.7 cm off: the fit is not just returning it.
  EXPECT_GT(dist(kConfigured.t, truth.t), 0.035f);
}

// The head at each mark as an installer places it: `placement_m` off in x, y and z (alternating signs
// between the stations), plus the tracker's jitter, a face 5 % wider than the model's and the sway.
// Returns the worst position error over noise seeds 1..5 (and the worst rotation error in *worst_deg).
float worstError(const hal::Pose& truth, float near_m, float far_m, float placement_m,
                 const fw::calib::WebcamPoseParams& p, const char* label, float* worst_deg) {
  const hal::Vec3 marks[2] = {
      {0, 0, -near_m},
      {0, 0, -far_m }
  };
  const hal::Vec3 placed[2] = {
      {placement_m,         -placement_m, -near_m + 0.5f * placement_m},
      {-0.7f * placement_m, placement_m,  -far_m - placement_m        }
  };
  const auto cal = configuredCal();
  float worst = 0, worst_a = 0;
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    drv::sim::SplitMix64 rng(seed);
    const Viewer v;
    const std::vector<hal::Vec3> sets[2] = {readings(truth, placed[0], 45, v, rng, cal),
                                            readings(truth, placed[1], 45, v, rng, cal)};
    const Solved r = solve(sets, marks, 2, p);
    EXPECT_EQ(r.st, fw::Status::Ok) << label << " seed " << seed << ": " << r.msg;
    if (r.st != fw::Status::Ok) return 1e9f;
    worst = std::fmax(worst, dist(r.fit.cam_to_display.t, truth.t));
    worst_a = std::fmax(worst_a, angleDeg(r.fit.cam_to_display, truth));
    if (seed == 1)
      std::printf("[ figures  ] %s, seed 1: scale %.3f, rms %.1f mm, worst reading %.1f mm\n", label, r.fit.scale,
                  r.fit.rms_m * 1e3, r.fit.worst_m * 1e3);
  }
  std::printf(
      "[ figures  ] %s: marks %.1f and %.1f m, head placed to %.0f mm: worst over 5 seeds %.1f mm, %.2f deg "
      "(configured %.1f mm, %.2f deg)\n",
      label, near_m, far_m, placement_m * 1e3, worst * 1e3, worst_a, dist(kConfigured.t, truth.t) * 1e3,
      angleDeg(kConfigured, truth));
  if (worst_deg) *worst_deg = worst_a;
  return worst;
}

// The goal: within 3 cm with the tracker's jitter, a wider face, the head placed to 5 mm at the marks and a
// webcam 4 degrees tilted, 3 turned and 1 rolled from the configured pose (the roll about the axis cannot be
// seen from stations on it and stays the configured one).
TEST(WebcamPose, TwoMarksOnTheAxisGiveThePositionToThreeCentimetres) {
  const hal::Pose truth = spec(0.035f, 0.225f, -0.015f, 4.0f, 183.0f, 1.0f);
  float deg = 0;
  EXPECT_LT(worstError(truth, 0.5f, 1.2f, 0.005f, {}, "tilt and yaw fitted", &deg), 0.03f);
  EXPECT_LT(deg, angleDeg(kConfigured, truth));
  // Closer marks, or the head placed only to 1 cm, cost more: each bounded loosely, the figures printed.
  EXPECT_LT(worstError(truth, 0.6f, 1.0f, 0.005f, {}, "tilt and yaw fitted", &deg), 0.04f);
  EXPECT_LT(worstError(truth, 0.5f, 1.2f, 0.010f, {}, "tilt and yaw fitted", &deg), 0.05f);
  EXPECT_LT(worstError(truth, 0.6f, 1.0f, 0.010f, {}, "tilt and yaw fitted", &deg), 0.07f);
}

// A webcam levelled to a degree (as the README asks): keeping the configured rotation and fitting only the
// position and the scale is within 3 cm with the head placed to 5 mm.
TEST(WebcamPose, PositionOnlyWithALevelledWebcam) {
  const hal::Pose truth = spec(0.035f, 0.225f, -0.015f, 1.0f, 180.5f, 0.5f);
  fw::calib::WebcamPoseParams p;
  p.fit_rotation = false;
  EXPECT_LT(worstError(truth, 0.5f, 1.2f, 0.005f, p, "position only", nullptr), 0.03f);
  EXPECT_LT(worstError(truth, 0.6f, 1.0f, 0.010f, p, "position only", nullptr), 0.05f);
  // Not with a webcam 4 degrees off: that is what fitting the tilt is for.
  const hal::Pose tilted = spec(0.035f, 0.225f, -0.015f, 4.0f, 183.0f, 1.0f);
  EXPECT_GT(worstError(tilted, 0.5f, 1.2f, 0.005f, p, "position only, webcam 5 degrees off", nullptr), 0.03f);
}

// A third station off the axis fixes the roll too.
TEST(WebcamPose, ThreeStationsOffOneLineFixTheWholeRotation) {
  const hal::Pose truth = spec(-0.02f, 0.21f, -0.02f, 3.0f, 178.0f, 4.0f);
  const hal::Vec3 marks[3] = {
      {0,    0, -0.6f},
      {0,    0, -1.0f},
      {0.3f, 0, -0.8f}
  };
  const auto cal = configuredCal();
  drv::sim::SplitMix64 rng(7);
  const Viewer v;
  const std::vector<hal::Vec3> sets[3] = {readings(truth, marks[0], 45, v, rng, cal),
                                          readings(truth, marks[1], 45, v, rng, cal),
                                          readings(truth, marks[2], 45, v, rng, cal)};
  const Solved r = solve(sets, marks, 3);
  ASSERT_EQ(r.st, fw::Status::Ok) << r.msg;
  const float e = dist(r.fit.cam_to_display.t, truth.t), a = angleDeg(r.fit.cam_to_display, truth);
  std::printf("[ figures  ] 3 stations: position error %.1f mm, rotation error %.2f deg (configured %.2f)\n", e * 1e3,
              a, angleDeg(kConfigured, truth));
  EXPECT_TRUE(r.fit.full_rotation);
  EXPECT_LT(e, 0.03f);
  EXPECT_LT(a, 2.0f);  // the configured rotation is 5.4 degrees off, the roll 4 of them
}

// ---- Refusals -----------------------------------------------------------------------------------------------
// The refusal cases' common ground: the true webcam pose, the kiosk's calibration, the viewer, one seeded
// random stream shared by every station in the order they are read, and the two marks on the axis.
struct Fixture {
  hal::Pose truth = spec(0.02f, 0.22f, -0.01f, 3.0f, 182.0f, 0.0f);
  rt::face::HeadCalibration cal = configuredCal();
  Viewer v{};
  drv::sim::SplitMix64 rng{3};
  hal::Vec3 marks[2] = {
      {0, 0, -0.6f},
      {0, 0, -1.0f}
  };

  //! `count` head readings of a viewer standing at `head`.
  std::vector<hal::Vec3> at(hal::Vec3 head, uint32_t count) { return readings(truth, head, count, v, rng, cal); }
};

TEST(WebcamPose, RefusesOneStation) {
  Fixture f;
  const std::vector<hal::Vec3> sets[1] = {f.at(f.marks[0], 45)};
  const Solved r = solve(sets, f.marks, 1);  // the first mark only
  EXPECT_EQ(r.st, fw::Status::InvalidArg);
  EXPECT_EQ(r.why, WebcamRefusal::TooFewReadings);
  EXPECT_NE(std::strstr(r.msg, "stand at 2"), nullptr) << r.msg;
}

TEST(WebcamPose, RefusesAStationWithTooFewReadings) {
  Fixture f;
  const std::vector<hal::Vec3> sets[2] = {f.at(f.marks[0], 45), f.at(f.marks[1], 4)};
  const Solved r = solve(sets, f.marks, 2);
  EXPECT_EQ(r.st, fw::Status::InvalidArg);
  EXPECT_EQ(r.why, WebcamRefusal::TooFewReadings);
  EXPECT_NE(std::strstr(r.msg, "station 2: 4 face readings"), nullptr) << r.msg;
}

TEST(WebcamPose, RefusesStationsTooClose) {
  Fixture f;
  const hal::Vec3 marks[2] = {
      {0, 0, -0.6f},
      {0, 0, -0.7f}
  };
  const std::vector<hal::Vec3> sets[2] = {f.at(marks[0], 45), f.at(marks[1], 45)};
  const Solved r = solve(sets, marks, 2);
  EXPECT_EQ(r.st, fw::Status::InvalidArg);
  EXPECT_EQ(r.why, WebcamRefusal::TooClose);
  EXPECT_NE(std::strstr(r.msg, "0.10 m apart"), nullptr) << r.msg;
  // The same readings are accepted with a lower limit: it is the separation that refused them.
  fw::calib::WebcamPoseParams p;
  p.min_separation_m = 0.05f;
  p.max_rms_m = 1.0f;
  EXPECT_NE(solve(sets, marks, 2, p).why, WebcamRefusal::TooClose);
}

TEST(WebcamPose, RefusesAViewerWhoMovedOffTheMark) {
  Fixture f;
  std::vector<hal::Vec3> far = f.at(f.marks[1], 25);
  const std::vector<hal::Vec3> off = f.at({0.30f, 0.0f, -1.0f}, 25);
  far.insert(far.end(), off.begin(), off.end());  // half the time 30 cm to the side
  const std::vector<hal::Vec3> sets[2] = {f.at(f.marks[0], 45), far};
  const Solved r = solve(sets, f.marks, 2);
  EXPECT_EQ(r.st, fw::Status::InvalidArg);
  EXPECT_EQ(r.why, WebcamRefusal::ResidualTooLarge);
  EXPECT_NE(std::strstr(r.msg, "stand still"), nullptr) << r.msg;
  // Without the side step the same station passes.
  const std::vector<hal::Vec3> good[2] = {sets[0], f.at(f.marks[1], 45)};
  EXPECT_EQ(solve(good, f.marks, 2).st, fw::Status::Ok);
}

TEST(WebcamPose, RefusesDistancesFarFromTheMarks) {
  Fixture f;
  // The configuration's focal length is half the lens's: every distance comes out half.
  f.cal.intrinsics.fx *= 0.5f, f.cal.intrinsics.fy *= 0.5f;
  const std::vector<hal::Vec3> sets[2] = {f.at(f.marks[0], 45), f.at(f.marks[1], 45)};
  const Solved r = solve(sets, f.marks, 2);
  EXPECT_EQ(r.st, fw::Status::InvalidArg);
  EXPECT_EQ(r.why, WebcamRefusal::ScaleOff);
  EXPECT_NE(std::strstr(r.msg, "[webcam.intrinsics]"), nullptr) << r.msg;
}

TEST(WebcamPose, RefusesTheSameReadingsAtEveryStation) {
  Fixture f;
  const std::vector<hal::Vec3> near = f.at(f.marks[0], 45);
  const std::vector<hal::Vec3> sets[2] = {near, near};
  const Solved r = solve(sets, f.marks, 2);
  EXPECT_EQ(r.st, fw::Status::InvalidArg);
  EXPECT_EQ(r.why, WebcamRefusal::Degenerate);
  EXPECT_NE(std::strstr(r.msg, "did the viewer move"), nullptr) << r.msg;
}

}  // namespace

namespace {

// Position only, with a configured rotation that looks the wrong way (ry = 0: into the space behind the
// display): the readings run against the stations, refused rather than fitted with a negative scale.
TEST(WebcamPose, RefusesPositionOnlyWithAWebcamConfiguredTheWrongWay) {
  Fixture f;
  const hal::Vec3 marks[2] = {
      {0, 0, -0.5f},
      {0, 0, -1.2f}
  };
  const std::vector<hal::Vec3> sets[2] = {f.at(marks[0], 45), f.at(marks[1], 45)};
  std::vector<fw::calib::WebcamStation> st(2);
  for (uint32_t i = 0; i < 2; ++i) st[i].display_point = marks[i], st[i].head_camera = sets[i];
  fw::calib::WebcamPoseParams p;
  p.fit_rotation = false;
  Solved r;
  r.st = fw::calib::solveWebcamPose(st, spec(0.0f, 0.20f, 0.0f, 0.0f, 0.0f, 0.0f), p, r.fit, r.why, r.msg);
  EXPECT_EQ(r.st, fw::Status::InvalidArg);
  EXPECT_EQ(r.why, WebcamRefusal::Degenerate);
  EXPECT_NE(std::strstr(r.msg, "ry = 180"), nullptr) << r.msg;
  // The same readings with the configured pose facing the viewer are accepted.
  EXPECT_EQ(fw::calib::solveWebcamPose(st, kConfigured, p, r.fit, r.why, r.msg), fw::Status::Ok) << r.msg;
  // Fitting the tilt and yaw from that wrong pose would turn it by about 180 degrees: refused too.
  r.st = fw::calib::solveWebcamPose(st, spec(0.0f, 0.20f, 0.0f, 0.0f, 0.0f, 0.0f), {}, r.fit, r.why, r.msg);
  EXPECT_EQ(r.st, fw::Status::InvalidArg);
  EXPECT_EQ(r.why, WebcamRefusal::FarFromConfigured);
  EXPECT_GT(r.fit.turned_deg, 150.0f);
  EXPECT_NE(std::strstr(r.msg, "measure the rotation again"), nullptr) << r.msg;
}

}  // namespace
