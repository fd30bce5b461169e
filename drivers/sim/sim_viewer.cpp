#include "drivers/sim/sim_viewer.hpp"

#include <cmath>
#include <numbers>

namespace drv::sim {

hal::Vec3 SimViewer::head(int64_t t_ns, bool* present) const {
  const int64_t loop = c_.loop_ns > 0 ? c_.loop_ns : 1;
  int64_t tl = t_ns % loop;
  if (tl < 0) tl += loop;
  const bool away = tl >= c_.away_from_ns && tl < c_.away_to_ns;
  if (present) *present = !away;
  // Standing still: the path is frozen at its value at still_from for 2 s.
  const int64_t still_len = 2'000'000'000;
  int64_t tp = tl;
  if (tl >= c_.still_from_ns && tl < c_.still_from_ns + still_len) tp = c_.still_from_ns;
  const double t = static_cast<double>(tp) * 1e-9;
  const double two_pi = 2.0 * std::numbers::pi;
  const float sx = static_cast<float>(std::sin(two_pi * t / 6.0));
  const float sy = static_cast<float>(std::sin(two_pi * t / 2.5));
  const float sz = static_cast<float>(std::sin(two_pi * t / 10.0));
  return hal::Vec3{c_.centre.x + c_.sway_m * sx, c_.centre.y + c_.bob_m * sy, c_.centre.z + c_.depth_m * sz};
}

rt::EyePositions SimViewer::eyes(int64_t t_ns) const {
  bool present = false;
  const hal::Vec3 h = head(t_ns, &present);
  rt::EyePositions e;  // default viewing position
  e.t_ns = t_ns;
  if (!present) return e;
  e.left = hal::Vec3{h.x - 0.5f * c_.ipd_m, h.y, h.z};
  e.right = hal::Vec3{h.x + 0.5f * c_.ipd_m, h.y, h.z};
  e.tracked = 1;
  return e;
}

}  // namespace drv::sim
