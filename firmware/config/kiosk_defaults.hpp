// The kiosk's nominal geometry, in display coordinates (metres; origin at the display's centre, x right,
// y up, z away from the viewer): where the ToF camera sits and how it looks, and the table's height. The
// configuration's defaults (firmware/config/CONFIG.md, [calibration]); the simulated scene models the same
// kiosk. Dependency-free, like capacities.hpp.
#pragma once

#include "hal/geometry.hpp"

namespace cfg {

inline constexpr float kDefaultCameraTiltRad = 0.9599311f;               //!< optical axis 55 degrees below horizontal
inline constexpr float kDefaultCameraCosT = 0.57357644f;                 //!< cos(55 deg)
inline constexpr float kDefaultCameraSinT = 0.81915204f;                 //!< sin(55 deg)
inline constexpr hal::Vec3 kDefaultCameraInDisplay{0.0f, 0.24f, 0.04f};  //!< on a bracket above the top edge
inline constexpr float kDefaultTableY = -0.28f;                          //!< table top: 0.52 m below the camera
//! The display's visible area (render::kDefaultPanelWidthM, kDefaultPanelHeightM: a 22" 16:10 panel).
inline constexpr float kDefaultDisplayWidthM = 0.480f;
inline constexpr float kDefaultDisplayHeightM = 0.288f;

//! ToF camera -> display for the nominal mounting (the display frame is left-handed: determinant -1).
inline hal::Pose defaultCameraToDisplay() {
  hal::Pose p;
  p.r[0][0] = 1;
  p.r[0][1] = 0;
  p.r[0][2] = 0;
  p.r[1][0] = 0;
  p.r[1][1] = -kDefaultCameraCosT;
  p.r[1][2] = -kDefaultCameraSinT;
  p.r[2][0] = 0;
  p.r[2][1] = -kDefaultCameraSinT;
  p.r[2][2] = kDefaultCameraCosT;
  p.t = kDefaultCameraInDisplay;
  return p;
}

//! Webcam -> display for the nominal mounting (rt::face::defaultWebcamPose): centred 0.20 m above the
//! display's centre, looking at the viewer.
inline hal::Pose defaultWebcamToDisplay() {
  hal::Pose p;
  p.r[0][0] = -1, p.r[1][1] = -1, p.r[2][2] = -1;
  p.t = hal::Vec3{0.0f, 0.20f, 0.0f};
  return p;
}

}  // namespace cfg
