// Kinect v2 depth decoding in fixed memory: from one raw frame (ten 11-bit images) to the HAL frame's
// x, y, z, distance and amplitude planes.
//
// Per pixel and per modulation frequency (80, 16, 120 MHz) the three phase-stepped samples give the
// phase and the amplitude of the returned light (the P0 table of that frequency is the pixel's phase
// offset). The three wrapped phases are unwrapped together (the frequencies' ratio 5 : 1 : 7.5 leaves
// one consistent combination in the sensor's range), the combination is checked against an amplitude-
// dependent confidence, and the phase is turned into metres along the optical axis with the camera's
// own intrinsics and distortion. Weak, saturated, unconfident and out-of-range pixels are invalid
// (z = 0, as the HAL defines).
//
// Every table and buffer is reserved by start(); decode() allocates nothing and does a fixed amount of
// work per pixel. The decoder can run on the full 512 x 424 grid or on every second row and column
// (256 x 212), when the board's point budget does not need full resolution.
//
// How it is fast: one output row at a time, the nine sample rows are unpacked in the sensor's order into
// rows of floats (a table of the 2048 codes' values), then one loop without branches over the row's
// pixels that the compiler vectorises (the per-pixel tables are separate arrays; the phase's arctangent is
// a polynomial, atan2Turns(); the floors are exact integer conversions). The one costly function left,
// the confidence curve's power, is evaluated only for the pixels whose distance from the frequency line
// lies between the curve's two clamps, after the row's loop. Every result is fixed by the source: the
// same operations in the same order on every pixel, vectorised or not (no contraction, no reassociation).
#pragma once

#include <cstddef>
#include <cstdint>

#include "drivers/kinect2/kinect2_format.hpp"
#include "firmware/base/reserved_array.hpp"
#include "firmware/base/status.hpp"
#include "hal/tof_frame.hpp"

namespace kinect2 {

//! The decoding constants of the sensor (defaults: the values the sensor's open decoders use).
struct DecoderParams {
  float ab_multiplier = 0.6666667f;                                //!< amplitude scale
  float ab_multiplier_per_freq[3] = {1.322581f, 1.0f, 1.612903f};  //!< per-frequency amplitude gain
  float individual_ab_threshold = 3.0f;  //!< weakest frequency's amplitude below this: invalid
  float ab_threshold = 10.0f;            //!< sum of the three amplitudes below this: invalid
  float ab_confidence_slope = -0.5330578f;
  float ab_confidence_offset = 0.7694894f;
  float min_dealias_confidence = 0.3490659f;  //!< radians (20 degrees)
  float max_dealias_confidence = 0.6108653f;  //!< radians (35 degrees)
  float phase_offset = 0.0f;
  float amplitude_output_scale = 16.0f;  //!< amplitude plane = mean amplitude x this (clamped to 65535)
  float min_depth_mm = 500.0f;
  float max_depth_mm = 4500.0f;
};

struct DecoderOptions {
  bool decimate = false;  //!< decode every second row and column (256 x 212)
  DecoderParams params{};
};

//! The arctangent of y / x in turns (radians / 2 pi, in [-0.5, 0.5]): an odd polynomial of degree 15 on
//! the octant (absolute error at most 5e-8 turns, 3e-7 radians, against the exact value) folded to the
//! quadrant by the signs. 0 for x = y = 0. The decoder's row loop computes it four lanes at a time with
//! the same operations in the same order.
//! atan(t) / (2 pi t) for t in [0, 1], as a polynomial in t^2 (Chebyshev interpolation, 8 terms).
inline constexpr float kAtanC[8] = {0.159154922f,  -0.0530492291f,  0.0317784064f,  -0.0222869292f,
                                    0.0157067869f, -0.00936304592f, 0.00378478714f, -0.000725713442f};
inline float atan2Turns(float y, float x) {
  const float ax = x < 0.0f ? -x : x;
  const float ay = y < 0.0f ? -y : y;
  const float hi = ax < ay ? ay : ax;
  const float lo = ax < ay ? ax : ay;
  const float t = lo / (hi > 0.0f ? hi : 1.0f);  // 0 when both are 0
  const float u = t * t;
  float p = kAtanC[7];
  for (int c = 6; c >= 0; --c) p = p * u + kAtanC[c];
  float r = p * t;  // in [0, 1/8]
  r = ax < ay ? 0.25f - r : r;
  r = x < 0.0f ? 0.5f - r : r;
  return y < 0.0f ? -r : r;
}

//! Counters of the last decoded frame.
struct DecodeStats {
  uint32_t valid = 0;
  uint32_t weak = 0;  //!< below the amplitude thresholds (and the border columns)
  uint32_t saturated = 0;
  uint32_t unconfident = 0;  //!< phase combination failed the confidence test
  uint32_t out_of_range = 0;
};

class DepthDecoder {
 public:
  //! Unambiguous distance unit of the combined phase (millimetres).
  static constexpr float kPhaseUnitMm = 6250.0f / 3.0f;
  //! The illuminator's offset term of the depth correction (millimetres).
  static constexpr float kIlluminatorTermMm = 90.0f;

  //! Start-up: builds the per-pixel tables from the camera's parameters and its P0 tables answer
  //! (kP0TablesBytes) and reserves `frame` for the output grid. InvalidArg for bad parameters or a short
  //! answer, NoSpace when memory ran out. The only call that allocates.
  [[nodiscard]] fw::Status start(const DepthParams& cam, const uint8_t* p0_answer, std::size_t p0_len,
                                 const DecoderOptions& opt, hal::TofFrame& frame);
  //! Decodes one raw frame into `out` (reserved by start()): the nine phase images (`len` at least
  //! 9 x kImageBytes; a whole kFrameBytes frame's tenth image is not used). InvalidArg for a shorter
  //! buffer, NotReady before start(). No allocation.
  [[nodiscard]] fw::Status decode(const uint8_t* raw, std::size_t len, hal::TofFrame& out);

  bool started() const { return started_; }
  uint16_t width() const { return out_w_; }
  uint16_t height() const { return out_h_; }
  const DecodeStats& lastStats() const { return stats_; }
  //! Intrinsics of the output grid in the HAL's convention (u, v integer pixel indices).
  hal::TofIntrinsics intrinsics() const { return intr_; }
  //! Bytes reserved for the tables.
  std::size_t reservedBytes() const;

  //! Undistorts normalised image coordinates (inverse of the Brown model, Newton's method, bounded
  //! iterations). False when it did not converge.
  static bool undistort(const DepthParams& cam, double xd, double yd, double& xu, double& yu);

 private:
  //! One output row: unpacks the nine sample rows of raw row `raw_row` into samples_.
  void unpackRow(const uint8_t* raw, uint32_t raw_row);
  //! One output row from samples_ into the frame's planes at `base`; the row's stats added to stats_.
  void decodeRow(uint32_t base, hal::TofFrame& out);

  // Per-pixel tables of the output grid, one array each (so the row loop vectorises).
  fw::ReservedArray<float> p0_turns_[3];  //!< phase offset of each frequency (turns, to be added)
  fw::ReservedArray<float> zscale_;       //!< kPhaseUnitMm / |(xu, yu, 1)|
  fw::ReservedArray<float> xu_, yu_;      //!< undistorted normalised coordinates
  fw::ReservedArray<float> radial_;       //!< |(xu, yu, 1)|
  // Row buffers.
  fw::ReservedArray<float> samples_;    //!< 9 x out_w_ sample values of the row being decoded
  fw::ReservedArray<int32_t> state_;    //!< each pixel's outcome (Outcome, kPending while undecided)
  fw::ReservedArray<float> off_line2_;  //!< squared distance from the frequency line
  fw::ReservedArray<float> amp_conf_;   //!< the amplitude the confidence curve takes
  // Where the samples of a raw row go: each slot's output column, and the runs of 8-slot groups needed.
  uint16_t slot_col_[kWidth] = {};
  uint16_t group_first_[2] = {}, group_count_[2] = {};
  float code_value_[2048] = {};  //!< expandCode() of each 11-bit code

  DecoderParams p_{};
  uint32_t step_ = 1;
  uint16_t out_w_ = 0, out_h_ = 0;
  hal::TofIntrinsics intr_{};
  DecodeStats stats_{};
  bool started_ = false;
  float cos_step_[3] = {}, sin_step_[3] = {};
  float conf_scale_ = 0;  //!< exp(offset x log2(10)) of the confidence curve
};

}  // namespace kinect2
