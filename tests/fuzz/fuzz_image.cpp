// 16-bit depth images (firmware/io: PGM and PNG, chosen by their signature): an image that decodes has
// width x height pixels and re-encodes, as binary PGM and as PNG, to files that decode to the same pixels.
#include <vector>

#include "firmware/io/depth_image.hpp"
#include "firmware/io/pgm.hpp"
#include "firmware/io/png.hpp"
#include "tests/fuzz/fuzz_target.hpp"

FUZZ_ENTRY(fuzzImage) {
  if (size > (1u << 20)) return 0;
  fw::io::Image16 img;
  fw::ErrorText err;
  if (fw::io::decodeDepthImage(data, size, "fuzz.img", &img, &err) != fw::Status::Ok) return 0;
  FUZZ_CHECK(uint64_t{img.width} * img.height == img.pixels.size());
  if (img.pixels.empty() || uint64_t{img.width} * img.height > (1u << 22)) return 0;
  std::vector<uint8_t> pgm, png;
  FUZZ_CHECK(fw::io::encodePgm(img, fw::io::PgmEncoding::Binary, &pgm, &err) == fw::Status::Ok);
  FUZZ_CHECK(fw::io::encodePng(img, &png, &err) == fw::Status::Ok);
  for (const std::vector<uint8_t>* b : {&pgm, &png}) {
    fw::io::Image16 back;
    FUZZ_CHECK(fw::io::decodeDepthImage(b->data(), b->size(), "re.img", &back, &err) == fw::Status::Ok);
    FUZZ_CHECK(back.width == img.width && back.height == img.height);
    FUZZ_CHECK(back.pixels == img.pixels);
  }
  return 0;
}
