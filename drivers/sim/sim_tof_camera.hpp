// A deterministic simulated ToF camera at the kiosk's geometry, with the ground truth of every frame.
//
// The scene (sim_scene.hpp): a camera above the transparent display looking down behind it at a table top and
// a back board, and a scripted arm that reaches in from the display side, sweeps, rotates, pauses and leaves.
// Each pixel casts 2x2 sub-rays against analytic primitives; where they hit different surfaces the pixel
// reports the amplitude-weighted mix of their distances, which is how real mixed ("flying") pixels arise.
// Noise follows a PMD-style sensor: amplitude ~ reflectivity * cos(incidence) / d^2, depth noise ~ 1/amplitude,
// rare outlier specks. Frame i depends only on (config, i): the noise stream is seeded from (seed, i).
//
// Memory: the object holds a precomputed background (about 1.6 MB); create it once at start-up (static or
// owned by the board wiring), not on a thread's stack. render() and poll() make no heap allocation.
// Not thread-safe: call poll() and lastTruth() from one thread; render() is const and re-entrant.
#pragma once

#include <array>
#include <cstdint>

#include "drivers/sim/sim_scene.hpp"
#include "hal/clock.hpp"
#include "hal/geometry.hpp"
#include "hal/tof_camera.hpp"

namespace drv::sim {

//! Amplitude threshold the pipeline should use on this sensor: it drops the back board and most of the table
//! and keeps the hand out to 0.5 m (amplitude ~600 there). With the hand 0.2 m away about 68% of the pixels
//! fall below it and another ~7% (the near table) pass it but are background, as in the paper (69% / 10%).
inline constexpr uint16_t kRecommendedAmplitudeThreshold = 230;
//! Fewer visible hand/arm pixels than this and HandTruth::present is false.
inline constexpr uint32_t kPresentMinPixels = 150;
//! Amplitudes saturate here (a 14-bit sensor).
inline constexpr uint16_t kMaxAmplitude = 16383;

//! Knobs of the simulation. Out-of-range values are clamped by the constructor.
struct SimConfig {
  uint64_t seed = 1;                   //!< noise seed: same seed, same frames (bit-identical on one architecture)
  bool noise = true;                   //!< false: no amplitude/depth noise and no specks (mixed pixels remain)
  float amplitude_scale = 375.0f;      //!< amplitude = scale * reflectivity * cos(incidence) / d^2 (d in m)
  float depth_noise_c = 4.0f;          //!< depth sigma (m) = c / amplitude: 2 mm at amplitude 2000
  float depth_noise_max_m = 0.25f;     //!< cap on the depth sigma of weak pixels
  float amplitude_noise_floor = 8.0f;  //!< read noise; amplitude sigma = sqrt(amplitude + floor^2)
  float speck_probability = 0.002f;    //!< per pixel: a random depth with a modest amplitude
};

//! Ground truth of one frame, camera coordinates (metres), noise-free.
struct HandTruth {
  uint32_t frame_index = 0;
  bool present = false;         //!< visible_pixels >= kPresentMinPixels
  uint32_t visible_pixels = 0;  //!< pixels whose central ray hits the hand/arm model first
  //! Centroid of those pixels' noise-free central-ray points (what a box fitted to the arm's points centres on).
  hal::Vec3 visible_centroid{};
  hal::Vec3 forearm_axis{};  //!< unit, from the elbow toward the hand
  hal::Vec3 palm_centre{};
  hal::Vec3 palm_normal{};  //!< unit, out of the palm
  hal::Vec3 wrist{};
  hal::Vec3 elbow{};
  float wrist_roll_rad = 0;  //!< roll about the forearm axis; 0 = palm down
  float yaw_rad = 0;         //!< forearm heading about the display's vertical; 0 = straight away from the viewer
};

//! Per-pixel labels of a frame (optional output of render(), for tests and tools).
struct PixelLabels {
  //! Low nibble: the SurfaceId the pixel's central ray hits first (kSurfNone .. kSurfForearm).
  static constexpr uint8_t kSurfaceMask = 0x0f;
  //! The pixel's sub-rays hit different surfaces (a mixed pixel; at depth edges a flying pixel).
  static constexpr uint8_t kMixed = 0x10;
  //! The pixel is an outlier speck (random depth).
  static constexpr uint8_t kSpeck = 0x20;
  std::array<uint8_t, cfg::kTofPixels> label{};
};
static_assert(kSurfCount <= PixelLabels::kSurfaceMask + 1, "surface ids must fit the label's low nibble");

//! hal::TofCamera over the simulated scene, paced by a hal::Clock: frame i is due at t0 + i * 45 ms, t0 being
//! the clock's time at startStream().
class SimTofCamera final : public hal::TofCamera {
 public:
  //! Precomputes the static background (the heavy part; start-up only). `clock` must outlive the camera.
  SimTofCamera(const SimConfig& config, hal::Clock& clock);

  //! Always Ok (there is no device to find).
  fw::Status open() override;
  void close() override;
  //! Ok; opens the camera first if needed. Starts frame numbering at 0 at the clock's current time.
  fw::Status startStream() override;
  void stopStream() override;
  //! Serial "SIM-0001", firmware "sim-1", 200x200, the kiosk intrinsics.
  hal::TofDeviceInfo info() const override;
  //! Ok with the frame due at the clock's current time, NotReady when that frame was already returned (or
  //! the stream is not running). A caller late by several periods gets the current frame; the missed ones are
  //! skipped, as a real sensor overwrites its buffer. seq = frame index, t_capture_ns = t0 + index * 45 ms.
  //! NoSpace when `out` was not reserved for info()'s mode.
  fw::Status poll(hal::TofFrame& out) override;

  //! The pure renderer poll() uses: fills every plane of `out` for frame `frame_index` (t_capture_ns is
  //! index * 45 ms, relative to the stream start), and optionally its truth and labels. Deterministic in
  //! (config, frame_index); no heap allocation. `out` must be reserved for info()'s mode (asserted).
  void render(uint32_t frame_index, hal::TofFrame& out, HandTruth* truth, PixelLabels* labels = nullptr) const;

  //! Replaces the built-in hand script (null: back to it). `script` must outlive the camera's use of it; it is
  //! called from render() and poll() on the caller's thread.
  void setHandScript(const HandScript* script) { script_ = script; }

  //! Truth of the frame poll() returned last (a default HandTruth before the first).
  HandTruth lastTruth() const { return last_truth_; }
  //! Frames in one loop of the hand script (27.9 s); frame i shows the script at i % kLoopFrames.
  static constexpr uint32_t kLoopFrames = kScriptLoopFrames;

  //! Camera -> display coordinates (display: origin at its centre, x right, y up, z away from the viewer).
  //! The display frame is left-handed, so the rotation has determinant -1.
  hal::Pose cameraToDisplay() const { return kioskCameraToDisplay(); }
  const SimConfig& config() const { return config_; }

 private:
  static constexpr uint32_t kSubRays = 4;  // 2x2 per pixel

  SimConfig config_;
  hal::Clock& clock_;
  bool open_ = false;
  bool streaming_ = false;
  int64_t t0_ns_ = 0;
  int64_t next_index_ = 0;  // the first frame index poll() may still return
  HandTruth last_truth_{};
  const HandScript* script_ = nullptr;

  // Static background, noise-free: per sub-ray distance (0 = no return) and amplitude, and the surface hit;
  // per pixel the central ray's distance and surface (for truth and labels).
  std::array<float, cfg::kTofPixels * kSubRays> bg_dist_{};
  std::array<float, cfg::kTofPixels * kSubRays> bg_amp_{};
  std::array<uint8_t, cfg::kTofPixels * kSubRays> bg_id_{};
  std::array<float, cfg::kTofPixels> bg_centre_dist_{};
  std::array<uint8_t, cfg::kTofPixels> bg_centre_id_{};
};

}  // namespace drv::sim
