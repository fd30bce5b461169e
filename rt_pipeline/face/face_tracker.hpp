// FaceTracker: acquisition over the whole frame, then tracking in a region around the last face at
// nearby scales (bounded work per frame either way).
// HeadTracker: face box -> head position -> One Euro smoothing -> prediction to display time; when the
// face is lost, hold, then ease back to the default viewing position.
#pragma once

#include <cstdint>

#include "rt_pipeline/face/cascade_detector.hpp"
#include "rt_pipeline/face/head_pose.hpp"
#include "rt_pipeline/face/one_euro.hpp"
#include "rt_pipeline/scene.hpp"

namespace rt::face {

struct FaceTrackerParams {
  //! Full-frame acquisition. min_size 40: at 640x480 and 60 degrees, a 0.15 m face at 2 m.
  //! The search starts at the 40 px level with a 2 px step, as OpenCV would on the frame halved.
  DetectParams acquire{1.1f, 40, 0, 3, 250000, 0.2f, 2.0f};
  //! In the tracking region: 1 px steps at every level (exact localisation), one neighbour suffices,
  //! fewer windows.
  DetectParams track{1.1f, 24, 0, 1, 60000, 0.2f, 1.0f};
  float region_margin = 0.6f;  //!< region = last box grown by this many box sides on each side
  uint32_t track_levels = 2;   //!< pyramid levels searched either side of the last face's level
  uint32_t lost_after = 4;     //!< tracking frames without a face before full-frame acquisition again
};

enum class FaceTrackState : uint8_t { Acquiring = 0, Tracking = 1 };

struct FaceObservation {
  uint8_t found = 0;
  uint8_t full_frame = 0;                            //!< this frame ran acquisition (whole frame)
  FaceTrackState state = FaceTrackState::Acquiring;  //!< state after the frame
  FaceBox box{};
  DetectStats stats{};
  uint32_t candidates = 0;  //!< grouped faces the detector returned
};

class FaceTracker {
 public:
  //! InvalidArg for a cascade the detector refuses or parameters out of range.
  fw::Status init(const Cascade& cascade, const FaceTrackerParams& params);
  void reset();
  //! One frame. InvalidArg for an image the detector refuses (observation: not found).
  fw::Status update(const GrayView& image, FaceObservation* obs);
  FaceTrackState state() const { return state_; }
  const CascadeDetector& detector() const { return det_; }

 private:
  CascadeDetector det_;
  FaceTrackerParams p_{};
  FaceList faces_;
  FaceTrackState state_ = FaceTrackState::Acquiring;
  FaceBox last_{};
  uint32_t misses_ = 0;
};

struct HeadTrackerParams {
  OneEuroParams filter{0.6f, 4.0f, 1.0f};  //!< metres: 0.6 Hz at rest, +4 Hz per m/s
  bool smoothing = true;                   //!< false: raw head positions (for comparison)
  int64_t hold_ns = 500'000'000;           //!< after the last face: keep the last position
  int64_t ease_ns = 1'000'000'000;         //!< then ease (smoothstep) to the default position
  int64_t max_predict_ns = 100'000'000;    //!< prediction horizon cap
  float max_speed_mps = 2.0f;              //!< speed cap for prediction
  hal::Vec3 default_head{0.0f, 0.0f, -0.60f};
};

class HeadTracker {
 public:
  explicit HeadTracker(const HeadTrackerParams& p = {});
  void configure(const HeadTrackerParams& p);
  void reset();
  //! A frame captured at t_capture_ns, shown at t_show_ns: `head` (display coordinates) when found.
  rt::EyePositions update(bool found, hal::Vec3 head, int64_t t_capture_ns, int64_t t_show_ns, float ipd_m);
  hal::Vec3 filtered() const { return filtered_; }

 private:
  HeadTrackerParams p_;
  OneEuroFilter f_[3];
  bool have_ = false;  // a face was seen since reset
  int64_t last_seen_ns_ = 0;
  hal::Vec3 filtered_{}, velocity_{};
};

}  // namespace rt::face
