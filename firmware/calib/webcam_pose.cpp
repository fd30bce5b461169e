#include "firmware/calib/webcam_pose.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>

namespace fw::calib {

namespace {

Eigen::Vector3d toE(hal::Vec3 v) { return {v.x, v.y, v.z}; }

fw::Status refuse(WebcamRefusal why, WebcamRefusal& refusal, char (&message)[kMessageChars], const char* fmt,
                  double a = 0, double b = 0, double c = 0) {
  refusal = why;
  std::snprintf(message, kMessageChars, fmt, a, b, c);
  return fw::Status::InvalidArg;
}

//! Largest-variance direction and sqrt(second / first eigenvalue) of the centred points' scatter.
void principal(const Eigen::Vector3d* pts, uint32_t n, Eigen::Vector3d& dir, double& first, double& planarity) {
  Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
  for (uint32_t i = 0; i < n; ++i) s += pts[i] * pts[i].transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(s);  // eigenvalues ascending
  const Eigen::Vector3d ev = es.eigenvalues().cwiseMax(0.0);
  dir = es.eigenvectors().col(2);
  first = std::sqrt(ev(2));
  planarity = ev(2) > 0 ? std::sqrt(ev(1) / ev(2)) : 0.0;
}

}  // namespace

const char* webcamRefusalName(WebcamRefusal r) {
  switch (r) {
    case WebcamRefusal::None: return "none";
    case WebcamRefusal::TooFewReadings: return "too few readings";
    case WebcamRefusal::TooClose: return "stations too close";
    case WebcamRefusal::ResidualTooLarge: return "residual too large";
    case WebcamRefusal::ScaleOff: return "distances off";
    case WebcamRefusal::Degenerate: return "degenerate readings";
    case WebcamRefusal::FarFromConfigured: return "far from the configured rotation";
  }
  return "?";
}

uint32_t webcamStationsOnAxis(std::span<const float> distances_m, std::span<hal::Vec3> out) {
  const uint32_t n = static_cast<uint32_t>(std::min(distances_m.size(), out.size()));
  for (uint32_t i = 0; i < n; ++i) out[i] = hal::Vec3{0.0f, 0.0f, -distances_m[i]};
  return n;
}

fw::Status solveWebcamPose(std::span<const WebcamStation> stations, const hal::Pose& configured,
                           const WebcamPoseParams& p, WebcamPoseFit& out, WebcamRefusal& refusal,
                           char (&message)[kMessageChars]) {
  refusal = WebcamRefusal::None;
  message[0] = '\0';
  const uint32_t n = static_cast<uint32_t>(stations.size());
  if (n < 2 || n > kMaxWebcamStations)
    return refuse(WebcamRefusal::TooFewReadings, refusal, message,
                  "%.0f stations: stand at 2 to %.0f marked points (e.g. 0.5 m and 1.2 m on the display's axis)",
                  double(n), double(kMaxWebcamStations));
  Eigen::Vector3d mean_c[kMaxWebcamStations], disp[kMaxWebcamStations];
  uint32_t total = 0;
  for (uint32_t i = 0; i < n; ++i) {
    const auto& st = stations[i];
    if (st.head_camera.size() < p.min_readings)
      return refuse(WebcamRefusal::TooFewReadings, refusal, message,
                    "station %.0f: %.0f face readings, at least %.0f needed: stay at the mark facing the display "
                    "until the face is tracked",
                    double(i + 1), double(st.head_camera.size()), double(p.min_readings));
    Eigen::Vector3d m = Eigen::Vector3d::Zero();
    for (const hal::Vec3& c : st.head_camera) {
      if (!(std::isfinite(c.x) && std::isfinite(c.y) && std::isfinite(c.z) && c.z > 0))
        return refuse(WebcamRefusal::Degenerate, refusal, message,
                      "station %.0f: a head reading that is not in front of the webcam", double(i + 1));
      m += toE(c);
    }
    mean_c[i] = m / double(st.head_camera.size());
    disp[i] = toE(st.display_point);
    total += static_cast<uint32_t>(st.head_camera.size());
  }
  double sep = 0;
  for (uint32_t i = 0; i < n; ++i)
    for (uint32_t j = i + 1; j < n; ++j) sep = std::max(sep, (disp[i] - disp[j]).norm());
  if (sep < p.min_separation_m)
    return refuse(WebcamRefusal::TooClose, refusal, message,
                  "the stations are %.2f m apart, at least %.2f m needed: mark them farther apart "
                  "(e.g. 0.5 m and 1.2 m from the glass)",
                  sep, double(p.min_separation_m));

  Eigen::Vector3d cbar = Eigen::Vector3d::Zero(), pbar = Eigen::Vector3d::Zero();
  for (uint32_t i = 0; i < n; ++i) cbar += mean_c[i], pbar += disp[i];
  cbar /= double(n), pbar /= double(n);
  Eigen::Vector3d a[kMaxWebcamStations], b[kMaxWebcamStations];
  for (uint32_t i = 0; i < n; ++i) a[i] = mean_c[i] - cbar, b[i] = disp[i] - pbar;

  Eigen::Vector3d dir_a, dir_b;
  double len_a = 0, len_b = 0, plan_a = 0, plan_b = 0;
  principal(a, n, dir_a, len_a, plan_a);
  principal(b, n, dir_b, len_b, plan_b);
  if (len_a < 0.25 * p.min_separation_m)
    return refuse(WebcamRefusal::Degenerate, refusal, message,
                  "the head readings of the stations lie within %.3f m of each other: the same place was read "
                  "at every station (did the viewer move between the marks?)",
                  len_a);

  Eigen::Matrix3d r0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r0(i, j) = configured.r[i][j];
  Eigen::Matrix3d r;
  const bool full = p.fit_rotation && n >= 3 && plan_b >= p.min_planarity;
  if (full) {
    if (plan_a < 0.5 * p.min_planarity)
      return refuse(WebcamRefusal::Degenerate, refusal, message,
                    "the stations span a plane (%.2f) but the head readings a line (%.2f): check the stations' "
                    "coordinates",
                    plan_b, plan_a);
    // Kabsch in the camera's upright frame (y flipped): a proper rotation, then the reflection.
    const Eigen::Matrix3d flip = Eigen::Vector3d(1, -1, 1).asDiagonal();
    Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
    for (uint32_t i = 0; i < n; ++i) h += (flip * a[i]) * b[i].transpose();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Eigen::Matrix3d u = svd.matrixU(), v = svd.matrixV();
    Eigen::Vector3d d(1, 1, (v * u.transpose()).determinant() < 0 ? -1 : 1);
    r = v * d.asDiagonal() * u.transpose() * flip;
  } else if (!p.fit_rotation) {
    double sgn = 0;
    for (uint32_t i = 0; i < n; ++i) sgn += (r0 * a[i]).dot(b[i]);
    if (sgn <= 0)
      return refuse(WebcamRefusal::Degenerate, refusal, message,
                    "the head readings run against the stations as the configured pose sees them: check "
                    "[webcam.pose] rotation_deg (a webcam facing the viewer has ry = 180)");
    r = r0;
  } else {
    // Stations on a line: turn the configured rotation by the least rotation that maps the readings' line
    // onto the stations' line; the roll about it stays the configured one.
    double sgn = 0;
    for (uint32_t i = 0; i < n; ++i) sgn += a[i].dot(dir_a) * b[i].dot(dir_b);
    if (sgn < 0) dir_a = -dir_a;
    const Eigen::Vector3d seen = r0 * dir_a;
    const Eigen::Quaterniond q = Eigen::Quaterniond::FromTwoVectors(seen, dir_b);
    r = q.toRotationMatrix() * r0;
  }
  double num = 0, den = 0;
  for (uint32_t i = 0; i < n; ++i) num += b[i].dot(r * a[i]), den += a[i].squaredNorm();
  const double s = den > 0 ? num / den : 0;
  if (!(s >= p.min_scale && s <= p.max_scale))
    return refuse(WebcamRefusal::ScaleOff, refusal, message,
                  "the tracker's distances between the stations are %.2f times the marked ones (%.2f..%.2f "
                  "accepted): check [webcam.intrinsics], that the marks are where they say and that one face was "
                  "seen",
                  den > 0 && s > 0 ? 1.0 / s : 0.0, 1.0 / double(p.max_scale), 1.0 / double(p.min_scale));
  const Eigen::Vector3d t = pbar - s * r * cbar;

  double sum2 = 0, worst = 0;
  for (uint32_t i = 0; i < n; ++i)
    for (const hal::Vec3& c : stations[i].head_camera) {
      const double e = (s * r * toE(c) + t - disp[i]).norm();
      sum2 += e * e;
      worst = std::max(worst, e);
    }
  const double rms = std::sqrt(sum2 / double(total));

  out = WebcamPoseFit{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.cam_to_display.r[i][j] = static_cast<float>(r(i, j));
  out.cam_to_display.t = hal::Vec3{static_cast<float>(t.x()), static_cast<float>(t.y()), static_cast<float>(t.z())};
  out.scale = static_cast<float>(s);
  out.rms_m = static_cast<float>(rms);
  out.worst_m = static_cast<float>(worst);
  out.readings = total;
  out.stations = n;
  out.full_rotation = full;
  const double c = std::clamp(((r * r0.transpose()).trace() - 1.0) * 0.5, -1.0, 1.0);
  out.turned_deg = static_cast<float>(std::acos(c) * 180.0 / 3.14159265358979323846);
  if (rms > p.max_rms_m)
    return refuse(WebcamRefusal::ResidualTooLarge, refusal, message,
                  "the head readings scatter %.3f m RMS about the fit (at most %.3f m): stand still at each mark, "
                  "facing the display, alone in the webcam's view, and take the readings again",
                  rms, double(p.max_rms_m));
  if (out.turned_deg > p.max_turn_deg)
    return refuse(WebcamRefusal::FarFromConfigured, refusal, message,
                  "the fit turns the webcam %.0f degrees from [webcam.pose] rotation_deg (at most %.0f): measure "
                  "the rotation again (a webcam on the top edge facing the viewer has ry = 180)",
                  double(out.turned_deg), double(p.max_turn_deg));
  return fw::Status::Ok;
}

}  // namespace fw::calib
