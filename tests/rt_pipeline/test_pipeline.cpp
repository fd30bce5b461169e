// The detection pipeline end to end: PCL parity of the outlier filter, PCA on analytic boxes, the
// simulated kiosk sequence against its ground truth, and real depth frames of a hand before a body.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "tests/reserved_frame.hpp"
#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/io/depth_image.hpp"
#include "firmware/io/pcd.hpp"
#include "firmware/io/pgm.hpp"
#include "rt_pipeline/hand_box.hpp"
#include "rt_pipeline/pipeline.hpp"

namespace {

const std::string kData = BACKREACH_DATA_DIR;

bool exists(const std::string& p) {
  FILE* f = std::fopen(p.c_str(), "rb");
  if (f) std::fclose(f);
  return f != nullptr;
}

#define REQUIRE_DATA(path)                                                               \
  if (!exists(path)) {                                                                   \
    GTEST_SKIP() << "shared data missing: " << (path) << " (tests read ../shared/data)"; \
  }

// ---- Statistical outlier removal against PCL's own asserted result on bun0 ----------------------------
TEST(OutlierFilter, MatchesPclStatisticalOutlierRemovalOnBun0) {
  const std::string path = kData + "/pcl/bun0.pcd";
  REQUIRE_DATA(path);
  fw::io::PointCloud pc;
  fw::ErrorText err;
  ASSERT_EQ(fw::io::readPcd(path.c_str(), &pc, &err), fw::Status::Ok) << err.text;
  ASSERT_EQ(pc.points.size(), 397u);
  auto knn = std::make_unique<rt::VoxelKnn>();
  ASSERT_EQ(knn->reserve(cfg::kTofPixels, cfg::kMaxK), fw::Status::Ok);
  ASSERT_EQ(knn->build(pc.points, 50), fw::Status::Ok);
  auto sor = std::make_unique<rt::OutlierFilter>();
  ASSERT_EQ(sor->reserve(cfg::kTofPixels), fw::Status::Ok);
  ASSERT_EQ(sor->run(knn->view(), 0, 1.0f), fw::Status::Ok);  // PCL: setMeanK(50), setStddevMulThresh(1.0)
  EXPECT_EQ(sor->stats().kept, 352u);
  // The statistics PCL's arithmetic gives (shared/data/pcl/README.md).
  EXPECT_NEAR(sor->stats().mean, 0.0244361, 5e-7);
  EXPECT_NEAR(sor->stats().stddev, 0.00433576, 5e-8);
  EXPECT_NEAR(sor->stats().threshold, 0.0287718, 5e-7);
  int last_in = -1, last_out = -1;
  for (int i = 0; i < 397; ++i) (sor->inlier(uint32_t(i)) ? last_in : last_out) = i;
  EXPECT_EQ(last_in, 390);   // (-0.034667, 0.15131, -0.00071029)
  EXPECT_EQ(last_out, 396);  // setNegative(true): (-0.07793, 0.17516, -0.0444)
  EXPECT_NEAR(pc.points[390].x, -0.034667f, 1e-5f);
}

TEST(OutlierFilter, IgnoresTheNearestK0) {
  // A pair of points 1 mm apart, far (10 cm) from a grid: with k0 = 1 the close partner is ignored, so
  // both are outliers; with k0 = 0 the partner pulls their mean distance down.
  std::vector<rt::Point> p;
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j) p.push_back({0.01f * float(i), 0.01f * float(j), 1.0f});
  p.push_back({0.3f, 0.3f, 1.0f});
  p.push_back({0.301f, 0.3f, 1.0f});
  auto knn = std::make_unique<rt::VoxelKnn>();
  ASSERT_EQ(knn->reserve(cfg::kTofPixels, cfg::kMaxK), fw::Status::Ok);
  ASSERT_EQ(knn->build(p, 2), fw::Status::Ok);
  auto sor = std::make_unique<rt::OutlierFilter>();
  ASSERT_EQ(sor->reserve(cfg::kTofPixels), fw::Status::Ok);
  ASSERT_EQ(sor->run(knn->view(), 1, 0.1f), fw::Status::Ok);
  EXPECT_FALSE(sor->inlier(100));
  EXPECT_FALSE(sor->inlier(101));
  EXPECT_GT(sor->meanDistance(100), 0.2f);
  ASSERT_EQ(sor->run(knn->view(), 0, 0.1f), fw::Status::Ok);
  EXPECT_LT(sor->meanDistance(100), sor->meanDistance(0) * 20);
  EXPECT_EQ(sor->run(knn->view(), 2, 0.1f), fw::Status::InvalidArg);  // k0 must be below k
}

// ---- PCA box on analytic boxes ---------------------------------------------------------------------------
hal::Vec3 rotate(const double r[3][3], double x, double y, double z) {
  return {float(r[0][0] * x + r[0][1] * y + r[0][2] * z), float(r[1][0] * x + r[1][1] * y + r[1][2] * z),
          float(r[2][0] * x + r[2][1] * y + r[2][2] * z)};
}

TEST(HandBox, RecoversOrientationAndSizeOfRotatedBoxes) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ang(-3.14159, 3.14159);
  const double L[3] = {0.30, 0.12, 0.04};  // long, middle, thin (metres)
  for (int trial = 0; trial < 20; ++trial) {
    // A random rotation from three Euler angles.
    const double a = ang(rng), b = ang(rng), c = ang(rng);
    const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b), cc = std::cos(c),
                 sc = std::sin(c);
    const double R[3][3] = {
        {ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc},
        {sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc},
        {-sb,     cb * sc,                cb * cc               }
    };
    std::vector<rt::Point> pts;
    const int n[3] = {60, 24, 8};
    const hal::Vec3 centre{0.05f, -0.02f, 0.4f};
    for (int i = 0; i < n[0]; ++i)
      for (int j = 0; j < n[1]; ++j)
        for (int k = 0; k < n[2]; ++k) {
          // Cell centres of a regular grid: variance (L^2 / 12)(1 - 1/n^2) per axis.
          const double x = L[0] * ((i + 0.5) / n[0] - 0.5), y = L[1] * ((j + 0.5) / n[1] - 0.5),
                       z = L[2] * ((k + 0.5) / n[2] - 0.5);
          pts.push_back(centre + rotate(R, x, y, z));
        }
    rt::HandBox box;
    ASSERT_TRUE(rt::fitHandBox(pts, nullptr, 0, box));
    EXPECT_NEAR(hal::norm(box.centre - centre), 0.0f, 1e-5f);
    for (int ax = 0; ax < 3; ++ax) {
      const hal::Vec3 truth{float(R[0][ax]), float(R[1][ax]), float(R[2][ax])};
      EXPECT_GT(std::fabs(hal::dot(box.axes[ax], truth)), 0.9999f) << "trial " << trial << " axis " << ax;
      const double var = L[ax] * L[ax] / 12.0 * (1.0 - 1.0 / (n[ax] * n[ax]));
      EXPECT_NEAR(box.extents[ax], 6.0 * std::sqrt(var), 1e-4) << "axis " << ax;
    }
    // The sign rule: the axes always form a right-handed frame.
    EXPECT_NEAR(hal::dot(hal::cross(box.axes[0], box.axes[1]), box.axes[2]), 1.0f, 1e-4f);
    // Spheres: half the middle extent, touching the long ends.
    EXPECT_NEAR(box.sphere_radius, 0.5f * box.extents[1], 1e-6f);
    const float off = 0.5f * box.extents[0] - box.sphere_radius;
    EXPECT_NEAR(hal::norm(box.sphere_centres[0] - box.centre), off, 1e-5f);
    EXPECT_NEAR(hal::dot(box.sphere_centres[0] - box.sphere_centres[1], box.axes[0]), 2 * off, 1e-5f);
  }
}

TEST(HandBox, TooFewPointsIsNoHand) {
  std::vector<rt::Point> two{
      {0,    0, 1},
      {0.1f, 0, 1}
  };
  rt::HandBox box;
  EXPECT_FALSE(rt::fitHandBox(two, nullptr, 0, box));
  drv::ManualClock clock;
  rt::PipelineParams p;
  p.outliers = false;
  auto pl = std::make_unique<rt::Pipeline>(p, clock);
  ASSERT_EQ(pl->reserveFor(cfg::kTofWidth, cfg::kTofHeight), fw::Status::Ok);
  std::vector<rt::Point> few;  // one cluster (>= min_cluster_points) below min_hand_points
  for (int i = 0; i < 40; ++i) few.push_back({0.001f * float(i % 8), 0.001f * float(i / 8), 0.5f});
  rt::FrameResult r;
  ASSERT_EQ(pl->processCloud(few, r), fw::Status::Ok);
  EXPECT_FALSE(r.detected);
  EXPECT_EQ(r.reason, rt::NoHandReason::TooFewPoints);
  ASSERT_EQ(pl->processCloud({}, r), fw::Status::Ok);
  EXPECT_EQ(r.reason, rt::NoHandReason::NoForeground);
}

TEST(Pipeline, ValidateNamesTheBadParameter) {
  rt::PipelineParams p;
  fw::ErrorText what;
  EXPECT_EQ(rt::validate(p, &what), fw::Status::Ok);
  p.k0 = p.k;
  EXPECT_EQ(rt::validate(p, &what), fw::Status::InvalidArg);
  EXPECT_NE(std::string(what.text).find("k0"), std::string::npos);
  p = {};
  p.cluster_tolerance_m = NAN;
  EXPECT_EQ(rt::validate(p, &what), fw::Status::InvalidArg);
  EXPECT_NE(std::string(what.text).find("cluster_tolerance"), std::string::npos);
}

// ---- The simulated kiosk sequence against ground truth ----------------------------------------------------
struct SeqStats {
  uint32_t present = 0, within = 0, absent = 0, raw_false = 0, tracked_false = 0, max_coast_run = 0;
};

SeqStats runSequence(uint64_t seed, uint32_t frames) {
  drv::ManualClock clock;
  drv::sim::SimConfig sc;
  sc.seed = seed;
  auto cam = std::make_unique<drv::sim::SimTofCamera>(sc, clock);
  auto frame = testutil::reservedFrame();
  rt::PipelineParams p;
  p.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  p.camera_to_display = cam->cameraToDisplay();
  auto pl = std::make_unique<rt::Pipeline>(p, clock);
  EXPECT_EQ(pl->reserveFor(cfg::kTofWidth, cfg::kTofHeight), fw::Status::Ok);
  SeqStats s;
  uint32_t coast_run = 0;
  drv::sim::HandTruth truth;
  for (uint32_t i = 0; i < frames; ++i) {
    cam->render(i, *frame, &truth);
    rt::FrameResult r;
    EXPECT_EQ(pl->processFrame(frame->view(), r), fw::Status::Ok);
    if (i < p.background_frames) {
      EXPECT_EQ(r.reason, rt::NoHandReason::LearningBackground);
    }
    if (truth.present) {
      ++s.present;
      if (r.detected) {
        const float e = hal::norm(r.raw.centre - truth.visible_centroid);
        const float c = std::fabs(hal::dot(r.raw.axes[0], truth.forearm_axis));
        s.within += (e <= 0.015f && c >= std::cos(15.0f * 3.14159265f / 180.0f));
      }
      coast_run = 0;
    } else {
      ++s.absent;
      s.raw_false += r.detected;
      s.tracked_false += r.hand;
      coast_run = r.hand ? coast_run + 1 : 0;
      s.max_coast_run = std::max(s.max_coast_run, coast_run);
    }
  }
  return s;
}

TEST(SimSequence, BoxFollowsTheTrueHandOnOneScriptLoop) {
  const SeqStats s = runSequence(1, drv::sim::SimTofCamera::kLoopFrames);
  ASSERT_GT(s.present, 300u);
  ASSERT_GT(s.absent, 100u);
  const double frac = double(s.within) / s.present;
  std::printf(
      "[ sim seq  ] %u hand frames, %.1f%% within 1.5 cm and 15 deg; %u hand-free frames, %u raw false, "
      "%u tracked (coasting)\n",
      s.present, 100.0 * frac, s.absent, s.raw_false, s.tracked_false);
  EXPECT_GE(frac, 0.95);
  EXPECT_EQ(s.raw_false, 0u);      // "no hand" on every frame without one
  EXPECT_LE(s.max_coast_run, 2u);  // the track coasts at most lost_after_frames - 1 frames after it leaves
}

TEST(SimSequence, HoldsForAnotherNoiseSeed) {
  const SeqStats s = runSequence(42, drv::sim::SimTofCamera::kLoopFrames);
  EXPECT_GE(double(s.within) / s.present, 0.95);
  EXPECT_EQ(s.raw_false, 0u);
}

TEST(SimSequence, BackgroundRelearnsOnRequest) {
  drv::ManualClock clock;
  auto cam = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
  auto frame = testutil::reservedFrame();
  rt::PipelineParams p;
  p.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  p.background_frames = 5;
  auto pl = std::make_unique<rt::Pipeline>(p, clock);
  ASSERT_EQ(pl->reserveFor(cfg::kTofWidth, cfg::kTofHeight), fw::Status::Ok);
  rt::FrameResult r;
  for (uint32_t i = 0; i < 6; ++i) {
    cam->render(i, *frame, nullptr);
    ASSERT_EQ(pl->processFrame(frame->view(), r), fw::Status::Ok);
  }
  EXPECT_TRUE(pl->background().ready());
  EXPECT_NE(r.reason, rt::NoHandReason::LearningBackground);
  pl->relearnBackground();
  EXPECT_FALSE(pl->background().ready());
  ASSERT_EQ(pl->processFrame(frame->view(), r), fw::Status::Ok);
  EXPECT_EQ(r.reason, rt::NoHandReason::LearningBackground);
}

// ---- Real depth frames: a hand in front of a body (Intel RealSense SR305) ----------------------------------
bool loadSr305(const std::string& path, fw::io::DepthPlanes& out) {
  fw::io::Image16 img;
  fw::ErrorText err;
  // shared/data/sr305-hands/intrinsics.json: whole millimetres.
  return fw::io::readPgm(path.c_str(), &img, &err) == fw::Status::Ok &&
         fw::io::backProjectDepth(img, {476.007f, 476.007f, 313.683f, 242.755f}, 1.0f, &out, &err) == fw::Status::Ok;
}

rt::PipelineParams sr305Params(rt::ClusterRule rule) {
  rt::PipelineParams p;
  p.background = false;  // single frames: no background to learn
  p.amplitude_min = 0;   // coded light: no amplitude plane
  p.rule = rule;
  p.tracking = false;
  return p;
}

TEST(Sr305, NearestClusterRulePutsTheBoxOnTheHandNotTheBody) {
  const char* frames[] = {"30", "50", "70", "90", "110", "130", "150", "170"};
  drv::PosixClock clock;
  auto pl = std::make_unique<rt::Pipeline>(sr305Params(rt::ClusterRule::Nearest), clock);
  ASSERT_EQ(pl->reserveFor(640, 480), fw::Status::Ok);
  for (const char* f : frames) {
    const std::string path = kData + "/sr305-hands/20210326-230536/" + f + ".pgm";
    REQUIRE_DATA(path);
    fw::io::DepthPlanes planes;
    ASSERT_TRUE(loadSr305(path, planes)) << path;
    rt::FrameResult r;
    ASSERT_EQ(pl->processFrame(planes.view(), r), fw::Status::Ok);
    ASSERT_TRUE(r.detected) << "frame " << f;
    // The hand and forearm lie at 0.36-0.65 m, the torso and head at 0.6-1.1 m (the data's README). The
    // box centre is on the hand's side, and every other cluster of comparable size is farther away.
    EXPECT_LT(r.raw.centre.z, 0.62f) << "frame " << f;
    EXPECT_GT(r.raw.centre.z, 0.36f) << "frame " << f;
    const auto cl = pl->clusters().clusters();
    for (uint32_t c = 0; c < cl.size(); ++c)
      if (int32_t(c) != r.cluster_index && cl[c].points >= r.counts.selected / 2) {
        EXPECT_GT(cl[c].centroid.z, r.raw.centre.z + 0.1f) << "frame " << f;
      }
    // A hand-and-forearm-sized box, not a torso (about 34 x 16 x 6 cm on frame 110).
    EXPECT_LT(r.raw.extents[1], 0.25f) << "frame " << f;
  }
}

// A 3 cm speck nearer than the hand with more points than min_hand_points (as a speck at stride 2 has,
// against a hand at stride 3): the nearest rule must pass over it for its size, and say so.
TEST(Pipeline, NearestRulePassesOverASpeckSmallerThanAHand) {
  std::vector<rt::Point> cloud;
  for (int v = 0; v < 24; ++v)  // the hand: 12 x 16 cm at 0.55 m, 5 mm apart (768 points)
    for (int u = 0; u < 32; ++u) cloud.push_back({-0.06f + 0.005f * float(v), -0.08f + 0.005f * float(u), 0.55f});
  const uint32_t hand_points = static_cast<uint32_t>(cloud.size());
  for (int v = 0; v < 10; ++v)  // the speck: 2.7 x 2.7 cm at 0.40 m, 3 mm apart (100 points), 10 cm to the side
    for (int u = 0; u < 10; ++u) cloud.push_back({0.10f + 0.003f * float(v), 0.003f * float(u), 0.40f});
  drv::ManualClock clock;
  rt::PipelineParams p;
  p.outliers = false;
  p.rule = rt::ClusterRule::Nearest;
  p.tracking = false;
  ASSERT_GT(100u, p.min_hand_points);  // the speck passes the point count: only its size can reject it
  // The control: without the size rule the speck is chosen.
  p.min_hand_size_m = 0;
  auto any = std::make_unique<rt::Pipeline>(p, clock);
  ASSERT_EQ(any->reserve(0, 2000), fw::Status::Ok);
  rt::FrameResult r;
  ASSERT_EQ(any->processCloud(cloud, r), fw::Status::Ok);
  ASSERT_TRUE(r.detected);
  EXPECT_EQ(r.counts.selected, 100u);
  EXPECT_EQ(r.rejected_count, 0u);
  p.min_hand_size_m = rt::PipelineParams{}.min_hand_size_m;
  auto sized = std::make_unique<rt::Pipeline>(p, clock);
  ASSERT_EQ(sized->reserve(0, 2000), fw::Status::Ok);
  ASSERT_EQ(sized->processCloud(cloud, r), fw::Status::Ok);
  ASSERT_TRUE(r.detected);
  EXPECT_EQ(r.counts.selected, hand_points);
  EXPECT_NEAR(r.raw.centre.z, 0.55f, 1e-3f);
  ASSERT_EQ(r.rejected_count, 1u);
  EXPECT_EQ(r.rejected[0].why, rt::RejectReason::TooSmall);
  EXPECT_EQ(r.rejected[0].points, 100u);
  EXPECT_NEAR(r.rejected[0].size_m, 0.027f * std::sqrt(2.0f), 1e-3f);
  EXPECT_NEAR(r.rejected[0].range_m, 0.41f, 0.01f);
  EXPECT_NE(int32_t(r.rejected[0].cluster), r.cluster_index);
}

// Every real SR305 frame in the shared data, at stride 2 (where the point count let a speck pass) and at the
// adaptive budget's (stride 3): the nearest rule chooses the hand (0.36-0.65 m, hand-and-forearm sized), and
// every cluster it passed over for its size is smaller than a hand. (Stride 1, 50-80k points a frame, is
// left to `backreach detect --downsample none`: too slow for the emulated arm64 run.)
TEST(Sr305, NearestRuleChoosesTheHandOnEveryFrameAtStrides2And3) {
  const std::string dir = kData + "/sr305-hands/20210326-230536/";
  REQUIRE_DATA(dir + "110.pgm");
  std::vector<std::string> frames;
  for (int f = 0; f <= 1000; ++f)
    if (exists(dir + std::to_string(f) + ".pgm")) frames.push_back(std::to_string(f));
  ASSERT_GE(frames.size(), 8u);  // the data's README lists 8 frames of this sequence
  drv::PosixClock clock;
  for (rt::DownsampleMode mode : {rt::DownsampleMode::TwoByTwo, rt::DownsampleMode::Adaptive}) {
    auto p = sr305Params(rt::ClusterRule::Nearest);
    p.downsample = mode;
    auto pl = std::make_unique<rt::Pipeline>(p, clock);
    ASSERT_EQ(pl->reserve(640 * 480, 320 * 240), fw::Status::Ok);
    for (const std::string& f : frames) {
      fw::io::DepthPlanes planes;
      ASSERT_TRUE(loadSr305(dir + f + ".pgm", planes)) << f;
      rt::FrameResult r;
      ASSERT_EQ(pl->processFrame(planes.view(), r), fw::Status::Ok);
      const std::string at = "frame " + f + ", " + rt::downsampleName(mode) + " (stride " +
                             std::to_string(r.counts.downsample_stride) + ")";
      ASSERT_TRUE(r.detected) << at;
      EXPECT_GT(r.raw.centre.z, 0.36f) << at;
      EXPECT_LT(r.raw.centre.z, 0.65f) << at;
      EXPECT_GE(r.raw.extents[0], 0.2f) << at;   // a hand and forearm, not a speck (3 cm) ...
      EXPECT_LT(r.raw.extents[1], 0.25f) << at;  // ... nor a torso
      for (uint32_t i = 0; i < std::min(r.rejected_count, rt::kMaxRejected); ++i) {
        if (r.rejected[i].why == rt::RejectReason::TooSmall) {
          EXPECT_LT(r.rejected[i].size_m, p.min_hand_size_m) << at;
        }
      }
    }
  }
}

TEST(Sr305, LargestClusterRulePicksTheBodyOnFrame110) {
  const std::string path = kData + "/sr305-hands/20210326-230536/110.pgm";
  REQUIRE_DATA(path);
  fw::io::DepthPlanes planes;
  ASSERT_TRUE(loadSr305(path, planes));
  drv::PosixClock clock;
  auto largest = std::make_unique<rt::Pipeline>(sr305Params(rt::ClusterRule::Largest), clock);
  ASSERT_EQ(largest->reserveFor(640, 480), fw::Status::Ok);
  auto nearest = std::make_unique<rt::Pipeline>(sr305Params(rt::ClusterRule::Nearest), clock);
  ASSERT_EQ(nearest->reserveFor(640, 480), fw::Status::Ok);
  rt::FrameResult a, b;
  ASSERT_EQ(largest->processFrame(planes.view(), a), fw::Status::Ok);
  ASSERT_EQ(nearest->processFrame(planes.view(), b), fw::Status::Ok);
  ASSERT_TRUE(a.detected && b.detected);
  EXPECT_GT(a.raw.centre.z, 0.7f);  // the body
  EXPECT_LT(b.raw.centre.z, 0.6f);  // the hand
  EXPECT_GT(a.counts.selected, b.counts.selected);
}

TEST(Sr305, InteractionVolumeRuleSelectsTheHand) {
  const std::string path = kData + "/sr305-hands/20210326-230536/110.pgm";
  REQUIRE_DATA(path);
  fw::io::DepthPlanes planes;
  ASSERT_TRUE(loadSr305(path, planes));
  auto p = sr305Params(rt::ClusterRule::InVolume);
  p.volume.min = {-0.5f, -0.5f, 0.3f};  // camera coordinates here (identity pose): the near 30-65 cm
  p.volume.max = {0.5f, 0.5f, 0.65f};
  drv::PosixClock clock;
  auto pl = std::make_unique<rt::Pipeline>(p, clock);
  ASSERT_EQ(pl->reserveFor(640, 480), fw::Status::Ok);
  rt::FrameResult r;
  ASSERT_EQ(pl->processFrame(planes.view(), r), fw::Status::Ok);
  ASSERT_TRUE(r.detected);
  EXPECT_LT(r.raw.centre.z, 0.6f);
}

// ---- Capacity from the camera's mode -------------------------------------------------------------------
TEST(PipelineCapacity, NoneKeepsEveryPixelOrRefusesNeverDecimatesSilently) {
  auto f = testutil::reservedFrame(160, 120);
  testutil::fillTiltedScene(*f, 160, 120);
  rt::PipelineParams p;
  p.background = false;
  p.amplitude_min = 0;
  p.downsample = rt::DownsampleMode::None;
  drv::PosixClock clock;
  auto pl = std::make_unique<rt::Pipeline>(p, clock);
  ASSERT_EQ(pl->reserveFor(160, 120), fw::Status::Ok);
  EXPECT_EQ(pl->maxPoints(), 160u * 120u) << "none: the whole frame";
  rt::FrameResult r;
  ASSERT_EQ(pl->processFrame(f->view(), r), fw::Status::Ok);
  EXPECT_EQ(r.counts.cloud, 160u * 120u);
  EXPECT_EQ(r.counts.downsample_stride, 1u);
  // Reserved for fewer points than the frame's foreground: refused, not run at another stride.
  auto small = std::make_unique<rt::Pipeline>(p, clock);
  ASSERT_EQ(small->reserve(160 * 120, 5000), fw::Status::Ok);
  EXPECT_EQ(small->processFrame(f->view(), r), fw::Status::NoSpace);
  // 2x2 keeps one pixel of each block, whatever the count.
  p.downsample = rt::DownsampleMode::TwoByTwo;
  auto two = std::make_unique<rt::Pipeline>(p, clock);
  ASSERT_EQ(two->reserveFor(160, 120), fw::Status::Ok);
  EXPECT_EQ(two->maxPoints(), 80u * 60u);
  ASSERT_EQ(two->processFrame(f->view(), r), fw::Status::Ok);
  EXPECT_EQ(r.counts.cloud, 80u * 60u);
  EXPECT_EQ(r.counts.downsample_stride, 2u);
  // A frame larger than the mode reserved for is refused.
  auto big = testutil::reservedFrame(320, 240);
  testutil::fillTiltedScene(*big, 320, 240);
  EXPECT_EQ(two->processFrame(big->view(), r), fw::Status::InvalidArg);
  // And so is a cloud larger than reserved.
  std::vector<rt::Point> cloud(4801, rt::Point{0, 0, 1});
  EXPECT_EQ(two->processCloud(cloud, r), fw::Status::NoSpace);
  // The ceiling.
  EXPECT_EQ(two->reserve(cfg::kMaxFramePixels + 1, 100), fw::Status::InvalidArg);
}

TEST(PipelineCapacity, AdaptiveBringsAWhole640x480FrameToThePointBudget) {
  auto f = testutil::reservedFrame(640, 480);
  testutil::fillTiltedScene(*f, 640, 480);
  rt::PipelineParams p;
  p.background = false;
  p.amplitude_min = 0;
  p.tracking = false;
  drv::PosixClock clock;
  auto pl = std::make_unique<rt::Pipeline>(p, clock);
  ASSERT_EQ(pl->reserveFor(640, 480), fw::Status::Ok);
  EXPECT_EQ(pl->maxPoints(), p.point_budget) << "adaptive reserves the budget, not the frame";
  EXPECT_EQ(pl->maxPixels(), 640u * 480u);
  rt::FrameResult r;
  ASSERT_EQ(pl->processFrame(f->view(), r), fw::Status::Ok);
  EXPECT_EQ(r.counts.background, 640u * 480u) << "the whole frame is foreground";
  EXPECT_LE(r.counts.cloud, p.point_budget);
  EXPECT_GT(r.counts.cloud, p.point_budget / 2) << "no more decimation than the budget needs";
  EXPECT_GT(r.counts.downsample_stride, 1u);
  EXPECT_TRUE(r.detected);
}

}  // namespace
