// A forward model of the Kinect v2 depth sensor for the tests and the emulated device: from a scene's
// depth (millimetres along the optical axis) and reflectivity per output pixel to the raw frame of ten
// 11-bit images the sensor sends (per pixel and frequency: amplitude and phase from the depth, the P0
// offset, three phase steps, ambient light, Gaussian noise, the sensor's companding), and the P0 tables
// answer that goes with it.
#pragma once

#include <cstdint>
#include <vector>

#include "drivers/kinect2/kinect2_format.hpp"

namespace kinect2_test {

//! Undistorted normalised coordinates of output pixel (col, row), by fixed-point iteration on the
//! distortion model (independent of the decoder's Newton solver).
void undistortPixel(const kinect2::DepthParams& cam, int col, int row, double& xu, double& yu);

//! Undistorted rays of every output pixel (row-major), computed once per camera.
struct Rays {
  std::vector<double> xu, yu;
};
Rays makeRays(const kinect2::DepthParams& cam);

//! Real-looking factory parameters of a Kinect v2 depth camera.
kinect2::DepthParams typicalParams();

//! A P0 tables answer (kinect2::kP0TablesBytes) with smooth, pixel-varying offsets, deterministic in `seed`.
std::vector<uint8_t> makeP0Answer(uint32_t seed);

struct Scene {
  std::vector<float> depth_mm;      //!< per output pixel (512 x 424, row 0 at the top); <= 0: nothing
  std::vector<float> reflectivity;  //!< 0..1
  std::vector<uint8_t> saturate;    //!< non-zero: the pixel's samples saturate
};
//! A scene of a tilted plane from 0.55 to 1.9 m, a sphere in front of it, a far wall at 3 m on the left
//! quarter, a black (non-reflective) patch and a saturated patch.
Scene makeTestScene(const Rays& rays);

struct SensorModel {
  float noise_counts = 2.0f;  //!< Gaussian sample noise (standard deviation, counts)
  float ambient = 150.0f;     //!< ambient light added to every sample (counts)
  float gain = 4000.0f;       //!< amplitude of a white target at 1 m (counts)
  uint32_t seed = 1;
};
//! Raw frame (kinect2::kFrameBytes) of `scene` as the sensor with `p0_answer` would send it.
std::vector<uint8_t> renderRaw(const Scene& scene, const Rays& rays, const std::vector<uint8_t>& p0_answer,
                               const SensorModel& model);

}  // namespace kinect2_test
