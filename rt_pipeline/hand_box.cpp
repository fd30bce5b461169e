#include "rt_pipeline/hand_box.hpp"

#include <Eigen/Dense>
#include <cmath>

namespace rt {

void placeSpheres(HandBox& box) {
  box.sphere_radius = 0.5f * box.extents[1];
  const float offset = std::max(0.0f, 0.5f * box.extents[0] - box.sphere_radius);
  box.sphere_centres[0] = box.centre + offset * box.axes[0];
  box.sphere_centres[1] = box.centre - offset * box.axes[0];
}

bool fitHandBox(std::span<const Point> points, const uint32_t* label, uint32_t which, HandBox& out) {
  const uint32_t n = static_cast<uint32_t>(points.size());
  double sx = 0, sy = 0, sz = 0;
  uint32_t m = 0;
  for (uint32_t i = 0; i < n; ++i) {
    if (label && label[i] != which) continue;
    sx += points[i].x;
    sy += points[i].y;
    sz += points[i].z;
    ++m;
  }
  if (m < 3) return false;
  const double mx = sx / m, my = sy / m, mz = sz / m;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (uint32_t i = 0; i < n; ++i) {
    if (label && label[i] != which) continue;
    const Eigen::Vector3d d(points[i].x - mx, points[i].y - my, points[i].z - mz);
    cov.noalias() += d * d.transpose();
  }
  cov /= double(m);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  // Eigen orders eigenvalues ascending; axis 0 is the most significant.
  Eigen::Matrix3d axes;
  for (int a = 0; a < 3; ++a) axes.col(a) = es.eigenvectors().col(2 - a);
  if (axes.determinant() < 0) axes.col(2) = -axes.col(2);
  out = {};
  out.centre = {float(mx), float(my), float(mz)};
  for (int a = 0; a < 3; ++a) {
    const double lambda = std::max(0.0, es.eigenvalues()(2 - a));
    out.eigenvalues[a] = float(lambda);
    out.extents[a] = float(6.0 * std::sqrt(lambda));
    out.axes[a] = {float(axes(0, a)), float(axes(1, a)), float(axes(2, a))};
  }
  out.points = m;
  placeSpheres(out);
  return true;
}

HandBox transformBox(const HandBox& box, const hal::Pose& pose) {
  HandBox o = box;
  o.centre = pose.apply(box.centre);
  for (int a = 0; a < 3; ++a) o.axes[a] = pose.rotate(box.axes[a]);
  for (int s = 0; s < 2; ++s) o.sphere_centres[s] = pose.apply(box.sphere_centres[s]);
  return o;
}

}  // namespace rt
