// Netpbm PGM reader and writer: P5 (binary) and P2 (plain/ascii) greyscale, maxval 1..65535.
//
// Hand-written because the format is a few lines (netpbm's libnetpbm is not worth a dependency); follows
// the Netpbm specification: header tokens separated by whitespace, '#' comments to the end of the line
// anywhere in the header, exactly one whitespace byte after maxval in P5, samples of 1 byte when
// maxval < 256 and 2 bytes BIG-endian otherwise. Only the first image of a multi-image file is read.
// Tested with the shared sr305 depth frames (16-bit) and the face images (8-bit).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "firmware/base/status.hpp"
#include "firmware/io/image.hpp"
#include "firmware/io/file_bytes.hpp"

namespace fw::io {

enum class PgmEncoding : uint8_t { Binary /*!< P5 */, Ascii /*!< P2 */ };

//! Parses a PGM held in memory into `image` (maxval as in the file). `name` is used in error messages.
//! BadData for a wrong magic, truncated data, maxval 0 or > 65535, a sample above maxval (P2),
//! sides of 0 or above kMaxImageSide.
Status decodePgm(const uint8_t* data, std::size_t size, const char* name, Image16* image, fw::ErrorText* err);

//! Reads the PGM file at `path`.
Status readPgm(const char* path, Image16* image, fw::ErrorText* err);

//! Reads an 8-bit PGM (maxval <= 255; Unsupported for 16-bit files).
Status readPgm(const char* path, Image8* image, fw::ErrorText* err);

//! Serializes `image` with its maxval (0 means 65535). InvalidArg for bad sizes or a pixel > maxval.
Status encodePgm(const Image16& image, PgmEncoding encoding, std::vector<uint8_t>* out, fw::ErrorText* err);
Status encodePgm(const Image8& image, PgmEncoding encoding, std::vector<uint8_t>* out, fw::ErrorText* err);

//! encodePgm, then writes the file at `path`.
Status writePgm(const char* path, const Image16& image, fw::ErrorText* err, PgmEncoding encoding = PgmEncoding::Binary);
Status writePgm(const char* path, const Image8& image, fw::ErrorText* err, PgmEncoding encoding = PgmEncoding::Binary);

}  // namespace fw::io
