#include "firmware/calib/calibration.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "rt_pipeline/pixel_stage.hpp"

namespace fw::calib {
namespace {

using hal::Vec3;
constexpr double kRadToDeg = 57.29577951308232;

// Columns up to kMaxTargets, no heap.
using Points3 = Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, kMaxTargets>;

Points3 toMatrix(std::span<const Vec3> v) {
  Points3 m(3, static_cast<Eigen::Index>(v.size()));
  for (size_t i = 0; i < v.size(); ++i) m.col(static_cast<Eigen::Index>(i)) << v[i].x, v[i].y, v[i].z;
  return m;
}

// Largest distance between two points, and the ratio of the centred points' second to first singular value.
void spreadOf(std::span<const Vec3> v, float& spread, float& planarity) {
  spread = 0;
  for (size_t i = 0; i < v.size(); ++i)
    for (size_t j = i + 1; j < v.size(); ++j) spread = std::max(spread, hal::norm(v[i] - v[j]));
  const Points3 m = toMatrix(v);
  const Eigen::Vector3d mean = m.rowwise().mean();
  const Points3 c = m.colwise() - mean;
  const Eigen::Matrix3d s = c * c.transpose();  // scatter: eigenvalues are the squared singular values
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(s, Eigen::EigenvaluesOnly);
  const Eigen::Vector3d ev = es.eigenvalues();  // ascending
  const double s1 = std::sqrt(std::max(ev(2), 0.0)), s2 = std::sqrt(std::max(ev(1), 0.0));
  planarity = s1 > 0 ? static_cast<float>(s2 / s1) : 0.0f;
}

float medianOf(float* v, uint32_t n) {
  if (n == 0) return 0;
  std::sort(v, v + n);
  return n % 2 ? v[n / 2] : 0.5f * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

const char* refusalName(Refusal r) {
  switch (r) {
    case Refusal::None: return "none";
    case Refusal::TooFewTargets: return "too_few_targets";
    case Refusal::TooClose: return "too_close";
    case Refusal::Collinear: return "collinear";
    case Refusal::HandLost: return "hand_lost";
    case Refusal::HandMoved: return "hand_moved";
    case Refusal::ResidualTooLarge: return "residual_too_large";
    case Refusal::NotConverged: return "not_converged";
  }
  return "?";
}

uint32_t layoutTargets(const LayoutParams& p, std::span<Vec3> out) {
  if (!(p.width_m > 0) || !(p.height_m > 0) || p.columns < 2 || p.rows < 2 || !(p.margin >= 0 && p.margin < 0.5f))
    return 0;
  const uint32_t per_depth = p.columns * p.rows;
  const uint32_t n = p.depth_guide ? 2 * per_depth : per_depth;
  if (n > out.size()) return 0;
  const float x0 = -0.5f * p.width_m * (1 - 2 * p.margin), y0 = 0.5f * p.height_m * (1 - 2 * p.margin);
  const float dx = -2 * x0 / static_cast<float>(p.columns - 1), dy = -2 * y0 / static_cast<float>(p.rows - 1);
  uint32_t k = 0;
  const uint32_t depths = p.depth_guide ? 2 : 1;
  for (uint32_t d = 0; d < depths; ++d) {
    const float z = !p.depth_guide ? p.glass_z_m : (d == 0 ? p.depth_near_m : p.depth_far_m);
    for (uint32_t r = 0; r < p.rows; ++r)
      for (uint32_t c = 0; c < p.columns; ++c)
        out[k++] = {x0 + dx * static_cast<float>(c), y0 + dy * static_cast<float>(r), z};
  }
  return k;
}

bool fingertipOf(std::span<const rt::Point> cloud, const uint32_t* labels, uint32_t which, const rt::HandBox& box,
                 Vec3 reach, float band_m, float finger_radius_m, Vec3& tip) {
  Vec3 axis = box.axes[0];
  if (hal::dot(axis, reach) < 0) axis = -1.0f * axis;
  float best = -1e30f;
  bool any = false;
  for (size_t i = 0; i < cloud.size(); ++i) {
    if (labels != nullptr && labels[i] != which) continue;
    const float s = hal::dot(cloud[i] - box.centre, axis);
    if (s > best) best = s;
    any = true;
  }
  if (!any) return false;
  double sx = 0, sy = 0, sz = 0;
  uint32_t n = 0;
  for (size_t i = 0; i < cloud.size(); ++i) {
    if (labels != nullptr && labels[i] != which) continue;
    if (hal::dot(cloud[i] - box.centre, axis) < best - band_m) continue;
    sx += cloud[i].x;
    sy += cloud[i].y;
    sz += cloud[i].z;
    ++n;
  }
  tip = {static_cast<float>(sx / n), static_cast<float>(sy / n), static_cast<float>(sz / n)};
  if (finger_radius_m > 0) {
    // The finger ends in a cap of about this radius. The camera sees its silhouette, whose extreme point along
    // the axis lies short of the true tip by r (u - axis), u being the axis made perpendicular to the ray.
    const Vec3 d = hal::normalized(tip);
    const Vec3 perp = axis - hal::dot(axis, d) * d;
    if (hal::norm(perp) > 1e-3f) tip = tip + finger_radius_m * (axis - hal::normalized(perp));
  }
  return true;
}

bool fingertipCap(std::span<const rt::Point> cloud, const uint32_t* labels, uint32_t which, const rt::HandBox& box,
                  Vec3 reach, const FingertipParams& p, Vec3& tip, uint32_t* cap_points, const CapSource* source) {
  if (cap_points != nullptr) *cap_points = 0;
  Vec3 axis = box.axes[0];
  if (hal::dot(axis, reach) < 0) axis = -1.0f * axis;
  // The (skip_extreme + 1)-th largest projection: a few flying points do not define the end.
  constexpr uint32_t kTop = 8;
  const uint32_t keep = std::min<uint32_t>(p.skip_extreme + 1, kTop);
  float top[kTop];
  uint32_t top_i[kTop];
  uint32_t n_top = 0;
  for (size_t i = 0; i < cloud.size(); ++i) {
    if (labels != nullptr && labels[i] != which) continue;
    const float s = hal::dot(cloud[i] - box.centre, axis);
    if (n_top < keep) {
      top[n_top] = s, top_i[n_top] = static_cast<uint32_t>(i), ++n_top;
    } else if (s > top[keep - 1]) {
      top[keep - 1] = s, top_i[keep - 1] = static_cast<uint32_t>(i);
    } else {
      continue;
    }
    for (uint32_t k = n_top - 1; k > 0 && top[k] > top[k - 1]; --k)
      std::swap(top[k], top[k - 1]), std::swap(top_i[k], top_i[k - 1]);
  }
  if (n_top == 0) return false;
  // The finger: the ends of two fingers, a speck or a mixed pixel can all lie within the band of the extreme,
  // and which of them is the farthest changes with the noise from frame to frame. Of the points within
  // band_m of it, the one with the most of them within lateral_m across the axis is on the finger that
  // reaches farthest with a body (ties: the farther one); its neighbours give the end and the cap's line.
  uint32_t band_i[kMaxCapPoints];
  uint32_t n_band = 0;
  for (size_t i = 0; i < cloud.size() && n_band < kMaxCapPoints; ++i) {
    if (labels != nullptr && labels[i] != which) continue;
    if (hal::dot(cloud[i] - box.centre, axis) >= top[n_top - 1] - p.band_m) band_i[n_band++] = static_cast<uint32_t>(i);
  }
  auto across = [&](Vec3 d) { return hal::norm(d - hal::dot(d, axis) * axis); };
  uint32_t seed = top_i[n_top - 1], seed_count = 0;
  float seed_s = -1e30f;
  for (uint32_t a = 0; a < n_band; ++a) {
    uint32_t count = 0;
    for (uint32_t b = 0; b < n_band; ++b) count += across(cloud[band_i[b]] - cloud[band_i[a]]) <= p.lateral_m ? 1 : 0;
    const float s = hal::dot(cloud[band_i[a]] - box.centre, axis);
    if (count > seed_count || (count == seed_count && s > seed_s)) seed = band_i[a], seed_count = count, seed_s = s;
  }
  float s_ext = -1e30f;
  Vec3 p_ext{};
  uint32_t n_seed = 0;
  for (uint32_t b = 0; b < n_band; ++b) {
    const Vec3 q = cloud[band_i[b]];
    if (across(q - cloud[seed]) > p.lateral_m) continue;
    s_ext = std::max(s_ext, hal::dot(q - box.centre, axis));
    p_ext = p_ext + q;
    ++n_seed;
  }
  if (n_seed == 0) return false;
  s_ext = std::min(s_ext, top[n_top - 1]);  // the skipped farthest points still do not define the end
  p_ext = (1.0f / static_cast<float>(n_seed)) * p_ext;
  Vec3 cap[kMaxCapPoints];
  uint32_t n = 0;
  // Wider than the first fit's band along the axis: the later ones choose by the centre.
  auto inCap = [&](Vec3 q) {
    const Vec3 d = q - p_ext;
    return hal::dot(q - box.centre, axis) - s_ext >= -2 * p.band_m &&
           hal::norm(d - hal::dot(d, axis) * axis) <= p.lateral_m;
  };
  const hal::TofFrameView* f = source != nullptr ? &source->frame : nullptr;
  if (f != nullptr && source->stride > 1 && source->pixels != nullptr && f->x && f->y && f->z && f->width > 0 &&
      p_ext.z > 0) {
    // Every foreground pixel of a window that holds the cap at the extreme's depth.
    const uint32_t w = f->width, h = f->height;
    const uint32_t pe = source->pixels->pixelOf(seed);
    const int u0 = static_cast<int>(pe % w), v0 = static_cast<int>(pe / w);
    const float reach_m = 2 * p.band_m + p.lateral_m;
    auto half = [&](float focal) {
      return std::clamp(static_cast<int>(std::ceil(focal * reach_m / p_ext.z)) + 1, 1, kMaxCapWindowPx);
    };
    const int hu = half(f->intrinsics.fx), hv = half(f->intrinsics.fy);
    for (int v = std::max(v0 - hv, 0); v <= std::min(v0 + hv, static_cast<int>(h) - 1); ++v) {
      for (int u = std::max(u0 - hu, 0); u <= std::min(u0 + hu, static_cast<int>(w) - 1) && n < kMaxCapPoints; ++u) {
        const uint32_t i = static_cast<uint32_t>(v) * w + static_cast<uint32_t>(u);
        if (!source->pixels->foreground(i)) continue;
        const Vec3 q{f->x[i], f->y[i], f->z[i]};
        if (inCap(q)) cap[n++] = q;
      }
    }
  } else {
    for (size_t i = 0; i < cloud.size() && n < kMaxCapPoints; ++i) {
      if (labels != nullptr && labels[i] != which) continue;
      if (inCap(cloud[i])) cap[n++] = cloud[i];
    }
  }
  if (n < std::max<uint32_t>(p.min_points, 4)) return false;
  const double r = p.finger_radius_m;
  // The finger's end as a capsule of radius r whose axis runs along `axis` and ends at the centre c: a point
  // beyond c along the axis lies on the end's sphere, one behind it on the cylinder (its distance to the
  // axis' line is r). Seen from behind (the camera looks along the reach, most of the sphere is hidden behind
  // the finger), the visible points are mostly the cylinder's: a sphere fitted to them alone puts its centre
  // r behind them along the view, millimetres beyond the end. The cylinder's points fix c across the axis,
  // the few visible points of the end its place along it.
  const Eigen::Vector3d ax(axis.x, axis.y, axis.z);
  bool use[kMaxCapPoints];
  uint32_t used = 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (uint32_t i = 0; i < n; ++i) {
    use[i] = hal::dot(cap[i] - box.centre, axis) >= s_ext - p.band_m;
    if (use[i]) mean += Eigen::Vector3d(cap[i].x, cap[i].y, cap[i].z), ++used;
  }
  if (used < std::max<uint32_t>(p.min_points, 4)) return false;
  mean /= double(used);
  for (uint32_t i = 0; i < n; ++i) use[i] = true;
  used = n;
  // Start on the axis' line, r behind the visible surface along the view; along the axis where the end's
  // farthest visible point is for this view (r sin(angle between the axis and the view) beyond c).
  const Eigen::Vector3d view = mean.normalized();
  const double sin_view = std::sqrt(std::max(0.0, 1.0 - std::pow(view.dot(ax), 2)));
  Eigen::Vector3d c = mean + r * view;
  const Eigen::Vector3d centre(box.centre.x, box.centre.y, box.centre.z);
  c += ((double(s_ext) - r * sin_view) - (c - centre).dot(ax)) * ax;
  // |p - c| - r beyond c, the distance to the axis' line - r behind it; d: p's offset from its nearest axis point.
  auto offset = [&](uint32_t i) {
    const Eigen::Vector3d d = Eigen::Vector3d(cap[i].x, cap[i].y, cap[i].z) - c;
    const double a = d.dot(ax);
    return a >= 0 ? d : Eigen::Vector3d(d - a * ax);
  };
  for (int it = 0; it < 16; ++it) {
    if (it == 4 || it == 8 || it == 12) {
      // Once c is roughly right: without the mixed pixels and specks. The trim follows the noise: 2.5 times
      // the RMS residual of the points used so far, at least trim_m.
      double ss = 0;
      for (uint32_t i = 0; i < n; ++i)
        if (use[i]) ss += std::pow(offset(i).norm() - r, 2);
      const double trim = std::max<double>(p.trim_m, 2.5 * std::sqrt(ss / std::max<uint32_t>(used, 1)));
      used = 0;
      for (uint32_t i = 0; i < n; ++i) {
        use[i] = std::fabs(offset(i).norm() - r) <= trim;
        used += use[i] ? 1 : 0;
      }
      if (used < std::max<uint32_t>(p.min_points, 4)) return false;
    }
    Eigen::Matrix3d jtj = Eigen::Matrix3d::Zero();
    Eigen::Vector3d jte = Eigen::Vector3d::Zero();
    for (uint32_t i = 0; i < n; ++i) {
      if (!use[i]) continue;
      const Eigen::Vector3d d = offset(i);
      const double dn = d.norm();
      if (dn < 1e-9) continue;
      const Eigen::Vector3d j = -d / dn;  // d(|d| - r) / dc (across the axis only behind c)
      jtj += j * j.transpose();
      jte += j * (dn - r);
    }
    // A small damping keeps the step bounded where the points constrain c weakly (along the axis: the end).
    jtj += 1e-6 * double(used) * Eigen::Matrix3d::Identity();
    const Eigen::Vector3d step = jtj.ldlt().solve(-jte);
    if (!step.allFinite()) return false;
    c += step;
  }
  if (!c.allFinite() || (c - mean).norm() > 3 * r) return false;
  tip = Vec3{static_cast<float>(c.x()), static_cast<float>(c.y()), static_cast<float>(c.z())} +
        static_cast<float>(r) * axis;
  if (cap_points != nullptr) *cap_points = used;
  return true;
}

StillnessDetector::Event StillnessDetector::add(int64_t t_ns, Vec3 p) {
  if (n_ == 0) {
    n_ = 1;
    sx_ = p.x, sy_ = p.y, sz_ = p.z;
    t0_ = t_ns;
    return Event::Started;
  }
  if (hal::norm(p - mean()) > radius_m_) {
    if (strays_ < max_strays_ && n_ > 1) {  // a single wrong fingertip (another finger's end, a mixed pixel): dropped
      ++strays_;
      return Event::None;
    }
    strays_ = 0;
    n_ = 1;
    sx_ = p.x, sy_ = p.y, sz_ = p.z;
    t0_ = t_ns;
    return Event::Moved;
  }
  strays_ = 0;
  ++n_;
  sx_ += p.x, sy_ += p.y, sz_ += p.z;
  if (t_ns - t0_ >= hold_ns_ && n_ >= min_samples_) return Event::Still;
  return Event::None;
}

Vec3 StillnessDetector::mean() const {
  if (n_ == 0) return {};
  const double inv = 1.0 / n_;
  return {static_cast<float>(sx_ * inv), static_cast<float>(sy_ * inv), static_cast<float>(sz_ * inv)};
}

float StillnessDetector::progress(int64_t t_ns) const {
  if (n_ == 0 || hold_ns_ <= 0) return 0;
  return std::clamp(static_cast<float>(t_ns - t0_) / static_cast<float>(hold_ns_), 0.0f, 1.0f);
}

fw::Status fitRigid(std::span<const Vec3> cam, std::span<const Vec3> disp, const FitLimits& lim, Fit& out,
                    Refusal& refusal, char (&message)[kMessageChars]) {
  refusal = Refusal::None;
  message[0] = 0;
  const uint32_t n = static_cast<uint32_t>(std::min(cam.size(), disp.size()));
  if (n < std::max<uint32_t>(lim.min_pairs, 3) || n > kMaxTargets || cam.size() != disp.size()) {
    refusal = Refusal::TooFewTargets;
    std::snprintf(message, kMessageChars,
                  "too few targets: %u taken, at least %u are needed; lay out more targets (a wider grid, or a "
                  "depth guide for a second depth)",
                  n, std::max<uint32_t>(lim.min_pairs, 3));
    return fw::Status::InvalidArg;
  }
  const std::span<const Vec3> sides[2] = {disp, cam};
  const char* names[2] = {"the targets", "the fingertip points the camera saw"};
  for (int s = 0; s < 2; ++s) {
    float spread = 0, planarity = 0;
    spreadOf(sides[s], spread, planarity);
    if (spread < lim.min_spread_m) {
      refusal = Refusal::TooClose;
      std::snprintf(message, kMessageChars,
                    "%s are too close together: they span %.0f mm, at least %.0f mm are needed; spread the "
                    "targets over the display (a smaller margin) and touch each one where it is shown",
                    names[s], spread * 1e3, lim.min_spread_m * 1e3);
      return fw::Status::InvalidArg;
    }
    if (planarity < lim.min_planarity) {
      refusal = Refusal::Collinear;
      std::snprintf(message, kMessageChars,
                    "%s lie nearly on one line (spread ratio %.3f, at least %.3f is needed); use at least two "
                    "rows and two columns of targets and touch each one where it is shown",
                    names[s], planarity, lim.min_planarity);
      return fw::Status::InvalidArg;
    }
  }

  // Camera points in the upright frame (y up): the fit is then a proper rotation.
  Points3 src = toMatrix(cam.first(n));
  src.row(1) *= -1.0;
  const Points3 dst = toMatrix(disp.first(n));
  const Eigen::Matrix4d rt = Eigen::umeyama(src, dst, false);
  const Eigen::Matrix3d r_up = rt.topLeftCorner<3, 3>();
  if (!r_up.allFinite() || std::fabs(r_up.determinant() - 1.0) > 1e-6) {
    refusal = Refusal::NotConverged;
    std::snprintf(message, kMessageChars,
                  "the fit found no unique rotation; touch the targets again, each where it is shown");
    return fw::Status::InvalidArg;
  }
  Eigen::Matrix3d r = r_up;
  r.col(1) *= -1.0;  // R = R_up * diag(1, -1, 1)
  Fit f{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) f.camera_to_display.r[i][j] = static_cast<float>(r(i, j));
  f.camera_to_display.t = {static_cast<float>(rt(0, 3)), static_cast<float>(rt(1, 3)), static_cast<float>(rt(2, 3))};
  double ss = 0;
  for (uint32_t i = 0; i < n; ++i) {
    const Eigen::Vector3d c(cam[i].x, cam[i].y, cam[i].z), d(disp[i].x, disp[i].y, disp[i].z);
    const double e = (r * c + rt.topRightCorner<3, 1>() - d).norm() * 1e3;
    f.residual_mm[i] = static_cast<float>(e);
    ss += e * e;
    if (e > f.worst_mm) f.worst_mm = static_cast<float>(e), f.worst_index = i;
  }
  f.rms_mm = static_cast<float>(std::sqrt(ss / n));
  f.pairs = n;
  out = f;
  return fw::Status::Ok;
}

PoseDelta poseDelta(const hal::Pose& a, const hal::Pose& b) {
  PoseDelta d;
  d.translation_mm = 1e3f * (a.t - b.t);
  d.distance_mm = hal::norm(d.translation_mm);
  // |Ra - Rb|_F = 2 sqrt(2) sin(angle / 2) for the angle of Ra Rb^T: well conditioned at small angles, where
  // acos((trace - 1) / 2) loses everything below about 0.03 degrees in float.
  double ss = 0;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) ss += (double(a.r[i][k]) - b.r[i][k]) * (double(a.r[i][k]) - b.r[i][k]);
  d.angle_deg = static_cast<float>(2.0 * std::asin(std::min(1.0, std::sqrt(ss) / (2.0 * std::sqrt(2.0)))) * kRadToDeg);
  return d;
}

// ---- Procedure ------------------------------------------------------------------------------------------

Procedure::Procedure(const ProcedureParams& p, std::span<const Vec3> targets, const hal::Pose& prior)
    : p_(p),
      prior_(prior),
      still_(p.still_radius_m, static_cast<int64_t>(double(p.hold_s) * 1e9), p.min_samples, p.max_strays) {
  n_ = static_cast<uint32_t>(std::min<size_t>(targets.size(), kMaxTargets));
  for (uint32_t i = 0; i < n_; ++i) targets_[i] = targets[i];
}

fw::Status Procedure::checkLayout() {
  if (n_ < std::max<uint32_t>(p_.limits.min_pairs, 3)) {
    refuse(Refusal::TooFewTargets);
    std::snprintf(message_, kMessageChars,
                  "too few targets: the layout has %u, at least %u are needed; use more columns or rows, or a "
                  "depth guide for a second depth",
                  n_, std::max<uint32_t>(p_.limits.min_pairs, 3));
    return fw::Status::InvalidArg;
  }
  float spread = 0, planarity = 0;
  spreadOf({targets_, n_}, spread, planarity);
  if (spread < p_.limits.min_spread_m) {
    refuse(Refusal::TooClose);
    std::snprintf(message_, kMessageChars,
                  "the targets are too close together: they span %.0f mm, at least %.0f mm are needed; spread "
                  "them over the display (check the display size and the margin)",
                  spread * 1e3, p_.limits.min_spread_m * 1e3);
    return fw::Status::InvalidArg;
  }
  if (planarity < p_.limits.min_planarity) {
    refuse(Refusal::Collinear);
    std::snprintf(message_, kMessageChars,
                  "the targets lie nearly on one line (spread ratio %.3f, at least %.3f is needed); use at least "
                  "two rows and two columns",
                  planarity, p_.limits.min_planarity);
    return fw::Status::InvalidArg;
  }
  return fw::Status::Ok;
}

uint32_t Procedure::takenCount() const {
  uint32_t k = 0;
  for (uint32_t i = 0; i < n_; ++i) k += taken_[i] ? 1 : 0;
  return k;
}

Procedure::Event Procedure::refuse(Refusal r) {
  state_ = State::Refused;
  refusal_ = r;
  return Event::Refused;
}

void Procedure::startTarget(uint32_t i, int64_t t_ns) {
  current_ = i;
  attempts_ = 0;
  target_started_ = true;
  target_t0_ = t_ns;
  ever_seen_ = false;
  moved_ = false;
  far_mm_ = 0;
  still_.reset();
}

Procedure::Event Procedure::feed(int64_t t_ns, bool hand, Vec3 tip) {
  if (state_ != State::Collecting) return state_ == State::Done ? Event::Done : Event::Refused;
  if (!target_started_) startTarget(current_, t_ns);

  if (t_ns - target_t0_ > static_cast<int64_t>(double(p_.target_timeout_s) * 1e9)) {
    if (ever_seen_ && far_mm_ > 0) {
      refuse(Refusal::HandMoved);
      std::snprintf(message_, kMessageChars,
                    "the fingertip was held %.0f mm from where the configured pose puts target %u: hold it at the "
                    "target shown; if it was there, the configured pose is far off (measure it again, or turn the "
                    "gate off)",
                    double(far_mm_), current_ + 1);
    } else if (!ever_seen_ || !moved_) {
      refuse(Refusal::HandLost);
      std::snprintf(message_, kMessageChars,
                    "hand lost at target %u: the camera did not see a hand held at it for %.0f s; reach in behind "
                    "the display so the camera sees the hand and the forearm, and hold the fingertip on the target",
                    current_ + 1, double(p_.target_timeout_s));
    } else {
      refuse(Refusal::HandMoved);
      std::snprintf(message_, kMessageChars,
                    "the hand kept moving at target %u: no still hold of %.1f s within %.0f mm in %.0f s; rest the "
                    "fingertip on the target (or against the depth guide) and hold it still",
                    current_ + 1, double(p_.hold_s), double(p_.still_radius_m) * 1e3, double(p_.target_timeout_s));
    }
    return Event::Refused;
  }

  if (!hand) {
    if (still_.holding() && t_ns - last_seen_ > static_cast<int64_t>(double(p_.lost_s) * 1e9)) {
      still_.reset();
      if (++attempts_ >= p_.max_attempts) {
        refuse(Refusal::HandLost);
        std::snprintf(message_, kMessageChars,
                      "hand lost during target %u, %u times: keep the whole hand and the forearm in the camera's "
                      "view while holding the fingertip on the target (not too close to the camera, nothing else "
                      "in the space behind the display)",
                      current_ + 1, attempts_);
        return Event::Refused;
      }
      return Event::Lost;
    }
    return Event::None;
  }
  ever_seen_ = true;
  last_seen_ = t_ns;
  const StillnessDetector::Event e = still_.add(t_ns, tip);
  if (e == StillnessDetector::Event::Started) return Event::HoldStarted;
  if (e == StillnessDetector::Event::Moved) {
    moved_ = true;
    return Event::Moved;
  }
  if (e != StillnessDetector::Event::Still) return Event::None;

  const Vec3 held = still_.mean();
  still_.reset();
  const float off = hal::norm(prior_.apply(held) - targets_[current_]);
  if (p_.prior_gate_m > 0 && off > p_.prior_gate_m) {
    far_mm_ = off * 1e3f;
    return Event::FarFromTarget;
  }
  measured_[current_] = held;
  taken_[current_] = true;
  last_taken_ = current_;
  // The next target not yet taken, in order.
  for (uint32_t k = 1; k <= n_; ++k) {
    const uint32_t j = (current_ + k) % n_;
    if (!taken_[j]) {
      startTarget(j, t_ns);
      return Event::Taken;
    }
  }
  const Event s = solve();  // Done, Retake or Refused
  if (s == Event::Retake) target_t0_ = t_ns;
  return s;
}

Procedure::Event Procedure::solve() {
  Fit f{};
  Refusal r = Refusal::None;
  if (fitRigid({measured_, n_}, {targets_, n_}, p_.limits, f, r, message_) != fw::Status::Ok) return refuse(r);
  fit_ = f;
  // Outlier: the worst residual far above the median of the others.
  float others[kMaxTargets];
  uint32_t k = 0;
  for (uint32_t i = 0; i < n_; ++i)
    if (i != f.worst_index) others[k++] = f.residual_mm[i];
  const float med = medianOf(others, k);
  const bool outlier = f.worst_mm > p_.outlier_min_mm && f.worst_mm > p_.outlier_factor * med;
  if (outlier || f.rms_mm > p_.max_rms_mm) {
    if (retakes_ >= p_.max_retakes) {
      refuse(Refusal::ResidualTooLarge);
      std::snprintf(message_, kMessageChars,
                    "the residual stays too large after %u retakes: RMS %.1f mm (limit %.1f), worst %.1f mm at "
                    "target %u; check that the camera is rigidly mounted and the display size and depth guide in "
                    "the configuration are right, then calibrate again",
                    retakes_, double(f.rms_mm), double(p_.max_rms_mm), double(f.worst_mm), f.worst_index + 1);
      return Event::Refused;
    }
    ++retakes_;
    taken_[f.worst_index] = false;
    startTarget(f.worst_index, target_t0_);
    state_ = State::Collecting;
    return Event::Retake;
  }
  state_ = State::Done;
  return Event::Done;
}

}  // namespace fw::calib
