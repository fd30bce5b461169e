// The One Euro filter (Casiez, Roussel, Vogel: "1 Euro Filter: A Simple Speed-based Low-pass Filter for
// Noisy Input in Interactive Systems", CHI 2012), one scalar channel.
//
// A first-order low-pass whose cutoff rises with the signal's speed: cutoff = min_cutoff + beta * |dx/dt|,
// the speed itself low-passed at d_cutoff. A still head is smoothed hard (little jitter), a moving one
// lightly (little lag). Each step: alpha(fc, dt) = 1 / (1 + tau / dt), tau = 1 / (2 pi fc). Time comes
// from the samples' timestamps, so an irregular frame rate is handled; a sample whose timestamp does not
// advance is refused (the state is kept) and counted.
#pragma once

#include <cstdint>

namespace rt::face {

struct OneEuroParams {
  float min_cutoff_hz = 1.0f;  //!< cutoff at rest
  float beta = 0.0f;           //!< cutoff increase per unit/s of speed
  float d_cutoff_hz = 1.0f;    //!< cutoff of the speed estimate
};

class OneEuroFilter {
 public:
  explicit OneEuroFilter(const OneEuroParams& p = {}) : p_(p) {}
  void configure(const OneEuroParams& p) { p_ = p; }
  void reset() { init_ = false; }
  //! Filters sample `x` taken at `t_ns`; the first sample after reset() passes through unchanged.
  float filter(float x, int64_t t_ns);
  bool initialised() const { return init_; }
  float value() const { return x_; }
  //! The low-passed speed (units per second).
  float speed() const { return dx_; }
  uint32_t refused() const { return refused_; }

 private:
  OneEuroParams p_;
  bool init_ = false;
  float x_ = 0, dx_ = 0;
  int64_t t_ns_ = 0;
  uint32_t refused_ = 0;
};

//! alpha for a first-order low-pass with cutoff `fc_hz` at sample interval `dt_s`.
float oneEuroAlpha(float fc_hz, float dt_s);

}  // namespace rt::face
