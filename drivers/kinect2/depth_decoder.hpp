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
  struct PixelTable {
    float p0[3];     //!< phase offset of each frequency (radians, already negated)
    float zscale;    //!< kPhaseUnitMm / |(xu, yu, 1)|
    float xu, yu;    //!< undistorted normalised coordinates
    float radial;    //!< |(xu, yu, 1)|
    uint32_t raw_x;  //!< raw image column
    uint32_t raw_y;  //!< raw image row
  };
  fw::ReservedArray<PixelTable> table_;
  DecoderParams p_{};
  uint16_t out_w_ = 0, out_h_ = 0;
  hal::TofIntrinsics intr_{};
  DecodeStats stats_{};
  bool started_ = false;
  float cos_step_[3] = {}, sin_step_[3] = {};
  float conf_scale_ = 0;  //!< exp(offset x log2(10)) of the confidence curve
};

}  // namespace kinect2
