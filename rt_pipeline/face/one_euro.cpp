#include "rt_pipeline/face/one_euro.hpp"

#include <cmath>
#include <numbers>

namespace rt::face {

float oneEuroAlpha(float fc_hz, float dt_s) {
  const float tau = 1.0f / (2.0f * std::numbers::pi_v<float> * fc_hz);
  return 1.0f / (1.0f + tau / dt_s);
}

float OneEuroFilter::filter(float x, int64_t t_ns) {
  if (!init_) {
    init_ = true;
    x_ = x;
    dx_ = 0;
    t_ns_ = t_ns;
    return x_;
  }
  if (t_ns <= t_ns_ || !std::isfinite(x)) {
    ++refused_;
    return x_;
  }
  const float dt = static_cast<float>(t_ns - t_ns_) * 1e-9f;
  t_ns_ = t_ns;
  const float raw_dx = (x - x_) / dt;
  const float ad = oneEuroAlpha(p_.d_cutoff_hz, dt);
  dx_ += ad * (raw_dx - dx_);
  const float fc = p_.min_cutoff_hz + p_.beta * std::fabs(dx_);
  const float a = oneEuroAlpha(fc, dt);
  x_ += a * (x - x_);
  return x_;
}

}  // namespace rt::face
