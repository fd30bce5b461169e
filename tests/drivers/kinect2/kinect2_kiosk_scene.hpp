// The simulated kiosk's scene (drivers/sim: the table, the back board, the scripted hand and arm) as the
// Kinect v2 sees it, for the forward model (kinect2_scene.hpp). The simulated camera renders its frame
// (SimTofCamera::render: points in its camera frame, and each pixel's surface); every point is moved into
// the Kinect's camera frame (same orientation, the Kinect `lift_m` higher in display coordinates, so that
// the hand is 0.5-1.2 m away, inside the sensor's range) and projected through the Kinect's intrinsics and
// distortion into its 512 x 424 pixels, nearest point kept (a 3 x 3 splat closes the gaps between the
// simulated camera's coarser samples). Kinect pixels outside the simulated camera's view get no return.
#pragma once

#include <cstdint>
#include <vector>

#include "hal/geometry.hpp"
#include "tests/drivers/kinect2/kinect2_scene.hpp"

namespace kinect2_test {

//! How far above the simulated kiosk camera the Kinect sits (display y, metres; same tilt).
inline constexpr float kKioskLiftM = 0.40f;

//! The Kinect's position in display coordinates (the value of the configuration's camera.pose.position_m).
hal::Vec3 kioskKinectPosition(float lift_m = kKioskLiftM);

//! The scene at the simulated script's frame `sim_frame`, seen by a Kinect with camera `cam` (whose rays are
//! `rays`). `hand_pixels`, when not null, receives the number of pixels that show the hand or the arm.
Scene makeKioskScene(const kinect2::DepthParams& cam, uint32_t sim_frame, float lift_m = kKioskLiftM,
                     uint32_t* hand_pixels = nullptr);

}  // namespace kinect2_test
