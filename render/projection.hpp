// Head-coupled off-axis projection: Kooima's generalized perspective projection ("Generalized Perspective
// Projection", R. Kooima, 2008) from the display's physical corners and one eye position.
//
// Inputs are in display coordinates (metres; origin at the display centre, x right, y up, z away from the
// viewer into the space behind the panel; a left-handed frame). OpenGL's eye space is right-handed with the
// viewer looking down -z, so viewProjection() first mirrors z (display (x, y, z) -> GL world (x, y, -z)) and
// then applies Kooima's P * M^T * T. The mirror reverses triangle winding; the renderer does not cull.
//
// The screen is given by three corners: lower-left pa, lower-right pb and upper-left pc, as seen by the
// viewer. They need not be axis-aligned or centred (a calibrated, slightly rotated panel is fine).
#pragma once

#include <array>

#include "firmware/base/error_text.hpp"
#include "firmware/base/status.hpp"
#include "hal/geometry.hpp"

namespace render {

//! A 4x4 matrix, column-major as OpenGL takes it: m[col * 4 + row].
struct Mat4 {
  std::array<float, 16> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  float at(int row, int col) const { return m[col * 4 + row]; }
  float& at(int row, int col) { return m[col * 4 + row]; }
};

Mat4 operator*(const Mat4& a, const Mat4& b);

//! The panel's physical corners in display coordinates (metres).
struct ScreenCorners {
  hal::Vec3 pa{};  //!< lower left
  hal::Vec3 pb{};  //!< lower right
  hal::Vec3 pc{};  //!< upper left
};

//! The default panel: 0.480 m x 0.288 m (a 22-inch-class 5:3 transparent panel, square 0.6 mm pixels at
//! 800x480), centred on the origin in the plane z = 0.
inline constexpr float kDefaultPanelWidthM = 0.480f;
inline constexpr float kDefaultPanelHeightM = 0.288f;

//! A centred, axis-aligned panel of the given size in the plane z = 0.
ScreenCorners centredPanel(float width_m, float height_m);

//! InvalidArg when the corners are degenerate (a side shorter than 1 mm) or pb - pa and pc - pa are not
//! perpendicular within 1 degree. `why` (optional) gets a static explanation.
fw::Status validate(const ScreenCorners& s, fw::ErrorText* why);

//! Clip distances along the screen normal (metres from the eye).
struct ClipRange {
  float near_m = 0.05f;
  float far_m = 4.0f;
};

//! The complete view-projection matrix for `eye` (display coordinates) and the screen: it maps a point in
//! display coordinates to clip space. InvalidArg when the eye is not in front of the screen (on the
//! viewer's side, at least 1 mm from the plane) or the clip range is not 0 < near < far.
fw::Status viewProjection(const ScreenCorners& s, hal::Vec3 eye, ClipRange clip, Mat4* out);

//! Where the ray from `eye` through `p` meets the screen, in pixels of a width x height image whose top-left
//! corner is the panel's upper-left corner (x right, y down; pixel (i, j) covers [i, i+1) x [j, j+1)).
//! Plain ray-plane geometry, independent of the matrices above: the tests check one against the other.
//! False when p is not beyond the eye along the view direction.
bool predictPixel(const ScreenCorners& s, hal::Vec3 eye, hal::Vec3 p, int width, int height, float* px, float* py);

//! Applies `m` to (p, 1) and divides by w; false when w <= 0.
bool projectNdc(const Mat4& m, hal::Vec3 p, float* x, float* y, float* z);

}  // namespace render
