// FaceService: the face thread. At the camera's rate: wait for a webcam frame (bounded), track the face,
// estimate the head, smooth and predict it, and publish rt::EyePositions through a fw::LatestSlot for
// the renderer. Everything is reserved by init(); step() allocates nothing (counted in tests/face).
// The object is large (the detector's integral images, one frame): create it once at start-up.
#pragma once

#include <atomic>
#include <cstdint>
#include <thread>

#include "firmware/base/latest_slot.hpp"
#include "hal/clock.hpp"
#include "hal/video_camera.hpp"
#include "rt_pipeline/face/face_tracker.hpp"

namespace rt::face {

struct FaceServiceParams {
  const Cascade* cascade = &kHaarFrontalFaceAlt;
  FaceTrackerParams tracker{};
  HeadTrackerParams head{};
  HeadCalibration calibration{};            //!< intrinsics at calibration.intrinsics' resolution; rescaled per frame
  int64_t frame_timeout_ns = 200'000'000;   //!< bounded wait per frame
  int64_t display_latency_ns = 33'000'000;  //!< capture -> photons: the time eyes are predicted for
};

//! What the face thread last did (readable from any thread).
struct FaceServiceStats {
  uint64_t frames = 0, faces = 0, full_frame = 0, timeouts = 0, camera_errors = 0, published = 0;
  int64_t last_process_ns = 0;  //!< detection + head for the last frame
  int64_t max_process_ns = 0;
  uint32_t last_windows = 0;
};

class FaceService {
 public:
  FaceService(hal::VideoCamera& camera, hal::Clock& clock, fw::LatestSlot<rt::EyePositions>& out)
      : camera_(camera), clock_(clock), out_(out) {}
  ~FaceService() { stop(); }
  FaceService(const FaceService&) = delete;
  FaceService& operator=(const FaceService&) = delete;

  fw::Status init(const FaceServiceParams& params);
  //! One frame: Ok (published), Timeout/Disconnected/... from the camera (the head tracker still
  //! publishes its hold / ease-back position, so the renderer never sees a frozen stale view).
  fw::Status step();
  //! Runs step() on a thread until stop(). The camera must be open and streaming.
  void start();
  void stop();
  FaceServiceStats stats() const;
  const FaceObservation& lastObservation() const { return obs_; }

 private:
  void loop();

  hal::VideoCamera& camera_;
  hal::Clock& clock_;
  fw::LatestSlot<rt::EyePositions>& out_;
  FaceServiceParams p_{};
  FaceTracker tracker_;
  HeadTracker head_;
  hal::VideoFrame frame_{};
  FaceObservation obs_{};
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<uint64_t> frames_{0}, faces_{0}, full_frame_{0}, timeouts_{0}, camera_errors_{0}, published_{0};
  std::atomic<int64_t> last_process_ns_{0}, max_process_ns_{0};
  std::atomic<uint32_t> last_windows_{0};
};

}  // namespace rt::face
