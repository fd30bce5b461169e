// Depth image loading for the maintainer tools: a 16-bit PGM or PNG, told apart by its magic bytes
// ("P5"/"P2" or the PNG signature), not by the file name. Values are depths as stored (the shared sr305
// frames are whole millimetres, 0 = invalid).
#pragma once

#include <cstddef>
#include <cstdint>

#include "firmware/base/status.hpp"
#include "firmware/io/image.hpp"
#include "firmware/io/file_bytes.hpp"
#include "hal/tof_frame.hpp"

namespace fw::io {

enum class ImageFormat : uint8_t { Unknown, Pgm, Png };

//! Format by magic bytes: "P5" or "P2" -> Pgm, "\x89PNG\r\n\x1a\n" -> Png, else Unknown.
ImageFormat sniffImageFormat(const uint8_t* data, std::size_t size);

//! Decodes a PGM or PNG held in memory into a 16-bit image (8-bit files keep maxval <= 255).
//! Unsupported for any other format, with the magic and the file name's extension in the message.
Status decodeDepthImage(const uint8_t* data, std::size_t size, const char* name, Image16* image, fw::ErrorText* err);

//! Reads a depth image file (PGM or PNG).
Status readDepthImage(const char* path, Image16* image, fw::ErrorText* err);

//! A depth image back-projected to camera coordinates, one x/y/z plane each (metres, row-major).
struct DepthPlanes {
  uint32_t width = 0, height = 0;
  std::vector<float> x, y, z;
  //! The planes as the pipeline's frame view (no amplitude; the caller may add one).
  hal::TofFrameView view() const;
};

//! Pinhole back-projection: z = value * unit_mm / 1000, x = (u - cx) z / fx, y = (v - cy) z / fy; a
//! value of 0 stays z = 0 (invalid). InvalidArg for non-positive fx, fy or unit, or an image wider or
//! taller than a frame view holds (65535).
Status backProjectDepth(const Image16& depth, const hal::TofIntrinsics& k, float unit_mm, DepthPlanes* out,
                        fw::ErrorText* err);

}  // namespace fw::io
