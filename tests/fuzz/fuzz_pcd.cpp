// PCD (firmware/io/pcd): any input decodes or is refused; a cloud that decodes re-encodes, in each of the
// three encodings, to a file that decodes to the same points (bit for bit; NaN stays NaN) and shape.
#include <cmath>
#include <cstring>
#include <vector>

#include "firmware/io/pcd.hpp"
#include "tests/fuzz/fuzz_target.hpp"

namespace {
bool samePoint(float a, float b) { return (std::isnan(a) && std::isnan(b)) || std::memcmp(&a, &b, sizeof a) == 0; }
}  // namespace

FUZZ_ENTRY(fuzzPcd) {
  if (size > (1u << 20)) return 0;
  fw::io::PointCloud cloud;
  fw::ErrorText err;
  if (fw::io::decodePcd(data, size, "fuzz.pcd", {}, &cloud, &err) != fw::Status::Ok) return 0;
  FUZZ_CHECK(uint64_t{cloud.width} * cloud.height == cloud.points.size());
  for (fw::io::PcdEncoding enc :
       {fw::io::PcdEncoding::Ascii, fw::io::PcdEncoding::Binary, fw::io::PcdEncoding::BinaryCompressed}) {
    std::vector<uint8_t> bytes;
    FUZZ_CHECK(fw::io::encodePcd(cloud, enc, &bytes, &err) == fw::Status::Ok);
    fw::io::PointCloud back;
    FUZZ_CHECK(fw::io::decodePcd(bytes.data(), bytes.size(), "re.pcd", {}, &back, &err) == fw::Status::Ok);
    FUZZ_CHECK(back.points.size() == cloud.points.size());
    FUZZ_CHECK(back.width == cloud.width && back.height == cloud.height);
    if (back.points.size() != cloud.points.size()) return 0;
    for (size_t i = 0; i < cloud.points.size(); ++i) {
      FUZZ_CHECK(samePoint(back.points[i].x, cloud.points[i].x));
      FUZZ_CHECK(samePoint(back.points[i].y, cloud.points[i].y));
      FUZZ_CHECK(samePoint(back.points[i].z, cloud.points[i].z));
    }
  }
  return 0;
}
