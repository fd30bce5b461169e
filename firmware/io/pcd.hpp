// PCD (Point Cloud Library's point cloud format) reader and writer, for the maintainer tool
// `backreach detect` and for exporting clouds to PCL's viewer or CloudCompare.
//
// Hand-written rather than linking PCL: PCL is not a dependency of this product (it is large, throws,
// and pulls in Boost and VTK), and the format is small. LZF for binary_compressed is ours too (lzf.hpp).
// Behaviour follows PCL's io/src/pcd_io.cpp:
//   * header keywords VERSION, FIELDS (or the old COLUMNS), SIZE, TYPE, COUNT, WIDTH, HEIGHT, VIEWPOINT,
//     POINTS, DATA; '#' lines are comments. Headers without VERSION (0.6 style) are accepted; missing
//     SIZE/TYPE/COUNT default to 4/F/1 as in PCL, missing HEIGHT to 1, missing WIDTH and HEIGHT to
//     POINTS x 1, missing POINTS to WIDTH x HEIGHT. Unknown keywords are errors (PCL stops silently).
//   * any field layout: TYPE F (SIZE 4 or 8), I or U (SIZE 1, 2, 4 or 8), COUNT >= 1. x, y and z are
//     required (COUNT 1, any numeric type) and are converted to float; other fields are validated and
//     skipped.
//   * DATA ascii (one point per line; blank lines skipped as PCL does; "nan" accepted), binary
//     (little-endian records, point after point) and binary_compressed (uint32 compressed size, uint32
//     uncompressed size, then LZF of the data in field-major order: all of field 0, then all of field 1,
//     ...; fields named "_" are padding and are absent from the compressed data, as PCL writes it).
//   * stricter than PCL where PCL reads garbage: a wrong token count on an ascii line, data lines beyond
//     POINTS, WIDTH x HEIGHT != POINTS, truncated data and a decompressed size that differs from the
//     header are all BadData with the file, line or offset in the message.
// Tested against PCL's own test cloud bun0.pcd (shared/data/pcl) and by round trips in all encodings.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "firmware/base/status.hpp"
#include "firmware/io/file_bytes.hpp"
#include "hal/geometry.hpp"

namespace fw::io {

//! Most points a PCD may declare (the readers refuse larger clouds before allocating).
inline constexpr uint64_t kMaxPcdPoints = 50'000'000;
//! Most FIELDS entries, and most values (sum of COUNT) per point.
inline constexpr uint32_t kMaxPcdFields = 1024;
inline constexpr uint32_t kMaxPcdValuesPerPoint = 65536;

enum class PcdEncoding : uint8_t { Ascii, Binary, BinaryCompressed };

//! Short name as written after DATA ("ascii", "binary", "binary_compressed").
const char* pcdEncodingName(PcdEncoding e);

//! x, y, z of every point, in file order. Organized clouds keep width x height (row-major);
//! unorganized ones have height 1.
struct PointCloud {
  std::vector<hal::Vec3> points;
  uint32_t width = 0, height = 0;
  uint32_t non_finite = 0;  //!< points read with a NaN or infinite x, y or z (kept unless skipped)
};

struct PcdReadOptions {
  //! Drop points with a non-finite x, y or z. The result is then unorganized (width = kept points,
  //! height = 1) and indices no longer match the file; non_finite still counts the dropped points.
  bool skip_non_finite = false;
};

//! Parses a PCD held in memory. `name` is used in error messages (normally the path).
Status decodePcd(const uint8_t* data, std::size_t size, const char* name, const PcdReadOptions& options,
                 PointCloud* cloud, fw::ErrorText* err);

//! Reads the PCD file at `path`.
Status readPcd(const char* path, PointCloud* cloud, fw::ErrorText* err, const PcdReadOptions& options = {});

//! Serializes `cloud` as FIELDS x y z, SIZE 4, TYPE F, in `encoding` (PCL's header, VIEWPOINT identity).
//! width x height must equal the point count; width = height = 0 means unorganized (N x 1).
//! InvalidArg otherwise or beyond kMaxPcdPoints. Ascii writes %.9g (exact for float) and "nan".
Status encodePcd(const PointCloud& cloud, PcdEncoding encoding, std::vector<uint8_t>* out, fw::ErrorText* err);

//! encodePcd, then writes the file at `path`.
Status writePcd(const char* path, const PointCloud& cloud, PcdEncoding encoding, fw::ErrorText* err);

}  // namespace fw::io
