#include "render/projection.hpp"

#include <cmath>

namespace render {
namespace {

hal::Vec3 toGl(hal::Vec3 v) { return {v.x, v.y, -v.z}; }

}  // namespace

Mat4 operator*(const Mat4& a, const Mat4& b) {
  Mat4 r;
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      float s = 0;
      for (int k = 0; k < 4; ++k) s += a.at(i, k) * b.at(k, j);
      r.at(i, j) = s;
    }
  }
  return r;
}

ScreenCorners centredPanel(float width_m, float height_m) {
  const float hw = 0.5f * width_m, hh = 0.5f * height_m;
  return {
      {-hw, -hh, 0.0f},
      {hw,  -hh, 0.0f},
      {-hw, hh,  0.0f}
  };
}

fw::Status validate(const ScreenCorners& s, fw::ErrorText* why) {
  const hal::Vec3 r = s.pb - s.pa, u = s.pc - s.pa;
  const float lr = hal::norm(r), lu = hal::norm(u);
  if (!(lr >= 1e-3f) || !(lu >= 1e-3f)) {
    return fw::fail(why, fw::Status::InvalidArg, "screen corners are degenerate (a side is shorter than 1 mm)");
  }
  if (std::fabs(hal::dot(r, u)) / (lr * lu) > std::sin(1.0f * 3.14159265f / 180.0f)) {
    return fw::fail(why, fw::Status::InvalidArg,
                    "screen corners: lower-right - lower-left and upper-left - lower-left are not perpendicular");
  }
  return fw::Status::Ok;
}

fw::Status viewProjection(const ScreenCorners& s, hal::Vec3 eye, ClipRange clip, Mat4* out) {
  if (validate(s, nullptr) != fw::Status::Ok) return fw::Status::InvalidArg;
  if (!(clip.near_m > 0.0f) || !(clip.far_m > clip.near_m)) return fw::Status::InvalidArg;
  // Kooima, in GL's right-handed world (display z mirrored).
  const hal::Vec3 pa = toGl(s.pa), pb = toGl(s.pb), pc = toGl(s.pc), pe = toGl(eye);
  const hal::Vec3 vr = hal::normalized(pb - pa);
  const hal::Vec3 vu = hal::normalized(pc - pa);
  const hal::Vec3 vn = hal::normalized(hal::cross(vr, vu));  // towards the viewer
  const hal::Vec3 va = pa - pe, vb = pb - pe, vc = pc - pe;
  const float d = -hal::dot(va, vn);  // eye to screen plane
  if (!(d >= 1e-3f)) return fw::Status::InvalidArg;
  const float n = clip.near_m, f = clip.far_m;
  const float l = hal::dot(vr, va) * n / d, r = hal::dot(vr, vb) * n / d;
  const float b = hal::dot(vu, va) * n / d, t = hal::dot(vu, vc) * n / d;
  Mat4 p;  // glFrustum(l, r, b, t, n, f)
  p.at(0, 0) = 2 * n / (r - l);
  p.at(0, 2) = (r + l) / (r - l);
  p.at(1, 1) = 2 * n / (t - b);
  p.at(1, 2) = (t + b) / (t - b);
  p.at(2, 2) = -(f + n) / (f - n);
  p.at(2, 3) = -2 * f * n / (f - n);
  p.at(3, 2) = -1;
  p.at(3, 3) = 0;
  Mat4 mt;  // rows vr, vu, vn: world to screen-aligned axes
  const hal::Vec3 rows[3] = {vr, vu, vn};
  for (int i = 0; i < 3; ++i) {
    mt.at(i, 0) = rows[i].x;
    mt.at(i, 1) = rows[i].y;
    mt.at(i, 2) = rows[i].z;
  }
  Mat4 tr;  // translate the eye to the origin
  tr.at(0, 3) = -pe.x;
  tr.at(1, 3) = -pe.y;
  tr.at(2, 3) = -pe.z;
  Mat4 mirror;  // display (left-handed) to GL world (right-handed)
  mirror.at(2, 2) = -1;
  *out = p * mt * tr * mirror;
  return fw::Status::Ok;
}

bool predictPixel(const ScreenCorners& s, hal::Vec3 eye, hal::Vec3 p, int width, int height, float* px, float* py) {
  const hal::Vec3 r = s.pb - s.pa, u = s.pc - s.pa;
  const hal::Vec3 nrm = hal::normalized(hal::cross(r, u));
  const float denom = hal::dot(p - eye, nrm);
  if (std::fabs(denom) < 1e-9f) return false;
  const float t = hal::dot(s.pa - eye, nrm) / denom;
  if (!(t > 0.0f)) return false;
  const hal::Vec3 hit = eye + t * (p - eye);
  const float fu = hal::dot(hit - s.pa, r) / hal::dot(r, r);  // 0 at the left edge, 1 at the right
  const float fv = hal::dot(hit - s.pa, u) / hal::dot(u, u);  // 0 at the bottom, 1 at the top
  *px = fu * static_cast<float>(width);
  *py = (1.0f - fv) * static_cast<float>(height);
  return true;
}

bool projectNdc(const Mat4& m, hal::Vec3 p, float* x, float* y, float* z) {
  float c[4];
  for (int i = 0; i < 4; ++i) c[i] = m.at(i, 0) * p.x + m.at(i, 1) * p.y + m.at(i, 2) * p.z + m.at(i, 3);
  if (!(c[3] > 0.0f)) return false;
  *x = c[0] / c[3];
  *y = c[1] / c[3];
  *z = c[2] / c[3];
  return true;
}

}  // namespace render
