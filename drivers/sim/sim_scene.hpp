// The simulated kiosk scene: camera geometry, static background, the hand/arm model and its scripted path.
//
// Everything here is plain arithmetic on fixed-size values (no heap, no library types), so the renderer in
// sim_tof_camera.cpp can call it per frame under the firmware's rules. Numbers are metres and radians.
//
// Display coordinates (as the rest of the firmware uses them): origin at the display centre, x right, y up,
// z away from the viewer into the space behind the display. Note that this frame is left-handed while the
// camera frame (x right, y down, z optical axis) is right-handed, so the rotation part of cameraToDisplay()
// has determinant -1 (a reflection). Camera coordinates are the ones hal::TofFrame uses.
#pragma once

#include <cstdint>

#include "firmware/config/capacities.hpp"
#include "hal/geometry.hpp"
#include "hal/tof_frame.hpp"
#include "firmware/config/kiosk_defaults.hpp"

namespace drv::sim {

// ---- Kiosk geometry (display coordinates) ---------------------------------------------------------------
inline constexpr float kCameraTiltRad = cfg::kDefaultCameraTiltRad;  //!< the simulated kiosk is the nominal one
inline constexpr hal::Vec3 kCameraInDisplay = cfg::kDefaultCameraInDisplay;
inline constexpr float kTableY = cfg::kDefaultTableY;
inline constexpr float kWallZ = 0.80f;          //!< back board, 0.80 m behind the display plane
inline constexpr float kWallHalfWidth = 0.35f;  //!< the board spans x in [-0.35, 0.35]; beyond it, open room
inline constexpr float kWallTopY = 0.60f;
inline constexpr float kMaxRangeM = 1.5f;  //!< beyond this the sensor reports no return

inline constexpr float kFx = 173.0f;  //!< 60 degree field of view over 200 pixels
inline constexpr float kFy = 173.0f;
inline constexpr float kCx = 99.5f;
inline constexpr float kCy = 99.5f;

// ---- Surfaces ---------------------------------------------------------------------------------------------
//! What a ray hit. Hand parts are kPalm..kLittle, arm parts kWrist and kForearm.
enum SurfaceId : uint8_t {
  kSurfNone = 0,
  kSurfTable,
  kSurfWall,
  kSurfPalm,
  kSurfThumb,
  kSurfIndex,
  kSurfMiddle,
  kSurfRing,
  kSurfLittle,
  kSurfWrist,
  kSurfForearm,
  kSurfCount
};
inline constexpr bool isHandOrArm(uint8_t id) { return id >= kSurfPalm && id <= kSurfForearm; }
inline constexpr bool isArm(uint8_t id) { return id == kSurfWrist || id == kSurfForearm; }

//! Near-infrared reflectivity per surface (skin ~0.55 at 850 nm; a dark table, a painted board).
inline constexpr float kReflectivity[kSurfCount] = {0.0f,  0.20f, 0.30f, 0.55f, 0.55f, 0.55f,
                                                    0.55f, 0.55f, 0.55f, 0.50f, 0.45f};

//! The camera's intrinsics as the frame reports them.
hal::TofIntrinsics kioskIntrinsics();
//! Camera -> display coordinates (rotation part is a reflection, see the file comment).
hal::Pose kioskCameraToDisplay();
//! Display -> camera coordinates (the inverse of kioskCameraToDisplay()).
hal::Pose kioskDisplayToCamera();

//! Nearest static-background hit along the unit camera-frame ray `dir` from the camera centre.
struct BackgroundHit {
  float dist = 0;  //!< radial distance (m); 0 when nothing is hit within kMaxRangeM
  float cos_incidence = 0;
  uint8_t id = kSurfNone;
};
BackgroundHit castBackground(hal::Vec3 dir);

// ---- The scripted hand --------------------------------------------------------------------------------------
//! The arm's pose in display coordinates. The forearm points along yaw (about y, positive toward +x) and
//! pitch (positive rising toward the hand); roll turns the hand about the forearm axis, positive lowering the
//! little-finger side. Roll 0 is palm down.
struct HandPose {
  hal::Vec3 wrist{};
  float yaw_rad = 0;
  float pitch_rad = 0;
  float roll_rad = 0;
};

//! Script length: 620 frames = 27.9 s at 45 ms, then it repeats.
inline constexpr uint32_t kScriptLoopFrames = 620;
//! The pose at `frame_index` (taken modulo kScriptLoopFrames): smoothstep (cubic) between keyframes.
HandPose scriptedHandPose(uint32_t frame_index);
//! A short name of the script phase at `frame_index` ("absent", "approach", "sweep", "rotate", "pause",
//! "withdraw"), for logs and tools.
const char* scriptPhaseName(uint32_t frame_index);

//! A hand script other than the built-in one (SimTofCamera::setHandScript): the pose at a frame, or false
//! when no hand is in the scene then. Called from render(), so it must be deterministic in the frame index
//! and make no heap allocation.
class HandScript {
 public:
  virtual ~HandScript() = default;
  virtual bool pose(uint32_t frame_index, HandPose& out) const = 0;
};

//! The middle fingertip of the hand model at `pose` (display coordinates): the extreme point of the middle
//! finger along the forearm axis, which is where the hand's extreme point along its long axis lies.
hal::Vec3 fingertipInDisplay(const HandPose& pose);
//! The pose with the orientation of `orient` whose fingertip (fingertipInDisplay) is at `tip`.
HandPose placeFingertip(const HandPose& orient, hal::Vec3 tip);

//! An inclusive pixel rectangle; empty when u0 > u1.
struct PixelRect {
  int16_t u0 = 1, v0 = 1, u1 = 0, v1 = 0;
  bool contains(int u, int v) const { return u >= u0 && u <= u1 && v >= v0 && v <= v1; }
  bool empty() const { return u0 > u1 || v0 > v1; }
};

//! A ray hit on the hand/arm model.
struct HandHit {
  float t = 0;  //!< radial distance (m)
  float cos_incidence = 0;
  uint8_t id = kSurfNone;
};

//! The hand/arm as analytic primitives in camera coordinates, built once per frame from a HandPose:
//! an ellipsoid palm, five finger capsules, a wrist capsule and a forearm capsule. Each primitive carries the
//! image rectangle its silhouette can touch, so that a pixel tests only the primitives that may cover it.
class HandModel {
 public:
  static constexpr int kCapsules = 7;  // thumb..little, wrist, forearm

  //! Builds the primitives for `pose` (display coordinates) seen by the kiosk camera.
  void build(const HandPose& pose);

  //! Nearest hit of the unit camera ray `dir` through pixel (u, v) (only primitives whose rectangle holds
  //! the pixel are tested). False when the ray misses the model.
  bool intersect(hal::Vec3 dir, int u, int v, HandHit& hit) const;

  //! The union of all primitives' rectangles (empty when the arm is out of view).
  const PixelRect& bounds() const { return bounds_; }

  // Reference points, camera coordinates.
  hal::Vec3 palmCentre() const { return palm_c_; }
  hal::Vec3 wrist() const { return wrist_; }
  hal::Vec3 elbow() const { return elbow_; }
  hal::Vec3 forearmAxis() const { return axis_; }   //!< unit, elbow -> hand
  hal::Vec3 palmNormal() const { return palm_n_; }  //!< unit, out of the palm (down at roll 0)

 private:
  struct Capsule {
    hal::Vec3 a{}, ba{};  // end point and axis vector (b - a)
    float r = 0, baba = 0, oaoa_minus_rr_baba = 0;
    hal::Vec3 b{};
    uint8_t id = kSurfNone;
    PixelRect rect{};
  };
  void setCapsule(int i, hal::Vec3 a, hal::Vec3 b, float r, uint8_t id);
  static bool hitCapsule(const Capsule& c, hal::Vec3 dir, float& t, float& cos_inc);
  bool hitPalm(hal::Vec3 dir, float& t, float& cos_inc) const;

  Capsule caps_[kCapsules]{};
  // Palm ellipsoid: centre and its axes scaled by 1/semi-axis (so the ellipsoid is a unit sphere there).
  hal::Vec3 palm_c_{}, palm_e_[3]{}, palm_oc_{};  // palm_oc_: the camera centre in the scaled frame
  float palm_occ_ = 0;                            // |palm_oc_|^2 - 1
  PixelRect palm_rect_{};
  PixelRect bounds_{};
  hal::Vec3 wrist_{}, elbow_{}, axis_{}, palm_n_{};
};

}  // namespace drv::sim
