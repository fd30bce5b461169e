// One Euro filter, head geometry, the head tracker's hold / ease-back, face tracking on a still face
// (jitter with and without the filter), the face thread (zero allocations per frame, counted), the
// simulated viewer.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <new>
#include <thread>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_viewer.hpp"
#include "rt_pipeline/face/face_service.hpp"
#include "tests/rt_pipeline/face/face_data.hpp"

#include "tests/rt_pipeline/face/alloc_count.hpp"

namespace {

using rt::face::FaceBox;
using rt::face::OneEuroFilter;
using rt::face::OneEuroParams;

constexpr int64_t kFrameNs = 33'333'333;

// ---------------------------------------------------------------- One Euro filter

TEST(OneEuro, FirstSamplePassesAndConstantStays) {
  OneEuroFilter f(OneEuroParams{1.0f, 0.5f, 1.0f});
  EXPECT_FALSE(f.initialised());
  EXPECT_FLOAT_EQ(f.filter(3.5f, 0), 3.5f);
  for (int i = 1; i < 50; ++i) EXPECT_FLOAT_EQ(f.filter(3.5f, i * kFrameNs), 3.5f);
  EXPECT_FLOAT_EQ(f.speed(), 0.0f);
}

TEST(OneEuro, AlphaIsTheFirstOrderLowPass) {
  // tau = 1 / (2 pi fc); alpha = 1 / (1 + tau / dt).
  const float fc = 1.0f, dt = 0.02f;
  const float tau = 1.0f / (2.0f * 3.14159265f * fc);
  EXPECT_NEAR(rt::face::oneEuroAlpha(fc, dt), 1.0f / (1.0f + tau / dt), 1e-6f);
  EXPECT_LT(rt::face::oneEuroAlpha(0.5f, dt), rt::face::oneEuroAlpha(5.0f, dt));
}

TEST(OneEuro, WithoutBetaAStepDecaysGeometrically) {
  const OneEuroParams p{2.0f, 0.0f, 1.0f};
  OneEuroFilter f(p);
  f.filter(0.0f, 0);
  const float a = rt::face::oneEuroAlpha(p.min_cutoff_hz, 1.0f / 30.0f);
  for (int n = 1; n <= 30; ++n) {
    const float y = f.filter(1.0f, n * kFrameNs);
    EXPECT_NEAR(y, 1.0f - std::pow(1.0f - a, static_cast<float>(n)), 2e-4f) << n;
  }
}

TEST(OneEuro, BetaCutsTheLagOfAMovingSignal) {
  // A ramp at 0.5 units/s: the lag behind it is smaller with beta > 0.
  OneEuroFilter slow(OneEuroParams{1.0f, 0.0f, 1.0f}), fast(OneEuroParams{1.0f, 10.0f, 1.0f});
  float ls = 0, lf = 0;
  for (int i = 0; i <= 90; ++i) {
    const float x = 0.5f * static_cast<float>(i) / 30.0f;
    ls = x - slow.filter(x, i * kFrameNs);
    lf = x - fast.filter(x, i * kFrameNs);
  }
  EXPECT_GT(ls, 0.05f);
  EXPECT_LT(lf, 0.5f * ls);
  EXPECT_GT(fast.speed(), 0.2f);  // speed estimate (from the filtered value, as in the reference design)
}

TEST(OneEuro, RefusesStaleTimestampsAndNaN) {
  OneEuroFilter f(OneEuroParams{1.0f, 0.0f, 1.0f});
  f.filter(1.0f, 1000);
  EXPECT_FLOAT_EQ(f.filter(5.0f, 1000), 1.0f);
  EXPECT_FLOAT_EQ(f.filter(5.0f, 999), 1.0f);
  EXPECT_FLOAT_EQ(f.filter(std::nanf(""), 2000), 1.0f);
  EXPECT_EQ(f.refused(), 3u);
  EXPECT_GT(f.filter(5.0f, 1000 + kFrameNs), 1.0f);
  f.reset();
  EXPECT_FLOAT_EQ(f.filter(-2.0f, 0), -2.0f);
}

// ---------------------------------------------------------------- head geometry

TEST(HeadPose, DistanceFromBoxWidthAndAxes) {
  rt::face::HeadCalibration cal;
  const auto& k = cal.intrinsics;
  // A 100 px box whose centre and eye line fall on the principal point.
  const int w = 100;
  FaceBox b{static_cast<int>(k.cx + 0.5f - w / 2.0f), 0, w, w, 0};
  b.y = static_cast<int>(std::lround(k.cy + 0.5f - cal.model.eye_line * w));
  const auto cam = rt::face::headInCamera(b, cal);
  ASSERT_TRUE(cam.ok());
  const float z = k.fx * cal.model.face_width_m / w;
  EXPECT_NEAR(cam.value().z, z, 1e-4f);
  EXPECT_NEAR(cam.value().x, 0.0f, 2e-3f);
  EXPECT_NEAR(cam.value().y, 0.0f, 3e-3f);
  const auto d = rt::face::headInDisplay(b, cal);
  ASSERT_TRUE(d.ok());
  EXPECT_NEAR(d.value().z, -z, 1e-4f);     // in front of the display
  EXPECT_NEAR(d.value().y, 0.20f, 3e-3f);  // at the webcam's height
  // Half the box width: twice as far.
  FaceBox far = b;
  far.w = far.h = w / 2;
  EXPECT_NEAR(rt::face::headInCamera(far, cal).value().z, 2 * z, 1e-4f);
  // The box moves to the image's right: the viewer moved to their left (display -x).
  FaceBox right = b;
  right.x += 50;
  const auto dr = rt::face::headInDisplay(right, cal);
  EXPECT_NEAR(dr.value().x, -50.0f * z / k.fx, 1e-4f);
  // Lower in the image: lower in front of the display.
  FaceBox low = b;
  low.y += 40;
  EXPECT_LT(rt::face::headInDisplay(low, cal).value().y, d.value().y - 0.01f);
}

TEST(HeadPose, SameHeadAtHalfResolution) {
  rt::face::HeadCalibration full, half;
  half.intrinsics = full.intrinsics.scaledTo(320, 240);
  const FaceBox b{300, 150, 80, 80, 0}, bh{150, 75, 40, 40, 0};
  const auto a = rt::face::headInDisplay(b, full).value(), c = rt::face::headInDisplay(bh, half).value();
  EXPECT_NEAR(a.x, c.x, 2e-3f);
  EXPECT_NEAR(a.y, c.y, 2e-3f);
  EXPECT_NEAR(a.z, c.z, 1e-4f);
}

TEST(HeadPose, EyesAndBadInput) {
  const rt::EyePositions e = rt::face::eyesAround({0.1f, 0.05f, -0.7f}, 0.064f, 42, 1);
  EXPECT_NEAR(e.right.x - e.left.x, 0.064f, 1e-6f);
  EXPECT_NEAR(0.5f * (e.right.x + e.left.x), 0.1f, 1e-6f);
  EXPECT_FLOAT_EQ(e.left.z, -0.7f);
  EXPECT_EQ(e.t_ns, 42);
  rt::face::HeadCalibration cal;
  EXPECT_EQ(rt::face::headInCamera({0, 0, 0, 10, 0}, cal).status(), fw::Status::InvalidArg);
  cal.intrinsics.fx = 0;
  EXPECT_EQ(rt::face::headInCamera({0, 0, 10, 10, 0}, cal).status(), fw::Status::InvalidArg);
}

// ---------------------------------------------------------------- head tracker

TEST(HeadTracker, HoldsThenEasesBackToTheDefault) {
  rt::face::HeadTrackerParams p;
  rt::face::HeadTracker h(p);
  const hal::Vec3 at{0.15f, 0.05f, -0.5f};
  int64_t t = 0;
  rt::EyePositions e;
  for (int i = 0; i < 30; ++i, t += kFrameNs) e = h.update(true, at, t, t, 0.063f);
  EXPECT_EQ(e.tracked, 1);
  EXPECT_NEAR(0.5f * (e.left.x + e.right.x), 0.15f, 1e-3f);
  const int64_t last = t - kFrameNs;
  e = h.update(false, {}, last + p.hold_ns / 2, last + p.hold_ns / 2, 0.063f);
  EXPECT_EQ(e.tracked, 1);
  EXPECT_NEAR(e.left.z, -0.5f, 1e-3f);
  e = h.update(false, {}, 0, last + p.hold_ns + p.ease_ns / 2, 0.063f);
  EXPECT_EQ(e.tracked, 0);
  const float mid = 0.5f * (e.left.x + e.right.x);
  EXPECT_NEAR(mid, 0.075f, 2e-3f);  // smoothstep(0.5) = 0.5 of the way
  e = h.update(false, {}, 0, last + p.hold_ns + p.ease_ns + 1, 0.063f);
  EXPECT_NEAR(e.left.z, p.default_head.z, 1e-5f);
  EXPECT_NEAR(0.5f * (e.left.x + e.right.x), p.default_head.x, 1e-5f);
  // Re-acquired far away after the hold: no slow slide from the old position.
  const int64_t t2 = last + 5'000'000'000;
  e = h.update(true, {-0.2f, 0.0f, -0.8f}, t2, t2, 0.063f);
  EXPECT_NEAR(0.5f * (e.left.x + e.right.x), -0.2f, 1e-4f);
}

TEST(HeadTracker, PredictsAMovingHeadToDisplayTime) {
  rt::face::HeadTrackerParams p;
  rt::face::HeadTracker h(p);
  rt::EyePositions e;
  const float v = 0.3f;  // m/s to the right
  for (int i = 0; i < 60; ++i) {
    const int64_t t = i * kFrameNs;
    e = h.update(true, {v * static_cast<float>(t) * 1e-9f, 0, -0.6f}, t, t + 50'000'000, 0.063f);
  }
  const float truth_at_show = v * (59 * kFrameNs + 50'000'000) * 1e-9f;
  const float predicted = 0.5f * (e.left.x + e.right.x);
  EXPECT_NEAR(predicted, truth_at_show, 0.01f);
  EXPECT_GT(predicted, h.filtered().x + 0.01f);  // ahead of the filtered (capture-time) position
}

TEST(HeadTracker, NoFaceYetIsTheDefault) {
  rt::face::HeadTracker h;
  const rt::EyePositions e = h.update(false, {}, 0, 0, 0.063f);
  EXPECT_EQ(e.tracked, 0);
  EXPECT_FLOAT_EQ(e.left.z, -0.60f);
  const rt::EyePositions n = h.update(true, {std::nanf(""), 0, 0}, 0, 0, 0.063f);
  EXPECT_EQ(n.tracked, 0);
}

// ---------------------------------------------------------------- tracking a still face

bool haveData() { return !facetest::readLabels().empty(); }

// A deterministic noise source (sensor noise on a still scene).
struct Lcg {
  uint32_t s = 12345;
  int next(int amp) {
    s = s * 1664525u + 1013904223u;
    return static_cast<int>((s >> 16) % static_cast<uint32_t>(2 * amp + 1)) - amp;
  }
};

void noisyFrame(const fw::io::Image8& img, Lcg& rng, int amp, hal::VideoFrame* f) {
  f->width = img.width;
  f->height = img.height;
  for (size_t i = 0; i < img.pixels.size(); ++i)
    f->luma[i] = static_cast<uint8_t>(std::clamp(img.pixels[i] + rng.next(amp), 0, 255));
}

struct Jitter {
  double sx = 0, sy = 0, sz = 0;
  int found = 0;
};

Jitter stillFaceJitter(bool smoothing, int frames) {
  fw::io::Image8 img;
  EXPECT_TRUE(facetest::loadPgm("2008_001009.pgm", &img));
  auto tracker = std::make_unique<rt::face::FaceTracker>();
  EXPECT_EQ(tracker->init(rt::face::kHaarFrontalFaceAlt, rt::face::FaceTrackerParams{}), fw::Status::Ok);
  rt::face::HeadTrackerParams hp;
  hp.smoothing = smoothing;
  rt::face::HeadTracker head(hp);
  rt::face::HeadCalibration cal;
  cal.intrinsics = cal.intrinsics.scaledTo(img.width * 2, img.height);  // keep square pixels for 360x480
  cal.intrinsics.cx = (img.width - 1) / 2.0f;
  cal.intrinsics.cy = (img.height - 1) / 2.0f;
  auto frame = std::make_unique<hal::VideoFrame>();
  Lcg rng;
  std::vector<hal::Vec3> pos;
  Jitter j;
  for (int i = 0; i < frames; ++i) {
    noisyFrame(img, rng, 12, frame.get());
    rt::face::FaceObservation obs;
    EXPECT_EQ(tracker->update({frame->luma.data(), frame->width, frame->height, frame->width}, &obs), fw::Status::Ok);
    const int64_t t = i * kFrameNs;
    hal::Vec3 h{};
    if (obs.found) {
      ++j.found;
      h = rt::face::headInDisplay(obs.box, cal).value();
    }
    const rt::EyePositions e = head.update(obs.found, h, t, t, 0.063f);
    if (i >= 10) pos.push_back(0.5f * (e.left + e.right));
  }
  hal::Vec3 m{};
  for (const auto& p : pos) m = m + p;
  m = (1.0f / static_cast<float>(pos.size())) * m;
  for (const auto& p : pos) {
    j.sx += (p.x - m.x) * (p.x - m.x);
    j.sy += (p.y - m.y) * (p.y - m.y);
    j.sz += (p.z - m.z) * (p.z - m.z);
  }
  j.sx = std::sqrt(j.sx / pos.size());
  j.sy = std::sqrt(j.sy / pos.size());
  j.sz = std::sqrt(j.sz / pos.size());
  return j;
}

TEST(FaceTracking, StillFaceJitterWithAndWithoutTheFilter) {
  if (!haveData()) GTEST_SKIP() << "no labelled faces at " << facetest::facesDir();
#ifdef BACKREACH_EMULATED
  const int frames = 40;  // under qemu: 40 frames instead of 90
#else
  const int frames = 90;
#endif
  const Jitter raw = stillFaceJitter(false, frames), filt = stillFaceJitter(true, frames);
  std::printf(
      "[ figures  ] still face, %d frames, noise +-12 grey levels: head jitter (std, mm) raw x %.2f y %.2f z %.2f;"
      " One Euro x %.2f y %.2f z %.2f\n",
      frames, raw.sx * 1e3, raw.sy * 1e3, raw.sz * 1e3, filt.sx * 1e3, filt.sy * 1e3, filt.sz * 1e3);
  EXPECT_EQ(raw.found, frames);
  EXPECT_EQ(filt.found, frames);
  const double r = raw.sx + raw.sy + raw.sz, f = filt.sx + filt.sy + filt.sz;
  ASSERT_GT(r, 1e-4) << "the noise should make the raw boxes jitter; nothing to compare otherwise";
  EXPECT_LT(f, 0.5 * r);
}

TEST(FaceTracking, AcquiresTracksAndReacquires) {
  if (!haveData()) GTEST_SKIP() << "no labelled faces at " << facetest::facesDir();
  fw::io::Image8 img;
  ASSERT_TRUE(facetest::loadPgm("2008_001009.pgm", &img));
  auto tracker = std::make_unique<rt::face::FaceTracker>();
  rt::face::FaceTrackerParams p;
  ASSERT_EQ(tracker->init(rt::face::kHaarFrontalFaceAlt, p), fw::Status::Ok);
  const rt::face::GrayView v = facetest::view(img);
  rt::face::FaceObservation acq, trk;
  ASSERT_EQ(tracker->update(v, &acq), fw::Status::Ok);
  EXPECT_EQ(acq.full_frame, 1);
  ASSERT_EQ(acq.found, 1);
  EXPECT_EQ(acq.state, rt::face::FaceTrackState::Tracking);
  // The largest labelled face (90 px) is the viewer.
  EXPECT_GE(rt::face::iou(acq.box, FaceBox{125, 214, 90, 91, 0}), 0.5f);
  ASSERT_EQ(tracker->update(v, &trk), fw::Status::Ok);
  EXPECT_EQ(trk.full_frame, 0);
  EXPECT_EQ(trk.found, 1);
  EXPECT_GE(rt::face::iou(trk.box, acq.box), 0.7f);
  EXPECT_LT(trk.stats.windows * 5, acq.stats.windows);
  std::printf("[ figures  ] windows per frame: acquisition %u, tracking %u\n", acq.stats.windows, trk.stats.windows);
  // The face leaves (blank frames): lost after lost_after frames, then full-frame search again.
  std::vector<uint8_t> blank(img.pixels.size(), 90);
  const rt::face::GrayView bv{blank.data(), img.width, img.height, img.width};
  rt::face::FaceObservation o;
  for (uint32_t i = 0; i < p.lost_after; ++i) {
    ASSERT_EQ(tracker->update(bv, &o), fw::Status::Ok);
    EXPECT_EQ(o.found, 0);
    EXPECT_EQ(o.full_frame, 0);
  }
  EXPECT_EQ(o.state, rt::face::FaceTrackState::Acquiring);
  ASSERT_EQ(tracker->update(v, &o), fw::Status::Ok);
  EXPECT_EQ(o.full_frame, 1);
  EXPECT_EQ(o.found, 1);
  // Bad input is an error, not a crash.
  EXPECT_EQ(tracker->update({nullptr, 10, 10, 10}, &o), fw::Status::InvalidArg);
}

// ---------------------------------------------------------------- the face thread

// Serves one still photo as webcam frames at 30 fps (optionally failing).
class PhotoCamera final : public hal::VideoCamera {
 public:
  explicit PhotoCamera(const fw::io::Image8& img) : img_(img) {}
  fw::Status open() override { return fw::Status::Ok; }
  void close() override {}
  fw::Status startStream() override { return fw::Status::Ok; }
  void stopStream() override {}
  hal::VideoDeviceInfo info() const override { return {}; }
  hal::VideoCameraCounters counters() const override { return {}; }
  fw::Status waitFrame(hal::VideoFrame& out, int64_t) override {
    if (fail != fw::Status::Ok) return fail;
    out.width = img_.width;
    out.height = img_.height;
    std::copy(img_.pixels.begin(), img_.pixels.end(), out.luma.begin());
    out.sequence = ++seq_;
    out.t_capture_ns = int64_t{seq_} * kFrameNs;
    out.timestamp_monotonic = 1;
    if (pace) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    return fw::Status::Ok;
  }
  fw::Status fail = fw::Status::Ok;
  bool pace = false;

 private:
  const fw::io::Image8& img_;
  uint32_t seq_ = 0;
};

TEST(FaceService, PublishesEyesAndAllocatesNothingPerFrame) {
  if (!haveData()) GTEST_SKIP() << "no labelled faces at " << facetest::facesDir();
  fw::io::Image8 img;
  ASSERT_TRUE(facetest::loadPgm("2008_001322.pgm", &img));  // 500x375, faces of 63..90 px
  PhotoCamera cam(img);
  drv::ManualClock clock;
  auto slot = std::make_unique<fw::LatestSlot<rt::EyePositions>>();
  auto svc = std::make_unique<rt::face::FaceService>(cam, clock, *slot);
  rt::face::FaceServiceParams p;
  p.calibration.intrinsics = p.calibration.intrinsics.scaledTo(500, 375);
  ASSERT_EQ(svc->init(p), fw::Status::Ok);
  ASSERT_EQ(svc->step(), fw::Status::Ok);  // warm-up: acquisition
  ASSERT_EQ(svc->step(), fw::Status::Ok);
  facetest::armAllocCount(true);
  for (int i = 0; i < 5; ++i) ASSERT_EQ(svc->step(), fw::Status::Ok);
  facetest::armAllocCount(false);
  EXPECT_EQ(facetest::allocCount(), 0u);
  ASSERT_TRUE(slot->update());
  const rt::EyePositions e = slot->front();
  EXPECT_EQ(e.tracked, 1);
  EXPECT_LT(e.left.z, -0.3f);  // in front of the display, at a plausible distance
  EXPECT_GT(e.left.z, -3.0f);
  EXPECT_NEAR(e.right.x - e.left.x, p.calibration.model.ipd_m, 1e-5f);
  EXPECT_EQ(e.t_ns, 7 * kFrameNs + p.display_latency_ns);
  const rt::face::FaceServiceStats st = svc->stats();
  EXPECT_EQ(st.frames, 7u);
  EXPECT_EQ(st.faces, 7u);
  EXPECT_EQ(st.full_frame, 1u);
  // Camera faults: still a publication each time (hold), counted.
  cam.fail = fw::Status::Timeout;
  EXPECT_EQ(svc->step(), fw::Status::Timeout);
  cam.fail = fw::Status::Disconnected;
  EXPECT_EQ(svc->step(), fw::Status::Disconnected);
  EXPECT_EQ(svc->stats().timeouts, 1u);
  EXPECT_EQ(svc->stats().camera_errors, 1u);
  EXPECT_EQ(svc->stats().published, 9u);
  EXPECT_TRUE(slot->update());
}

TEST(FaceService, RunsOnItsOwnThread) {
  if (!haveData()) GTEST_SKIP() << "no labelled faces at " << facetest::facesDir();
  fw::io::Image8 img;
  ASSERT_TRUE(facetest::loadPgm("2008_001322.pgm", &img));
  PhotoCamera cam(img);
  cam.pace = true;
  drv::PosixClock clock;
  auto slot = std::make_unique<fw::LatestSlot<rt::EyePositions>>();
  auto svc = std::make_unique<rt::face::FaceService>(cam, clock, *slot);
  rt::face::FaceServiceParams p;
  ASSERT_EQ(svc->init(p), fw::Status::Ok);
  svc->start();
  for (int i = 0; i < 600 && slot->published() < 5; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  svc->stop();
  EXPECT_GE(slot->published(), 5u);
  ASSERT_TRUE(slot->update());
  EXPECT_EQ(slot->front().tracked, 1);
}

TEST(FaceService, RefusesBadParams) {
  fw::io::Image8 img;
  PhotoCamera cam(img);
  drv::ManualClock clock;
  fw::LatestSlot<rt::EyePositions> slot;
  auto svc = std::make_unique<rt::face::FaceService>(cam, clock, slot);
  rt::face::FaceServiceParams p;
  p.cascade = nullptr;
  EXPECT_EQ(svc->init(p), fw::Status::InvalidArg);
  p = rt::face::FaceServiceParams{};
  p.frame_timeout_ns = 0;
  EXPECT_EQ(svc->init(p), fw::Status::InvalidArg);
  p = rt::face::FaceServiceParams{};
  p.tracker.lost_after = 0;
  EXPECT_EQ(svc->init(p), fw::Status::InvalidArg);
}

// ---------------------------------------------------------------- simulated viewer

TEST(SimViewer, ScriptedHeadPath) {
  const drv::sim::SimViewer v;
  const auto& c = v.config();
  float min_x = 1, max_x = -1;
  for (int64_t t = 0; t < c.loop_ns; t += 50'000'000) {
    const rt::EyePositions e = v.eyes(t);
    const bool away = t >= c.away_from_ns && t < c.away_to_ns;
    EXPECT_EQ(e.tracked, away ? 0 : 1) << t;
    if (away) {
      EXPECT_FLOAT_EQ(e.left.z, rt::EyePositions{}.left.z);
      continue;
    }
    EXPECT_NEAR(e.right.x - e.left.x, c.ipd_m, 1e-6f);
    EXPECT_LE(std::fabs(e.left.z - c.centre.z), c.depth_m + 1e-5f);
    min_x = std::min(min_x, 0.5f * (e.left.x + e.right.x));
    max_x = std::max(max_x, 0.5f * (e.left.x + e.right.x));
  }
  EXPECT_NEAR(max_x - min_x, 2 * c.sway_m, 0.01f);
  // Standing still: the same position throughout.
  const rt::EyePositions a = v.eyes(c.still_from_ns + 100'000'000), b = v.eyes(c.still_from_ns + 1'900'000'000);
  EXPECT_FLOAT_EQ(a.left.x, b.left.x);
  EXPECT_FLOAT_EQ(a.left.z, b.left.z);
  // Deterministic and periodic; published through the renderer's slot.
  EXPECT_FLOAT_EQ(v.eyes(1'234'567'890).left.x, v.eyes(1'234'567'890 + c.loop_ns).left.x);
  fw::LatestSlot<rt::EyePositions> slot;
  v.publish(777, slot);
  ASSERT_TRUE(slot.update());
  EXPECT_EQ(slot.front().t_ns, 777);
}

}  // namespace
