// Head position from a face box: a pinhole camera, a nominal face width and the webcam's pose on the
// display; and the two eyes from the head position.
//
// The face box of a frontal cascade is roughly as wide as the face: its width in pixels gives the
// distance, z = fx * face_width_m / box_w. The eye line sits `eye_line` of the box height below the box
// top. Both defaults are measured on the detector's own boxes over the labelled photos in
// shared/data/faces (tests/face: eye line 0.39, box width 2.9 interpupillary distances). The head point is the midpoint between the eyes, in camera coordinates (x right, y down,
// z out of the lens, metres), then in display coordinates through cam_to_display. The eyes sit at
// -+ ipd/2 along display x (the viewer faces the display; head yaw is not estimated from a box).
// Everything here is calibratable; the defaults describe a 60-degree webcam centred on the display's top
// edge, looking at the viewer.
#pragma once

#include <cstdint>

#include "hal/geometry.hpp"
#include "rt_pipeline/face/cascade_detector.hpp"
#include "rt_pipeline/scene.hpp"

namespace rt::face {

struct WebcamIntrinsics {
  uint32_t width = 640, height = 480;
  float fx = 554.3f, fy = 554.3f;  //!< pixels (60 degrees horizontal field of view at 640 px)
  float cx = 319.5f, cy = 239.5f;
  //! The same lens at another resolution (scales focal lengths and centre).
  WebcamIntrinsics scaledTo(uint32_t w, uint32_t h) const;
};

struct HeadModel {
  //! Real width that a face box spans: the alt cascade's boxes on the labelled photos are 2.9 IPDs
  //! wide (tests/face), i.e. 0.18 m at the mean adult IPD of 63 mm.
  float face_width_m = 0.18f;
  float eye_line = 0.40f;  //!< eye line below the box top, as a fraction of the box height
  float ipd_m = 0.063f;    //!< interpupillary distance
};

//! The webcam's pose on the display: display_point = cam_to_display.apply(camera_point).
//! Default: on the top edge (y = +0.20 m), looking at the viewer (camera z = display -z), image right
//! = display -x (the viewer's right appears on the image's left), image down = display -y.
hal::Pose defaultWebcamPose();

struct HeadCalibration {
  WebcamIntrinsics intrinsics{};
  hal::Pose cam_to_display = defaultWebcamPose();
  HeadModel model{};
};

//! The point between the eyes in camera coordinates. InvalidArg for an empty box or bad calibration.
fw::Result<hal::Vec3> headInCamera(const FaceBox& box, const HeadCalibration& cal);
//! The point between the eyes in display coordinates.
fw::Result<hal::Vec3> headInDisplay(const FaceBox& box, const HeadCalibration& cal);
//! Eyes at -+ ipd/2 along display x around `head`.
rt::EyePositions eyesAround(hal::Vec3 head, float ipd_m, int64_t t_ns, uint8_t tracked);

}  // namespace rt::face
