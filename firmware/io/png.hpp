// PNG reader and writer over libspng (Debian libspng-dev), as DESIGN.md prefers to hand-written code.
//
// Reading accepts greyscale PNGs only (bit depth 1, 2, 4, 8 or 16; tRNS ignored) into an Image16 with
// maxval 255 or 65535 (sub-byte depths are scaled to 0..255 by libspng) and refuses colour, palette and
// grey+alpha images with Unsupported: a depth image stored as colour is nearly always a colour-mapped
// visualisation whose values are not depths, so converting it silently would give wrong distances.
// Writing: 8-bit grey, 16-bit grey and 8-bit RGB (renderer snapshots). libspng limits: kMaxImageSide
// per side, chunk sizes capped, CRC errors are errors.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "firmware/base/status.hpp"
#include "firmware/io/image.hpp"
#include "firmware/io/file_bytes.hpp"

namespace fw::io {

//! Decodes a greyscale PNG held in memory. `name` is used in error messages.
Status decodePng(const uint8_t* data, std::size_t size, const char* name, Image16* image, fw::ErrorText* err);

//! Reads the greyscale PNG file at `path`.
Status readPng(const char* path, Image16* image, fw::ErrorText* err);

//! Encodes an 8-bit grey, 16-bit grey (whatever its maxval) or 8-bit RGB PNG. InvalidArg for sides of 0 or
//! above kMaxImageSide or a pixel vector of the wrong size.
Status encodePng(const Image8& image, std::vector<uint8_t>* out, fw::ErrorText* err);
Status encodePng(const Image16& image, std::vector<uint8_t>* out, fw::ErrorText* err);
Status encodePng(const ImageRgb8& image, std::vector<uint8_t>* out, fw::ErrorText* err);

//! encodePng, then writes the file at `path`.
Status writePng(const char* path, const Image8& image, fw::ErrorText* err);
Status writePng(const char* path, const Image16& image, fw::ErrorText* err);
Status writePng(const char* path, const ImageRgb8& image, fw::ErrorText* err);

}  // namespace fw::io
