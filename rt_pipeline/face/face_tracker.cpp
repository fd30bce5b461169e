#include "rt_pipeline/face/face_tracker.hpp"

#include <algorithm>
#include <cmath>

namespace rt::face {

fw::Status FaceTracker::init(const Cascade& cascade, const FaceTrackerParams& params) {
  if (params.region_margin < 0.0f || params.region_margin > 4.0f || params.track_levels > 8 || params.lost_after == 0)
    return fw::Status::InvalidArg;
  FW_TRY(det_.init(cascade));
  p_ = params;
  reset();
  return fw::Status::Ok;
}

void FaceTracker::reset() {
  state_ = FaceTrackState::Acquiring;
  misses_ = 0;
  last_ = FaceBox{};
}

fw::Status FaceTracker::update(const GrayView& image, FaceObservation* obs) {
  *obs = FaceObservation{};
  const Cascade& c = *det_.cascade();
  if (state_ == FaceTrackState::Acquiring) {
    obs->full_frame = 1;
    FW_TRY(det_.detect(image, p_.acquire, nullptr, &faces_, &obs->stats));
    obs->candidates = static_cast<uint32_t>(faces_.size());
    // The viewer is the nearest face: the largest.
    int best = -1;
    for (uint32_t i = 0; i < faces_.size(); ++i)
      if (best < 0 || faces_[i].w * faces_[i].h > faces_[best].w * faces_[best].h) best = static_cast<int>(i);
    if (best >= 0) {
      last_ = faces_[best];
      state_ = FaceTrackState::Tracking;
      misses_ = 0;
      obs->found = 1;
      obs->box = last_;
    }
    obs->state = state_;
    return fw::Status::Ok;
  }
  // Tracking: a region around the last face, levels near its scale.
  const float m = p_.region_margin;
  SearchRegion r;
  r.x = static_cast<int32_t>(std::floor(static_cast<float>(last_.x) - m * static_cast<float>(last_.w)));
  r.y = static_cast<int32_t>(std::floor(static_cast<float>(last_.y) - m * static_cast<float>(last_.h)));
  r.w = static_cast<int32_t>(std::ceil(static_cast<float>(last_.w) * (1.0f + 2.0f * m)));
  r.h = static_cast<int32_t>(std::ceil(static_cast<float>(last_.h) * (1.0f + 2.0f * m)));
  const float f = static_cast<float>(last_.w) / static_cast<float>(c.width);
  const float spread = std::pow(p_.track.scale_step, static_cast<float>(p_.track_levels) + 0.5f);
  r.min_factor = f / spread;
  r.max_factor = f * spread;
  FW_TRY(det_.detect(image, p_.track, &r, &faces_, &obs->stats));
  obs->candidates = static_cast<uint32_t>(faces_.size());
  int best = -1;
  float best_score = -1.0f;
  for (uint32_t i = 0; i < faces_.size(); ++i) {
    const float s = iou(faces_[i], last_);
    if (s > best_score) best = static_cast<int>(i), best_score = s;
  }
  if (best >= 0 && best_score > 0.0f) {
    last_ = faces_[best];
    misses_ = 0;
    obs->found = 1;
    obs->box = last_;
  } else if (++misses_ >= p_.lost_after) {
    state_ = FaceTrackState::Acquiring;
    misses_ = 0;
  }
  obs->state = state_;
  return fw::Status::Ok;
}

HeadTracker::HeadTracker(const HeadTrackerParams& p) { configure(p); }

void HeadTracker::configure(const HeadTrackerParams& p) {
  p_ = p;
  for (auto& f : f_) f.configure(p.filter);
  reset();
}

void HeadTracker::reset() {
  for (auto& f : f_) f.reset();
  have_ = false;
  filtered_ = p_.default_head;
  velocity_ = hal::Vec3{};
}

rt::EyePositions HeadTracker::update(bool found, hal::Vec3 head, int64_t t_capture_ns, int64_t t_show_ns, float ipd_m) {
  found = found && std::isfinite(head.x) && std::isfinite(head.y) && std::isfinite(head.z);
  if (found) {
    // Re-acquired after the hold ran out: start the filter afresh at the new position.
    if (have_ && t_capture_ns - last_seen_ns_ > p_.hold_ns) {
      for (auto& f : f_) f.reset();
    }
    if (p_.smoothing) {
      filtered_ = hal::Vec3{f_[0].filter(head.x, t_capture_ns), f_[1].filter(head.y, t_capture_ns),
                            f_[2].filter(head.z, t_capture_ns)};
      velocity_ = hal::Vec3{f_[0].speed(), f_[1].speed(), f_[2].speed()};
    } else {
      filtered_ = head;
      velocity_ = hal::Vec3{};
    }
    have_ = true;
    last_seen_ns_ = t_capture_ns;
    const float sp = hal::norm(velocity_);
    const hal::Vec3 v = sp > p_.max_speed_mps ? (p_.max_speed_mps / sp) * velocity_ : velocity_;
    const int64_t ahead = std::clamp<int64_t>(t_show_ns - t_capture_ns, 0, p_.max_predict_ns);
    return eyesAround(filtered_ + (static_cast<float>(ahead) * 1e-9f) * v, ipd_m, t_show_ns, 1);
  }
  if (!have_) return eyesAround(p_.default_head, ipd_m, t_show_ns, 0);
  const int64_t since = t_show_ns - last_seen_ns_;
  if (since <= p_.hold_ns) return eyesAround(filtered_, ipd_m, t_show_ns, 1);
  const float u = p_.ease_ns > 0
                      ? std::clamp(static_cast<float>(since - p_.hold_ns) / static_cast<float>(p_.ease_ns), 0.0f, 1.0f)
                      : 1.0f;
  const float s = u * u * (3.0f - 2.0f * u);
  const hal::Vec3 pos = filtered_ + s * (p_.default_head - filtered_);
  return eyesAround(pos, ipd_m, t_show_ns, 0);
}

}  // namespace rt::face
