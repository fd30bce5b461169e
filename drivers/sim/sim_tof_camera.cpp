#include "drivers/sim/sim_tof_camera.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "drivers/sim/sim_rng.hpp"

namespace drv::sim {
namespace {

using hal::Vec3;

// Sub-ray offsets within a pixel (a 2x2 grid at the quarter points).
constexpr float kSubU[4] = {-0.25f, 0.25f, -0.25f, 0.25f};
constexpr float kSubV[4] = {-0.25f, -0.25f, 0.25f, 0.25f};

// Grey value: ambient light reflected by the surface plus half the active signal.
constexpr float kAmbientGrey = 600.0f;

// Outlier specks: random depth in this range, amplitude in this range (straddles the recommended threshold).
constexpr float kSpeckMinDistM = 0.15f, kSpeckSpanM = 0.85f;
constexpr float kSpeckMinAmp = 80.0f, kSpeckSpanAmp = 520.0f;
constexpr float kMinDistM = 0.02f;

inline Vec3 pixelRay(float u, float v) { return hal::normalized({(u - kCx) / kFx, (v - kCy) / kFy, 1.0f}); }

// Clamp that also maps NaN to `lo` (a bad config value must not poison every frame).
inline float clampKnob(float x, float lo, float hi) {
  if (!(x >= lo)) return lo;
  if (!(x <= hi)) return hi;
  return x;
}

inline uint16_t toU16(float x, uint16_t hi) {
  if (!(x > 0.0f)) return 0;
  if (x >= static_cast<float>(hi)) return hi;
  return static_cast<uint16_t>(x + 0.5f);
}

}  // namespace

SimTofCamera::SimTofCamera(const SimConfig& config, hal::Clock& clock) : config_(config), clock_(clock) {
  config_.amplitude_scale = clampKnob(config_.amplitude_scale, 1.0f, 1.0e5f);
  config_.depth_noise_c = clampKnob(config_.depth_noise_c, 0.0f, 1.0e3f);
  config_.depth_noise_max_m = clampKnob(config_.depth_noise_max_m, 0.0f, 1.0f);
  config_.amplitude_noise_floor = clampKnob(config_.amplitude_noise_floor, 0.0f, 1.0e3f);
  config_.speck_probability = clampKnob(config_.speck_probability, 0.0f, 0.1f);

  // The background never moves: cast it once, noise-free.
  for (uint32_t v = 0; v < cfg::kTofHeight; ++v) {
    for (uint32_t u = 0; u < cfg::kTofWidth; ++u) {
      const uint32_t p = v * cfg::kTofWidth + u;
      for (uint32_t s = 0; s < kSubRays; ++s) {
        const BackgroundHit h =
            castBackground(pixelRay(static_cast<float>(u) + kSubU[s], static_cast<float>(v) + kSubV[s]));
        bg_dist_[p * kSubRays + s] = h.dist;
        bg_id_[p * kSubRays + s] = h.id;
        bg_amp_[p * kSubRays + s] =
            h.id == kSurfNone ? 0.0f
                              : config_.amplitude_scale * kReflectivity[h.id] * h.cos_incidence / (h.dist * h.dist);
      }
      const BackgroundHit c = castBackground(pixelRay(static_cast<float>(u), static_cast<float>(v)));
      bg_centre_dist_[p] = c.dist;
      bg_centre_id_[p] = c.id;
    }
  }
}

fw::Status SimTofCamera::open() {
  open_ = true;
  return fw::Status::Ok;
}

void SimTofCamera::close() {
  streaming_ = false;
  open_ = false;
}

fw::Status SimTofCamera::startStream() {
  if (!open_) FW_TRY(open());
  streaming_ = true;
  t0_ns_ = clock_.nowNs();
  next_index_ = 0;
  return fw::Status::Ok;
}

void SimTofCamera::stopStream() { streaming_ = false; }

hal::TofDeviceInfo SimTofCamera::info() const {
  hal::TofDeviceInfo di;
  std::memcpy(di.serial, "SIM-0001", sizeof("SIM-0001"));
  std::memcpy(di.firmware, "sim-1", sizeof("sim-1"));
  di.width = cfg::kTofWidth;
  di.height = cfg::kTofHeight;
  di.intrinsics = kioskIntrinsics();
  return di;
}

fw::Status SimTofCamera::poll(hal::TofFrame& out) {
  if (!streaming_) return fw::Status::NotReady;
  const int64_t now = clock_.nowNs();
  if (now < t0_ns_) return fw::Status::NotReady;
  const int64_t due = (now - t0_ns_) / cfg::kFramePeriodNs;  // the frame whose period we are in
  if (due < next_index_) return fw::Status::NotReady;
  if (out.capacity() < cfg::kTofPixels) return fw::Status::NoSpace;
  render(static_cast<uint32_t>(due), out, &last_truth_, nullptr);
  out.t_capture_ns += t0_ns_;
  next_index_ = due + 1;
  return fw::Status::Ok;
}

void SimTofCamera::render(uint32_t frame_index, hal::TofFrame& out, HandTruth* truth, PixelLabels* labels) const {
  HandPose pose = scriptedHandPose(frame_index);
  if (script_ != nullptr && !script_->pose(frame_index, pose)) pose = scriptedHandPose(0);  // 0: out of view
  HandModel model;
  model.build(pose);
  const PixelRect hb = model.bounds();

  const SimConfig& c = config_;
  const float skin_k[kSurfCount] = {0,
                                    0,
                                    0,
                                    c.amplitude_scale * kReflectivity[kSurfPalm],
                                    c.amplitude_scale * kReflectivity[kSurfThumb],
                                    c.amplitude_scale * kReflectivity[kSurfIndex],
                                    c.amplitude_scale * kReflectivity[kSurfMiddle],
                                    c.amplitude_scale * kReflectivity[kSurfRing],
                                    c.amplitude_scale * kReflectivity[kSurfLittle],
                                    c.amplitude_scale * kReflectivity[kSurfWrist],
                                    c.amplitude_scale * kReflectivity[kSurfForearm]};
  const float floor2 = c.amplitude_noise_floor * c.amplitude_noise_floor;
  const uint64_t speck_cut = static_cast<uint64_t>(static_cast<double>(c.speck_probability) * 16777216.0);
  SplitMix64 rng(frameSeed(c.seed, frame_index));

  FW_ASSERT(out.capacity() >= cfg::kTofPixels);  // the caller reserved `out` from info()
  out.width = cfg::kTofWidth;
  out.height = cfg::kTofHeight;
  out.has_amplitude = true;
  out.seq = frame_index;
  out.t_capture_ns = static_cast<int64_t>(frame_index) * cfg::kFramePeriodNs;
  out.intrinsics = kioskIntrinsics();

  double sum_x = 0, sum_y = 0, sum_z = 0;  // double: 40k points summed, then compared to millimetres
  uint32_t hand_pixels = 0;

  for (int v = 0; v < cfg::kTofHeight; ++v) {
    const bool row_in_hand = v >= hb.v0 && v <= hb.v1;
    for (int u = 0; u < cfg::kTofWidth; ++u) {
      const uint32_t p = static_cast<uint32_t>(v) * cfg::kTofWidth + static_cast<uint32_t>(u);
      const bool in_hand = row_in_hand && u >= hb.u0 && u <= hb.u1;

      // Geometry: the four sub-rays, nearest surface each, amplitude-weighted distance mix.
      float a_sum = 0, ad_sum = 0, refl_sum = 0;
      uint8_t first_id = kSurfNone;
      bool mixed = false;
      for (uint32_t s = 0; s < kSubRays; ++s) {
        const uint32_t q = p * kSubRays + s;
        float dist = bg_dist_[q];
        float amp = bg_amp_[q];
        uint8_t id = bg_id_[q];
        if (in_hand) {
          HandHit hh;
          const Vec3 dir = pixelRay(static_cast<float>(u) + kSubU[s], static_cast<float>(v) + kSubV[s]);
          if (model.intersect(dir, u, v, hh) && (id == kSurfNone || hh.t < dist)) {
            dist = hh.t;
            amp = skin_k[hh.id] * hh.cos_incidence / (dist * dist);
            id = hh.id;
          }
        }
        a_sum += amp;
        ad_sum += amp * dist;
        refl_sum += kReflectivity[id];
        if (s == 0) first_id = id;
        mixed = mixed || id != first_id;
      }

      // The central ray: where the pixel's x/y/z lie, and the truth.
      const Vec3 dir0 = pixelRay(static_cast<float>(u), static_cast<float>(v));
      uint8_t centre_id = bg_centre_id_[p];
      if (in_hand) {
        HandHit hh;
        if (model.intersect(dir0, u, v, hh) && (centre_id == kSurfNone || hh.t < bg_centre_dist_[p])) {
          centre_id = hh.id;
          const Vec3 pt = hh.t * dir0;
          sum_x += pt.x;
          sum_y += pt.y;
          sum_z += pt.z;
          ++hand_pixels;
        }
      }

      // Sensor: noise, specks, quantisation.
      float amp = a_sum * 0.25f;
      float dist = a_sum > 0 ? ad_sum / a_sum : 0.0f;
      float grey = kAmbientGrey * refl_sum * 0.25f + 0.5f * amp;
      bool speck = false;
      if (c.noise) {
        // Always three draws per pixel, so a pixel's noise does not depend on what its neighbours saw.
        const float ga = rng.gauss();
        const float gd = rng.gauss();
        const uint64_t r = rng.next();
        if (amp > 0) {
          amp = std::max(amp + ga * std::sqrt(amp + floor2), 1.0f);  // a return never reads exactly 0
          dist += gd * std::min(c.depth_noise_c / amp, c.depth_noise_max_m);
        }
        grey += (static_cast<float>(r & 0xffffu) * (1.0f / 65536.0f) - 0.5f) * 8.0f;
        if ((r >> 40) < speck_cut) {
          speck = true;
          dist = kSpeckMinDistM + kSpeckSpanM * rng.uniform();
          amp = kSpeckMinAmp + kSpeckSpanAmp * rng.uniform();
        }
      }

      const uint16_t a16 = toU16(amp, kMaxAmplitude);
      out.grey[p] = toU16(grey, 65535);
      out.amplitude[p] = a16;
      if (a16 == 0) {  // no return: invalid
        out.distance_m[p] = 0;
        out.x[p] = 0;
        out.y[p] = 0;
        out.z[p] = 0;
      } else {
        dist = std::clamp(dist, kMinDistM, kMaxRangeM);
        out.distance_m[p] = dist;
        out.x[p] = dist * dir0.x;
        out.y[p] = dist * dir0.y;
        out.z[p] = dist * dir0.z;
      }
      if (labels != nullptr) {
        labels->label[p] =
            static_cast<uint8_t>(centre_id | (mixed ? PixelLabels::kMixed : 0) | (speck ? PixelLabels::kSpeck : 0));
      }
    }
  }

  if (truth != nullptr) {
    HandTruth& t = *truth;
    t = HandTruth{};
    t.frame_index = frame_index;
    t.visible_pixels = hand_pixels;
    t.present = hand_pixels >= kPresentMinPixels;
    if (hand_pixels > 0) {
      const double inv = 1.0 / hand_pixels;
      t.visible_centroid = {static_cast<float>(sum_x * inv), static_cast<float>(sum_y * inv),
                            static_cast<float>(sum_z * inv)};
    }
    t.forearm_axis = model.forearmAxis();
    t.palm_centre = model.palmCentre();
    t.palm_normal = model.palmNormal();
    t.wrist = model.wrist();
    t.elbow = model.elbow();
    t.wrist_roll_rad = pose.roll_rad;
    t.yaw_rad = pose.yaw_rad;
  }
}

}  // namespace drv::sim
