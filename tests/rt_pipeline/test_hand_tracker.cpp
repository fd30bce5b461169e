// rt::HandTracker (tracking by detection): the states (Acquired, Tracking, Coasting for lost_after_frames - 1
// frames without a detection, Lost, NoHand), re-acquisition after a loss, the gate it offers the cluster
// choice, the axes' signs kept from frame to frame, and the One Euro smoothing (jitter of a still hand damped,
// a fresh track unsmoothed). Boxes are built here; no pipeline runs.
#include <gtest/gtest.h>

#include <cmath>

#include "rt_pipeline/hand_box.hpp"
#include "rt_pipeline/hand_tracker.hpp"

namespace {

constexpr int64_t kPeriod = 45'000'000;

//! A hand-sized box at `c`: the long axis along +z (into the display with the identity pose), the middle
//! along +x.
rt::HandBox box(rt::Point c) {
  rt::HandBox b;
  b.centre = c;
  b.axes = {
      rt::Point{0, 0, 1},
      rt::Point{1, 0, 0},
      rt::Point{0, 1, 0}
  };  // right-handed: z x x = y
  b.extents = {0.18f, 0.09f, 0.03f};
  b.eigenvalues = {0.0009f, 0.000225f, 0.000025f};
  b.points = 400;
  rt::placeSpheres(b);
  return b;
}

struct Tracker {
  rt::PipelineParams p;
  rt::HandTracker t{p};
  int64_t now = 0;
  rt::FrameResult see(rt::Point c) { return step(true, box(c)); }
  rt::FrameResult miss(rt::NoHandReason why = rt::NoHandReason::NoCluster) { return step(false, {}, why); }
  rt::FrameResult step(bool detected, const rt::HandBox& b, rt::NoHandReason why = rt::NoHandReason::None) {
    rt::FrameResult r;
    now += kPeriod;
    t.update(detected, b, why, now, r);
    return r;
  }
};

TEST(HandTracker, AcquiresTracksCoastsThenLosesTheHand) {
  Tracker k;
  ASSERT_EQ(k.p.lost_after_frames, 3u);
  EXPECT_EQ(k.t.state(), rt::TrackState::NoHand);
  rt::FrameResult r = k.miss();
  EXPECT_EQ(r.state, rt::TrackState::NoHand);
  EXPECT_FALSE(r.hand);
  r = k.see({0, 0, 0.5f});
  EXPECT_EQ(r.state, rt::TrackState::Acquired);
  EXPECT_TRUE(r.hand);
  r = k.see({0, 0, 0.5f});
  EXPECT_EQ(r.state, rt::TrackState::Tracking);
  const rt::Point held = r.box.centre;
  // lost_after_frames - 1 frames without a detection: coasting, the last box held and reported.
  for (int i = 0; i < 2; ++i) {
    r = k.miss(rt::NoHandReason::TooFewPoints);
    EXPECT_EQ(r.state, rt::TrackState::Coasting) << i;
    EXPECT_TRUE(r.hand) << i;
    EXPECT_EQ(r.box.centre.z, held.z) << i;
    EXPECT_EQ(r.reason, rt::NoHandReason::TooFewPoints) << i;
  }
  r = k.miss(rt::NoHandReason::NoForeground);
  EXPECT_EQ(r.state, rt::TrackState::Lost);
  EXPECT_FALSE(r.hand);
  EXPECT_EQ(r.reason, rt::NoHandReason::NoForeground);  // the reason of the detection that failed last
  r = k.miss();
  EXPECT_EQ(r.state, rt::TrackState::NoHand);
}

TEST(HandTracker, ADetectionWhileCoastingResumesTheTrackAndResetsTheCount) {
  Tracker k;
  k.see({0, 0, 0.5f});
  k.miss();
  k.miss();  // one more miss would lose it
  rt::FrameResult r = k.see({0, 0, 0.5f});
  EXPECT_EQ(r.state, rt::TrackState::Tracking);  // the same track, not a new one
  r = k.miss();
  EXPECT_EQ(r.state, rt::TrackState::Coasting);
  r = k.miss();
  EXPECT_EQ(r.state, rt::TrackState::Coasting);  // the count started again
  r = k.miss();
  EXPECT_EQ(r.state, rt::TrackState::Lost);
}

TEST(HandTracker, ReacquiresAfterALossAsAFreshTrackWithoutTheOldFilterState) {
  Tracker k;
  for (int i = 0; i < 10; ++i) k.see({0, 0, 0.5f});
  for (int i = 0; i < 3; ++i) k.miss();
  ASSERT_EQ(k.t.state(), rt::TrackState::Lost);
  // Somewhere else: a fresh track starts at the new box itself, not smoothed from the old position.
  rt::FrameResult r = k.see({0.2f, 0.1f, 0.7f});
  EXPECT_EQ(r.state, rt::TrackState::Acquired);
  EXPECT_FLOAT_EQ(r.box.centre.x, 0.2f);
  EXPECT_FLOAT_EQ(r.box.centre.y, 0.1f);
  EXPECT_FLOAT_EQ(r.box.centre.z, 0.7f);
}

TEST(HandTracker, TheGateIsTheLastHandWhileATrackIsLive) {
  Tracker k;
  rt::Point g{9, 9, 9};
  EXPECT_FALSE(k.t.gate(g));
  k.see({0.1f, 0, 0.5f});
  ASSERT_TRUE(k.t.gate(g));
  EXPECT_FLOAT_EQ(g.x, 0.1f);
  k.miss();
  EXPECT_TRUE(k.t.gate(g));  // coasting: still gated on the held hand
  k.miss();
  k.miss();
  EXPECT_FALSE(k.t.gate(g));  // lost: every cluster is a candidate again
  Tracker off;
  off.p.tracking = false;
  off.see({0, 0, 0.5f});
  EXPECT_FALSE(off.t.gate(g));
}

TEST(HandTracker, WithoutTrackingEachFrameStandsAloneAndAMissLosesTheHand) {
  Tracker k;
  k.p.tracking = false;
  k.see({0, 0, 0.5f});
  rt::FrameResult r = k.see({0.01f, 0, 0.5f});
  EXPECT_FLOAT_EQ(r.box.centre.x, 0.01f);  // no smoothing
  r = k.miss();
  EXPECT_EQ(r.state, rt::TrackState::Lost);  // no coasting
  EXPECT_FALSE(r.hand);
}

TEST(HandTracker, TheJitterOfAStillHandIsDamped) {
  Tracker k;
  double raw_dev = 0, tracked_dev = 0;
  for (int i = 0; i < 60; ++i) {
    const float jitter = (i % 2 ? 1.0f : -1.0f) * 0.002f;  // +-2 mm, frame to frame
    const rt::FrameResult r = k.see({jitter, 0, 0.5f});
    if (i >= 20) {  // settled
      raw_dev += std::fabs(jitter);
      tracked_dev += std::fabs(r.box.centre.x);
    }
  }
  EXPECT_LT(tracked_dev, 0.5 * raw_dev);
}

TEST(HandTracker, AFastHandIsFollowedWithLittleLag) {
  Tracker k;
  for (int i = 0; i < 5; ++i) k.see({0, 0, 0.5f});
  rt::FrameResult r;
  for (int i = 1; i <= 10; ++i) r = k.see({0.02f * float(i), 0, 0.5f});  // 0.44 m/s along x
  EXPECT_GT(r.box.centre.x, 0.15f);  // within 5 cm of the raw 0.20 m after 10 frames
  EXPECT_LE(r.box.centre.x, 0.2f + 1e-4f);
}

TEST(HandTracker, TheAxesKeepTheirSignsFromFrameToFrame) {
  Tracker k;
  rt::FrameResult r = k.see({0, 0, 0.5f});
  ASSERT_GT(r.box.axes[0].z, 0.99f);
  // PCA hands the next frame's axes with arbitrary signs: the long and middle axes flipped.
  rt::HandBox flipped = box({0, 0, 0.5f});
  flipped.axes = {
      rt::Point{0,  0, -1},
      rt::Point{-1, 0, 0 },
      rt::Point{0,  1, 0 }
  };
  r = k.step(true, flipped);
  EXPECT_GT(r.raw.axes[0].z, 0.99f);
  EXPECT_GT(r.raw.axes[1].x, 0.99f);
  EXPECT_GT(r.box.axes[0].z, 0.99f);
  // Right-handed still: axes[2] = axes[0] x axes[1].
  const rt::Point c = hal::cross(r.raw.axes[0], r.raw.axes[1]);
  EXPECT_NEAR(hal::dot(c, r.raw.axes[2]), 1.0f, 1e-5f);
}

TEST(HandTracker, AFreshTrackPointsItsLongAxisIntoTheDisplayAndItsMiddleAxisToTheRight) {
  Tracker k;
  rt::HandBox b = box({0, 0, 0.5f});
  b.axes = {
      rt::Point{0,  0, -1},
      rt::Point{-1, 0, 0 },
      rt::Point{0,  1, 0 }
  };
  const rt::FrameResult r = k.step(true, b);
  EXPECT_EQ(r.state, rt::TrackState::Acquired);
  EXPECT_GT(r.raw.axes[0].z, 0.99f);
  EXPECT_GT(r.raw.axes[1].x, 0.99f);
}

}  // namespace
