// Tests of the simulated kiosk ToF camera (drivers/sim): determinism, the script, ground truth, the noise
// model, poll() pacing and the no-heap rule of render()/poll() (counted by tests/alloc_counter: malloc and
// operator new).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "tests/reserved_frame.hpp"
#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"

namespace {

using drv::sim::HandTruth;
using drv::sim::PixelLabels;
using drv::sim::SimConfig;
using drv::sim::SimTofCamera;

constexpr uint32_t kW = cfg::kTofWidth;
constexpr uint32_t kH = cfg::kTofHeight;
constexpr uint32_t kN = cfg::kTofPixels;
constexpr int64_t kPeriod = cfg::kFramePeriodNs;

// Frames of the script used below (see sim_scene.cpp's key table).
constexpr uint32_t kFrameMid = 200;    // sweep, palm ~0.35 m from the camera
constexpr uint32_t kFrameClose = 500;  // pause, palm ~0.21 m from the camera

uint8_t surf(const PixelLabels& l, uint32_t p) { return l.label[p] & PixelLabels::kSurfaceMask; }

bool samePlanes(const hal::TofFrame& a, const hal::TofFrame& b) {
  return a.seq == b.seq && a.t_capture_ns == b.t_capture_ns &&
         std::memcmp(a.amplitude.data(), b.amplitude.data(), a.amplitude.size() * sizeof(a.amplitude[0])) == 0 &&
         std::memcmp(a.distance_m.data(), b.distance_m.data(), a.distance_m.size() * sizeof(a.distance_m[0])) == 0 &&
         std::memcmp(a.x.data(), b.x.data(), a.x.size() * sizeof(a.x[0])) == 0 &&
         std::memcmp(a.y.data(), b.y.data(), a.y.size() * sizeof(a.y[0])) == 0 &&
         std::memcmp(a.z.data(), b.z.data(), a.z.size() * sizeof(a.z[0])) == 0 &&
         std::memcmp(a.grey.data(), b.grey.data(), a.grey.size() * sizeof(a.grey[0])) == 0;
}

// Frames, labels and cameras are big (0.8-1.6 MB): on the heap, not the test thread's stack.
class SimTof : public ::testing::Test {
 protected:
  std::unique_ptr<SimTofCamera> makeCamera(const SimConfig& c) { return std::make_unique<SimTofCamera>(c, clock_); }

  drv::ManualClock clock_{1'000'000'000};
  std::unique_ptr<hal::TofFrame> fa_ = testutil::reservedFrame();
  std::unique_ptr<hal::TofFrame> fb_ = testutil::reservedFrame();
  std::unique_ptr<PixelLabels> la_ = std::make_unique<PixelLabels>();
  std::unique_ptr<PixelLabels> lb_ = std::make_unique<PixelLabels>();
};

TEST_F(SimTof, SameSeedGivesIdenticalFramesDifferentSeedDiffers) {
  SimConfig c;
  c.seed = 42;
  auto cam1 = makeCamera(c);
  auto cam2 = makeCamera(c);
  cam1->render(kFrameMid, *fa_, nullptr);
  cam2->render(kFrameMid + 1, *fb_, nullptr);  // render order must not matter
  cam2->render(kFrameMid, *fb_, nullptr);
  EXPECT_TRUE(samePlanes(*fa_, *fb_));

  c.seed = 43;
  auto cam3 = makeCamera(c);
  cam3->render(kFrameMid, *fb_, nullptr);
  EXPECT_NE(
      std::memcmp(fa_->amplitude.data(), fb_->amplitude.data(), fa_->amplitude.size() * sizeof(fa_->amplitude[0])), 0);
  EXPECT_NE(
      std::memcmp(fa_->distance_m.data(), fb_->distance_m.data(), fa_->distance_m.size() * sizeof(fa_->distance_m[0])),
      0);

  // Consecutive frames of one seed differ too (fresh noise each frame), even on a still scene.
  cam1->render(kFrameClose, *fa_, nullptr);
  cam1->render(kFrameClose + 1, *fb_, nullptr);
  EXPECT_NE(
      std::memcmp(fa_->distance_m.data(), fb_->distance_m.data(), fa_->distance_m.size() * sizeof(fa_->distance_m[0])),
      0);
}

TEST_F(SimTof, NoiseFreeRenderingIgnoresTheSeed) {
  SimConfig c;
  c.noise = false;
  c.seed = 1;
  auto cam1 = makeCamera(c);
  c.seed = 99;
  auto cam2 = makeCamera(c);
  cam1->render(kFrameMid, *fa_, nullptr);
  cam2->render(kFrameMid, *fb_, nullptr);
  EXPECT_TRUE(samePlanes(*fa_, *fb_));
}

TEST_F(SimTof, ScriptStartsAbsentThenShowsTheHandThenLeaves) {
  auto cam = makeCamera(SimConfig{});
  HandTruth t;
  uint32_t leading_absent = 0;
  for (uint32_t f = 0; f < 70; ++f) {
    cam->render(f, *fa_, &t);
    if (t.present) break;
    ++leading_absent;
  }
  EXPECT_GE(leading_absent, cfg::kDefaultBackgroundFrames + 10);

  uint32_t present = 0, absent_late = 0;
  for (uint32_t f = 0; f < SimTofCamera::kLoopFrames; f += 5) {
    cam->render(f, *fa_, &t);
    EXPECT_EQ(t.frame_index, f);
    EXPECT_EQ(t.present, t.visible_pixels >= drv::sim::kPresentMinPixels) << "frame " << f;
    if (t.present) ++present;
    if (!t.present && f > SimTofCamera::kLoopFrames / 2) ++absent_late;
  }
  EXPECT_GE(present, 60u);     // most of the loop shows the hand
  EXPECT_GE(absent_late, 6u);  // an absent spell before the loop repeats

  // The script loops: frame i and i + kLoopFrames show the same pose.
  HandTruth t2;
  cam->render(kFrameMid, *fa_, &t);
  cam->render(kFrameMid + SimTofCamera::kLoopFrames, *fb_, &t2);
  EXPECT_EQ(t.visible_pixels, t2.visible_pixels);
  EXPECT_FLOAT_EQ(t.palm_centre.z, t2.palm_centre.z);
  EXPECT_EQ(fb_->seq, kFrameMid + SimTofCamera::kLoopFrames);
}

TEST_F(SimTof, TruthIsPlausible) {
  SimConfig c;
  c.noise = false;
  auto cam = makeCamera(c);
  const hal::Pose c2d = cam->cameraToDisplay();
  HandTruth t;
  uint32_t checked = 0;
  for (uint32_t f = 100; f < 540; f += 20) {
    cam->render(f, *fa_, &t, la_.get());
    uint32_t hand = 0;
    float zmin = 1e9f, zmax = -1e9f;
    for (uint32_t p = 0; p < kN; ++p) {
      if (!drv::sim::isHandOrArm(surf(*la_, p))) continue;
      ++hand;
      if ((la_->label[p] & PixelLabels::kMixed) != 0) continue;
      zmin = std::min(zmin, fa_->z[p]);
      zmax = std::max(zmax, fa_->z[p]);
    }
    EXPECT_EQ(hand, t.visible_pixels) << "frame " << f;
    if (!t.present) continue;
    ++checked;
    EXPECT_GT(t.visible_centroid.z, zmin) << "frame " << f;
    EXPECT_LT(t.visible_centroid.z, zmax) << "frame " << f;
    EXPECT_NEAR(hal::norm(t.forearm_axis), 1.0f, 1e-4f);
    EXPECT_NEAR(hal::norm(t.palm_normal), 1.0f, 1e-4f);
    EXPECT_NEAR(hal::dot(t.forearm_axis, t.palm_normal), 0.0f, 1e-4f);
    const float palm_d = hal::norm(t.palm_centre);
    EXPECT_GT(palm_d, 0.15f);
    EXPECT_LT(palm_d, 0.50f);
    EXPECT_LT(hal::norm(t.visible_centroid - t.wrist), 0.15f) << "frame " << f;
    EXPECT_NEAR(hal::norm(t.wrist - t.elbow), 0.27f, 1e-3f);
    // Elbow -> hand runs away from the viewer, into the space behind the display.
    EXPECT_GT(c2d.rotate(t.forearm_axis).z, 0.8f);
  }
  EXPECT_GE(checked, 15u);

  cam->render(10, *fa_, &t);
  EXPECT_FALSE(t.present);
  EXPECT_EQ(t.visible_pixels, 0u);
}

TEST_F(SimTof, CameraToDisplayMatchesTheScene) {
  SimConfig c;
  c.noise = false;
  auto cam = makeCamera(c);
  const hal::Pose c2d = cam->cameraToDisplay();
  // Orthogonal with determinant -1: the display frame (x right, y up, z away from the viewer) is left-handed.
  const auto& r = c2d.r;
  const float det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1]) -
                    r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0]) +
                    r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
  EXPECT_NEAR(det, -1.0f, 1e-5f);
  const hal::Vec3 cam_pos = c2d.apply({0, 0, 0});
  EXPECT_NEAR(cam_pos.y, drv::sim::kCameraInDisplay.y, 1e-6f);
  const hal::Vec3 axis = c2d.rotate({0, 0, 1});  // looking down (y < 0) and behind the display (z > 0)
  EXPECT_LT(axis.y, -0.7f);
  EXPECT_GT(axis.z, 0.4f);
  const hal::Vec3 image_right = c2d.rotate({1, 0, 0});
  EXPECT_NEAR(image_right.x, 1.0f, 1e-6f);
  // The inverse really is the inverse.
  const hal::Pose d2c = drv::sim::kioskDisplayToCamera();
  const hal::Vec3 q = d2c.apply(c2d.apply({0.1f, -0.2f, 0.3f}));
  EXPECT_NEAR(q.x, 0.1f, 1e-6f);
  EXPECT_NEAR(q.y, -0.2f, 1e-6f);
  EXPECT_NEAR(q.z, 0.3f, 1e-6f);

  cam->render(10, *fa_, nullptr, la_.get());  // no hand: background only
  uint32_t table = 0, wall = 0;
  for (uint32_t p = 0; p < kN; ++p) {
    if ((la_->label[p] & PixelLabels::kMixed) != 0 || fa_->amplitude[p] == 0) continue;
    const hal::Vec3 d = c2d.apply({fa_->x[p], fa_->y[p], fa_->z[p]});
    if (surf(*la_, p) == drv::sim::kSurfTable) {
      ++table;
      EXPECT_NEAR(d.y, drv::sim::kTableY, 2e-3f);
    } else if (surf(*la_, p) == drv::sim::kSurfWall) {
      ++wall;
      EXPECT_NEAR(d.z, drv::sim::kWallZ, 2e-3f);
    }
  }
  EXPECT_GT(table, kN / 2);
  EXPECT_GT(wall, kN / 20);
}

TEST_F(SimTof, FrameFieldsAreFilledConsistently) {
  auto cam = makeCamera(SimConfig{});
  cam->render(kFrameMid, *fa_, nullptr, la_.get());
  EXPECT_EQ(fa_->width, kW);
  EXPECT_EQ(fa_->height, kH);
  EXPECT_EQ(fa_->seq, kFrameMid);
  EXPECT_EQ(fa_->t_capture_ns, int64_t{kFrameMid} * kPeriod);
  EXPECT_FLOAT_EQ(fa_->intrinsics.fx, drv::sim::kFx);
  EXPECT_FLOAT_EQ(fa_->intrinsics.cy, drv::sim::kCy);
  uint32_t no_return = 0;
  for (uint32_t v = 0; v < kH; ++v) {
    for (uint32_t u = 0; u < kW; ++u) {
      const uint32_t p = v * kW + u;
      ASSERT_TRUE(std::isfinite(fa_->x[p]) && std::isfinite(fa_->y[p]) && std::isfinite(fa_->z[p]));
      if (fa_->amplitude[p] == 0) {
        ++no_return;
        EXPECT_EQ(fa_->z[p], 0.0f);
        EXPECT_EQ(fa_->distance_m[p], 0.0f);
        continue;
      }
      const float z = fa_->z[p];
      ASSERT_GT(z, 0.0f);
      EXPECT_NEAR(fa_->x[p], (static_cast<float>(u) - drv::sim::kCx) * z / drv::sim::kFx, 1e-5f);
      EXPECT_NEAR(fa_->y[p], (static_cast<float>(v) - drv::sim::kCy) * z / drv::sim::kFy, 1e-5f);
      EXPECT_NEAR(std::sqrt(fa_->x[p] * fa_->x[p] + fa_->y[p] * fa_->y[p] + z * z), fa_->distance_m[p], 1e-5f);
    }
  }
  // Beyond the back board's edges (top corners) nothing returns within range.
  EXPECT_GT(no_return, 200u);
  EXPECT_EQ(surf(*la_, 0), drv::sim::kSurfNone);
  const hal::TofDeviceInfo info = cam->info();
  EXPECT_STREQ(info.serial, "SIM-0001");
  EXPECT_EQ(info.width, kW);
  EXPECT_FLOAT_EQ(info.intrinsics.fx, drv::sim::kFx);
}

double weakFraction(const hal::TofFrame& f) {
  uint32_t weak = 0;
  for (uint32_t p = 0; p < kN; ++p) weak += f.amplitude[p] < drv::sim::kRecommendedAmplitudeThreshold ? 1u : 0u;
  return static_cast<double>(weak) / kN;
}

TEST_F(SimTof, WeakPixelFractionIsLikeThePaper) {
  auto cam = makeCamera(SimConfig{});
  HandTruth t;
  cam->render(kFrameClose, *fa_, &t, la_.get());
  ASSERT_TRUE(t.present);
  EXPECT_NEAR(hal::norm(t.palm_centre), 0.21f, 0.03f);
  const double weak_close = weakFraction(*fa_);
  EXPECT_GT(weak_close, 0.55);  // the paper: ~69% with the hand 20 cm away
  EXPECT_LT(weak_close, 0.80);
  // The hand itself is strong; background strong enough to pass is a minority (the z-test's ~10%).
  uint32_t hand = 0, hand_strong = 0, bg_strong = 0;
  for (uint32_t p = 0; p < kN; ++p) {
    const bool strong = fa_->amplitude[p] >= drv::sim::kRecommendedAmplitudeThreshold;
    if (drv::sim::isHandOrArm(surf(*la_, p))) {
      ++hand;
      hand_strong += strong ? 1u : 0u;
    } else {
      bg_strong += strong ? 1u : 0u;
    }
  }
  EXPECT_GT(hand_strong, hand * 95 / 100);
  EXPECT_GT(bg_strong, kN / 50);
  EXPECT_LT(bg_strong, kN / 6);
  RecordProperty("weak_fraction_close", std::to_string(weak_close));

  cam->render(kFrameMid, *fa_, &t);
  ASSERT_TRUE(t.present);
  const double weak_mid = weakFraction(*fa_);
  EXPECT_GT(weak_mid, 0.50);
  EXPECT_LT(weak_mid, 0.85);
  EXPECT_GT(weak_mid, weak_close);  // a farther hand covers fewer pixels

  // Hand amplitudes at ~0.3 m are in the low thousands; the background is far lower.
  cam->render(130, *fa_, &t, la_.get());
  double hand_sum = 0, bg_sum = 0;
  uint32_t hn = 0, bn = 0;
  for (uint32_t p = 0; p < kN; ++p) {
    if ((la_->label[p] & (PixelLabels::kMixed | PixelLabels::kSpeck)) != 0) continue;
    const uint8_t s = surf(*la_, p);
    if (s == drv::sim::kSurfPalm) {
      hand_sum += fa_->amplitude[p];
      ++hn;
    } else if (s == drv::sim::kSurfTable || s == drv::sim::kSurfWall) {
      bg_sum += fa_->amplitude[p];
      ++bn;
    }
  }
  ASSERT_GT(hn, 500u);
  ASSERT_GT(bn, 10000u);
  EXPECT_GT(hand_sum / hn, 1000.0);
  EXPECT_LT(hand_sum / hn, 3000.0);
  EXPECT_LT(bg_sum / bn, 300.0);
}

TEST_F(SimTof, FlyingPixelsAtHandEdges) {
  SimConfig c;
  c.noise = false;
  auto cam = makeCamera(c);
  cam->render(kFrameMid, *fa_, nullptr, la_.get());
  // A flying pixel: mixed, and its depth lies clearly between the pure hand and pure background beside it.
  uint32_t flying = 0;
  for (uint32_t v = 2; v + 2 < kH; ++v) {
    for (uint32_t u = 2; u + 2 < kW; ++u) {
      const uint32_t p = v * kW + u;
      if ((la_->label[p] & PixelLabels::kMixed) == 0 || fa_->amplitude[p] == 0) continue;
      float hand_min = 1e9f, bg_max = 0;
      for (uint32_t dv = 0; dv < 5; ++dv) {
        for (uint32_t du = 0; du < 5; ++du) {
          const uint32_t q = (v + dv - 2) * kW + (u + du - 2);
          if ((la_->label[q] & PixelLabels::kMixed) != 0 || fa_->amplitude[q] == 0) continue;
          if (drv::sim::isHandOrArm(surf(*la_, q))) hand_min = std::min(hand_min, fa_->distance_m[q]);
          else bg_max = std::max(bg_max, fa_->distance_m[q]);
        }
      }
      if (fa_->distance_m[p] > hand_min + 0.03f && fa_->distance_m[p] < bg_max - 0.03f) ++flying;
    }
  }
  EXPECT_GT(flying, 100u);
  RecordProperty("flying_pixels", std::to_string(flying));
}

TEST_F(SimTof, DepthNoiseIsMillimetresOnTheHandAndGrowsWhenWeak) {
  SimConfig c;
  auto noisy = makeCamera(c);
  c.noise = false;
  auto clean = makeCamera(c);
  noisy->render(kFrameMid, *fa_, nullptr, la_.get());
  clean->render(kFrameMid, *fb_, nullptr, lb_.get());
  double hand_sq = 0, bg_sq = 0;
  uint32_t hn = 0, bn = 0;
  for (uint32_t p = 0; p < kN; ++p) {
    if (((la_->label[p] | lb_->label[p]) & (PixelLabels::kMixed | PixelLabels::kSpeck)) != 0) continue;
    if (fa_->amplitude[p] == 0 || fb_->amplitude[p] == 0) continue;
    const double e = static_cast<double>(fa_->distance_m[p]) - fb_->distance_m[p];
    const uint8_t s = surf(*lb_, p);
    if (drv::sim::isHandOrArm(s)) {
      hand_sq += e * e;
      ++hn;
    } else if (fb_->amplitude[p] < drv::sim::kRecommendedAmplitudeThreshold) {
      bg_sq += e * e;
      ++bn;
    }
  }
  ASSERT_GT(hn, 2000u);
  ASSERT_GT(bn, 10000u);
  const double hand_rms = std::sqrt(hand_sq / hn), bg_rms = std::sqrt(bg_sq / bn);
  EXPECT_GT(hand_rms, 0.0005);
  EXPECT_LT(hand_rms, 0.006);
  EXPECT_GT(bg_rms, 0.02);  // weak pixels: centimetres
  RecordProperty("hand_depth_rms_mm", std::to_string(hand_rms * 1000));
  RecordProperty("weak_bg_depth_rms_mm", std::to_string(bg_rms * 1000));
}

TEST_F(SimTof, OutlierSpecksAreRareAndSomePassTheThreshold) {
  auto cam = makeCamera(SimConfig{});
  uint32_t specks = 0, strong = 0;
  for (uint32_t f = kFrameMid; f < kFrameMid + 3; ++f) {
    cam->render(f, *fa_, nullptr, la_.get());
    for (uint32_t p = 0; p < kN; ++p) {
      if ((la_->label[p] & PixelLabels::kSpeck) == 0) continue;
      ++specks;
      strong += fa_->amplitude[p] >= drv::sim::kRecommendedAmplitudeThreshold ? 1u : 0u;
      EXPECT_GT(fa_->z[p], 0.0f);
    }
  }
  // 0.2% of 3 x 40,000 pixels = 240 expected.
  EXPECT_GT(specks, 120u);
  EXPECT_LT(specks, 400u);
  EXPECT_GT(strong, specks / 5);
  EXPECT_LT(strong, specks);
}

TEST_F(SimTof, PollPacesFramesByTheClockAndSkipsWhenLate) {
  auto cam = makeCamera(SimConfig{});
  EXPECT_EQ(cam->poll(*fa_), fw::Status::NotReady);  // not streaming
  ASSERT_EQ(cam->open(), fw::Status::Ok);
  ASSERT_EQ(cam->startStream(), fw::Status::Ok);
  const int64_t t0 = clock_.nowNs();

  ASSERT_EQ(cam->poll(*fa_), fw::Status::Ok);  // frame 0 is due at t0
  EXPECT_EQ(fa_->seq, 0u);
  EXPECT_EQ(fa_->t_capture_ns, t0);
  EXPECT_EQ(cam->poll(*fa_), fw::Status::NotReady);
  clock_.advanceNs(kPeriod - 1);
  EXPECT_EQ(cam->poll(*fa_), fw::Status::NotReady);
  clock_.advanceNs(1);
  ASSERT_EQ(cam->poll(*fa_), fw::Status::Ok);
  EXPECT_EQ(fa_->seq, 1u);
  EXPECT_EQ(fa_->t_capture_ns, t0 + kPeriod);

  // Late by several periods: the frame of the current time, the missed ones skipped.
  clock_.advanceNs(5 * kPeriod + kPeriod / 2);
  ASSERT_EQ(cam->poll(*fa_), fw::Status::Ok);
  EXPECT_EQ(fa_->seq, 6u);
  EXPECT_EQ(fa_->t_capture_ns, t0 + 6 * kPeriod);
  EXPECT_EQ(cam->poll(*fa_), fw::Status::NotReady);

  // poll() delivers exactly what render() gives, and lastTruth() is that frame's truth.
  HandTruth t;
  cam->render(6, *fb_, &t);
  fb_->t_capture_ns += t0;
  EXPECT_TRUE(samePlanes(*fa_, *fb_));
  EXPECT_EQ(cam->lastTruth().frame_index, 6u);
  EXPECT_EQ(cam->lastTruth().visible_pixels, t.visible_pixels);

  cam->stopStream();
  clock_.advanceNs(kPeriod);
  EXPECT_EQ(cam->poll(*fa_), fw::Status::NotReady);
  ASSERT_EQ(cam->startStream(), fw::Status::Ok);  // numbering restarts
  ASSERT_EQ(cam->poll(*fa_), fw::Status::Ok);
  EXPECT_EQ(fa_->seq, 0u);
  cam->close();
}

TEST(SimTofHeapCounter, CountsAllocations) {
  // The counter itself must see allocations, or the zero below proves nothing.
  alloc_counter::arm();
  int* volatile p = new int(7);  // volatile: the compiler may not elide the pair
  void* volatile q = std::malloc(16);
  alloc_counter::disarm();
  delete p;
  std::free(q);
  EXPECT_EQ(alloc_counter::count(), 2u);
}

TEST_F(SimTof, RenderAndPollMakeNoHeapAllocation) {
  auto cam = makeCamera(SimConfig{});
  HandTruth t;
  ASSERT_EQ(cam->startStream(), fw::Status::Ok);
  ASSERT_EQ(cam->poll(*fa_), fw::Status::Ok);  // first calls: any lazy initialisation happens here
  cam->render(kFrameClose, *fb_, &t, la_.get());

  alloc_counter::arm();
  for (uint32_t i = 0; i < 3; ++i) {
    cam->render(kFrameMid + i, *fb_, &t, la_.get());
    cam->render(10 + i, *fb_, nullptr);
    clock_.advanceNs(kPeriod);
    (void)cam->poll(*fa_);
    (void)cam->poll(*fa_);  // NotReady path
    t = cam->lastTruth();
  }
  alloc_counter::disarm();
  EXPECT_EQ(alloc_counter::count(), 0u);
}

}  // namespace
