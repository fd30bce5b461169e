#include "tests/drivers/kinect2/kinect2_kiosk_scene.hpp"

#include <cmath>
#include <memory>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_scene.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/config/capacities.hpp"

namespace kinect2_test {

using namespace kinect2;

hal::Vec3 kioskKinectPosition(float lift_m) {
  hal::Vec3 p = drv::sim::kCameraInDisplay;
  p.y += lift_m;
  return p;
}

Scene makeKioskScene(const DepthParams& cam, uint32_t sim_frame, float lift_m, uint32_t* hand_pixels) {
  Scene s;
  s.depth_mm.assign(kPixels, 0.0f);
  s.reflectivity.assign(kPixels, 0.0f);
  s.saturate.assign(kPixels, 0);
  std::vector<uint8_t> hand_mask(kPixels, 0);

  drv::ManualClock clock;
  drv::sim::SimConfig sc;
  sc.noise = false;  // the forward model adds the Kinect's own noise
  const auto sim = std::make_unique<drv::sim::SimTofCamera>(sc, clock);
  const auto frame = std::make_unique<hal::TofFrame>();
  const auto labels = std::make_unique<drv::sim::PixelLabels>();
  if (frame->reserve(cfg::kTofWidth, cfg::kTofHeight) != fw::Status::Ok) return s;
  sim->render(sim_frame, *frame, nullptr, labels.get());

  // The simulated camera's centre in the Kinect's camera frame: both share the rotation, so a point moves by
  // R_display->camera (c_sim - c_kinect).
  const hal::Pose d2c = drv::sim::kioskDisplayToCamera();
  const hal::Vec3 shift = d2c.rotate(hal::Vec3{0.0f, -lift_m, 0.0f});

  const uint32_t n = static_cast<uint32_t>(frame->width) * frame->height;
  for (uint32_t p = 0; p < n; ++p) {
    if (!(frame->z[p] > 0.0f)) continue;
    const double x = frame->x[p] + shift.x, y = frame->y[p] + shift.y, z = frame->z[p] + shift.z;
    if (z <= 0.0) continue;
    // Distort the normalised point (the model undistortPixel inverts) into the Kinect's pixel grid.
    const double xn = x / z, yn = y / z, r2 = xn * xn + yn * yn;
    const double radial = 1.0 + r2 * (cam.k1 + r2 * (cam.k2 + r2 * cam.k3));
    const double xd = xn * radial + 2.0 * cam.p1 * xn * yn + cam.p2 * (r2 + 2.0 * xn * xn);
    const double yd = yn * radial + cam.p1 * (r2 + 2.0 * yn * yn) + 2.0 * cam.p2 * xn * yn;
    const int col = static_cast<int>(std::floor(xd * cam.fx + cam.cx)),
              row = static_cast<int>(std::floor(yd * cam.fy + cam.cy));
    const uint8_t id = labels->label[p] & drv::sim::PixelLabels::kSurfaceMask;
    const float zmm = static_cast<float>(z * 1000.0);
    for (int dr = -1; dr <= 1; ++dr) {
      for (int dc = -1; dc <= 1; ++dc) {
        const int c = col + dc, r = row + dr;
        if (c < 0 || c >= static_cast<int>(kWidth) || r < 0 || r >= static_cast<int>(kHeight)) continue;
        const uint32_t i = static_cast<uint32_t>(r) * kWidth + static_cast<uint32_t>(c);
        if (s.depth_mm[i] > 0.0f && s.depth_mm[i] <= zmm) continue;
        s.depth_mm[i] = zmm;
        s.reflectivity[i] = id < drv::sim::kSurfCount ? drv::sim::kReflectivity[id] : 0.3f;
        hand_mask[i] = drv::sim::isHandOrArm(id) ? 1 : 0;
      }
    }
  }
  uint32_t hand = 0;
  for (uint32_t i = 0; i < kPixels; ++i) hand += hand_mask[i];
  if (hand_pixels != nullptr) *hand_pixels = hand;
  return s;
}

}  // namespace kinect2_test
