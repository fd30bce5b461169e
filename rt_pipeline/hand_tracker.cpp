#include "rt_pipeline/hand_tracker.hpp"

#include <cmath>

#include "rt_pipeline/hand_box.hpp"

namespace rt {
namespace {
constexpr float kPi = 3.14159265358979f;
inline float smoothingAlpha(float cutoff_hz, float dt_s) {
  const float tau = 1.0f / (2.0f * kPi * cutoff_hz);
  return 1.0f / (1.0f + tau / dt_s);
}
}  // namespace

float OneEuro::filter(float x, float dt_s, float min_cutoff_hz, float beta, float dcutoff_hz) {
  if (!init_ || dt_s <= 0) {
    init_ = true;
    x_ = x;
    dx_ = 0;
    return x;
  }
  const float raw_dx = (x - x_) / dt_s;
  dx_ += smoothingAlpha(dcutoff_hz, dt_s) * (raw_dx - dx_);
  const float cutoff = min_cutoff_hz + beta * std::fabs(dx_);
  x_ += smoothingAlpha(cutoff, dt_s) * (x - x_);
  return x_;
}

void HandTracker::reset() {
  state_ = TrackState::NoHand;
  missed_ = 0;
  resetFilters();
}

void HandTracker::resetFilters() {
  for (int a = 0; a < 3; ++a) {
    centre_f_[a].reset();
    ext_f_[a].reset();
    axis0_f_[a].reset();
    axis1_f_[a].reset();
  }
}

bool HandTracker::gate(Point& centre) const {
  if (!p_.tracking || !live()) return false;
  centre = last_.centre;
  return true;
}

void HandTracker::orient(HandBox& box) const {
  // Flipping two axes keeps the frame right-handed.
  auto flip = [&](int a, int b) {
    box.axes[a] = -1.0f * box.axes[a];
    box.axes[b] = -1.0f * box.axes[b];
  };
  if (live()) {
    if (hal::dot(box.axes[0], last_.axes[0]) < 0) flip(0, 2);
    if (hal::dot(box.axes[1], last_.axes[1]) < 0) flip(1, 2);
  } else {
    // A fresh track: the long axis points into the space behind the display (the direction of reach),
    // the middle axis to the display's right.
    const Point reach = p_.camera_to_display.rotate(box.axes[0]);
    if (reach.z < 0) flip(0, 2);
    const Point side = p_.camera_to_display.rotate(box.axes[1]);
    if (side.x < 0) flip(1, 2);
  }
  placeSpheres(box);
}

void HandTracker::update(bool detected, const HandBox& raw_in, NoHandReason reason, int64_t t_ns, FrameResult& out) {
  if (detected) {
    HandBox raw = raw_in;
    orient(raw);
    out.raw = raw;
    const bool fresh = !live();
    if (fresh || !p_.tracking) resetFilters();
    const float dt = fresh ? 0.0f : float(double(t_ns - last_t_ns_) * 1e-9);
    HandBox s = raw;
    if (p_.tracking) {
      const float c[3] = {raw.centre.x, raw.centre.y, raw.centre.z};
      float f[3];
      // Centre speed drives all cut-offs, so the axes and extents follow a fast hand as quickly as its centre.
      for (int a = 0; a < 3; ++a)
        f[a] = centre_f_[a].filter(c[a], dt, p_.smooth_min_cutoff_hz, p_.smooth_beta, p_.smooth_dcutoff_hz);
      speed_ = std::sqrt(centre_f_[0].derivative() * centre_f_[0].derivative() +
                         centre_f_[1].derivative() * centre_f_[1].derivative() +
                         centre_f_[2].derivative() * centre_f_[2].derivative());
      const float beta_m = p_.smooth_beta * speed_;
      s.centre = {f[0], f[1], f[2]};
      const float a0[3] = {raw.axes[0].x, raw.axes[0].y, raw.axes[0].z};
      const float a1[3] = {raw.axes[1].x, raw.axes[1].y, raw.axes[1].z};
      float g0[3], g1[3];
      for (int a = 0; a < 3; ++a) {
        s.extents[a] =
            ext_f_[a].filter(raw.extents[a], dt, p_.smooth_min_cutoff_hz + beta_m, 0.0f, p_.smooth_dcutoff_hz);
        g0[a] = axis0_f_[a].filter(a0[a], dt, p_.smooth_min_cutoff_hz + beta_m, 0.0f, p_.smooth_dcutoff_hz);
        g1[a] = axis1_f_[a].filter(a1[a], dt, p_.smooth_min_cutoff_hz + beta_m, 0.0f, p_.smooth_dcutoff_hz);
      }
      // Re-orthonormalise (Gram-Schmidt); the third axis completes a right-handed frame.
      const Point e0 = hal::normalized({g0[0], g0[1], g0[2]});
      Point e1{g1[0], g1[1], g1[2]};
      e1 = hal::normalized(e1 - hal::dot(e1, e0) * e0);
      s.axes = {e0, e1, hal::cross(e0, e1)};
      placeSpheres(s);
    }
    state_ = fresh ? TrackState::Acquired : TrackState::Tracking;
    last_ = s;
    last_t_ns_ = t_ns;
    missed_ = 0;
  } else {
    out.reason = reason;
    const bool was_live = live();
    if (was_live && p_.tracking && ++missed_ < p_.lost_after_frames) {
      state_ = TrackState::Coasting;
    } else if (was_live) {
      state_ = TrackState::Lost;
    } else {
      state_ = TrackState::NoHand;
    }
  }
  out.state = state_;
  out.hand = live();
  if (out.hand) {
    out.box = last_;
    out.box_display = transformBox(last_, p_.camera_to_display);
  }
}

}  // namespace rt
