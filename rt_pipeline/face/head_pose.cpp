#include "rt_pipeline/face/head_pose.hpp"

#include <cmath>

namespace rt::face {

WebcamIntrinsics WebcamIntrinsics::scaledTo(uint32_t w, uint32_t h) const {
  WebcamIntrinsics o = *this;
  if (width == 0 || height == 0) return o;
  const float sx = static_cast<float>(w) / static_cast<float>(width);
  const float sy = static_cast<float>(h) / static_cast<float>(height);
  o.width = w, o.height = h;
  o.fx = fx * sx, o.fy = fy * sy;
  o.cx = (cx + 0.5f) * sx - 0.5f, o.cy = (cy + 0.5f) * sy - 0.5f;
  return o;
}

hal::Pose defaultWebcamPose() {
  hal::Pose p;
  p.r[0][0] = -1, p.r[1][1] = -1, p.r[2][2] = -1;
  p.t = hal::Vec3{0.0f, 0.20f, 0.0f};
  return p;
}

fw::Result<hal::Vec3> headInCamera(const FaceBox& box, const HeadCalibration& cal) {
  const WebcamIntrinsics& k = cal.intrinsics;
  if (box.w <= 0 || box.h <= 0) return fw::Status::InvalidArg;
  if (!(k.fx > 0 && k.fy > 0 && cal.model.face_width_m > 0 && std::isfinite(k.cx) && std::isfinite(k.cy)))
    return fw::Status::InvalidArg;
  const float u = static_cast<float>(box.x) + 0.5f * static_cast<float>(box.w) - 0.5f;
  const float v = static_cast<float>(box.y) + cal.model.eye_line * static_cast<float>(box.h) - 0.5f;
  const float z = k.fx * cal.model.face_width_m / static_cast<float>(box.w);
  return hal::Vec3{(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z};
}

fw::Result<hal::Vec3> headInDisplay(const FaceBox& box, const HeadCalibration& cal) {
  const auto c = headInCamera(box, cal);
  if (!c.ok()) return c.status();
  return cal.cam_to_display.apply(c.value());
}

rt::EyePositions eyesAround(hal::Vec3 head, float ipd_m, int64_t t_ns, uint8_t tracked) {
  rt::EyePositions e;
  e.left = hal::Vec3{head.x - 0.5f * ipd_m, head.y, head.z};
  e.right = hal::Vec3{head.x + 0.5f * ipd_m, head.y, head.z};
  e.t_ns = t_ns;
  e.tracked = tracked;
  return e;
}

}  // namespace rt::face
