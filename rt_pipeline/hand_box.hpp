// The hand model: a PCA box over the chosen cluster's points and two spheres at its long-axis ends.
//
// Covariance 3x3 in double, eigen-decomposed with Eigen's fixed-size self-adjoint solver (no allocation).
// Axes are the eigenvectors by descending eigenvalue; when their determinant is negative the least
// significant one is flipped, so the frame is right-handed. Each extent is 6 sqrt(lambda), the +-3 sigma
// interval. The spheres have the radius of half the box's middle extent and sit on the long axis,
// one radius in from each end (touching the box's end faces).
#pragma once

#include <cstdint>
#include <span>

#include "rt_pipeline/types.hpp"

namespace rt {

//! Fits the box to the points whose `label` equals `which` (all points when label is null).
//! Returns false when fewer than 3 points match.
bool fitHandBox(std::span<const Point> points, const uint32_t* label, uint32_t which, HandBox& out);

//! Places the spheres from centre, axes and extents (after the axes or extents changed).
void placeSpheres(HandBox& box);

//! The box moved into another frame (camera to display coordinates).
HandBox transformBox(const HandBox& box, const hal::Pose& pose);

}  // namespace rt
