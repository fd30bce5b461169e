// The webcam's pose in display coordinates from the face tracker's head positions at known stations.
//
// The installer (the viewer) stands at two or more marked points in front of the display, e.g. on its
// axis at 0.5 m and 1.2 m from the glass with the point between the eyes level with the display's centre,
// and looks at the display; at each the face tracker's head positions (camera coordinates, as
// rt::face::headInCamera reports them: x right, y down, z out of the lens) are collected for a second or
// two. solveWebcamPose() finds the webcam -> display pose that maps the readings onto the stations by least
// squares, with a scale: the tracker's distance comes from the face's width, and a viewer's face is a few
// percent wider or narrower than the model's, which the known distance between the stations measures.
//
// Stations on one line (the display's axis) fix the webcam's position and the direction of its view along
// that line (tilt and yaw) but not its roll about the line: the roll is kept from the configured pose.
// Three or more stations off one line fix the whole rotation.
//
// Installation-time only; no exceptions, fixed-size Eigen.
#pragma once

#include <cstdint>
#include <span>

#include "firmware/base/status.hpp"
#include "firmware/calib/calibration.hpp"
#include "hal/geometry.hpp"

namespace fw::calib {

inline constexpr uint32_t kMaxWebcamStations = 8;

//! One station: where the head stood (display coordinates) and the tracker's head positions there.
struct WebcamStation {
  hal::Vec3 display_point{};
  std::span<const hal::Vec3> head_camera;
};

struct WebcamPoseParams {
  uint32_t min_readings = 10;      //!< per station
  float min_separation_m = 0.20f;  //!< the two farthest stations at least this far apart
  float max_rms_m = 0.06f;         //!< RMS over every reading of |fit(reading) - station|
  float min_scale = 0.80f;         //!< the fitted scale (tracker distance -> true) must lie in this range
  float max_scale = 1.25f;
  float min_planarity = 0.15f;  //!< stations' second over first singular value: above it, full rotation
  //! false: the rotation stays the configured one; only the position (and the scale) are fitted. Two
  //! stations 0.4 m apart give the tilt and yaw only as well as the head was placed (1 cm across: 2 degrees,
  //! which the 0.8 m from the stations to the webcam turns into 3 cm of position).
  bool fit_rotation = true;
  float max_turn_deg = 20.0f;  //!< the fitted rotation at most this far from the configured one
};

enum class WebcamRefusal : uint8_t {
  None = 0,
  TooFewReadings,     //!< fewer than 2 stations, more than kMaxWebcamStations, or a station with too few readings
  TooClose,           //!< the stations are too close together
  ResidualTooLarge,   //!< the readings scatter too much about the fit (the viewer moved, another face)
  ScaleOff,           //!< the tracker's distances are far from the stations' (intrinsics, face model)
  Degenerate,         //!< the readings collapse to a point or a line where the stations do not
  FarFromConfigured,  //!< the fitted rotation is far from the configured one (a wrong rotation_deg)
};
const char* webcamRefusalName(WebcamRefusal r);

struct WebcamPoseFit {
  hal::Pose cam_to_display{};  //!< rotation with determinant -1, as the configuration's pose
  float scale = 1;             //!< true distance / tracker distance (the viewer's face width / the model's)
  float rms_m = 0;             //!< over every reading
  float worst_m = 0;
  uint32_t readings = 0;
  uint32_t stations = 0;
  bool full_rotation = false;  //!< false: roll about the stations' line kept from the configured pose
  float turned_deg = 0;        //!< angle between the fitted and the configured rotation
};

//! The stations on the display's axis (x = y = 0) at `distances_m` in front of the glass (z = -d).
uint32_t webcamStationsOnAxis(std::span<const float> distances_m, std::span<hal::Vec3> out);

//! Solves the webcam -> display pose. `configured` is the configuration's pose (the roll for stations on a
//! line, and the starting orientation). Ok, or InvalidArg with `refusal` and `message` (what to do) set.
fw::Status solveWebcamPose(std::span<const WebcamStation> stations, const hal::Pose& configured,
                           const WebcamPoseParams& p, WebcamPoseFit& out, WebcamRefusal& refusal,
                           char (&message)[kMessageChars]);

}  // namespace fw::calib
