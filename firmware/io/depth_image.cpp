#include "firmware/io/depth_image.hpp"

#include <cstdio>
#include <cstring>
#include <vector>

#include "firmware/io/pgm.hpp"
#include "firmware/io/png.hpp"

namespace fw::io {

ImageFormat sniffImageFormat(const uint8_t* data, std::size_t size) {
  static constexpr uint8_t kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (size >= 8 && std::memcmp(data, kPng, 8) == 0) return ImageFormat::Png;
  if (size >= 2 && data[0] == 'P' && (data[1] == '5' || data[1] == '2')) return ImageFormat::Pgm;
  return ImageFormat::Unknown;
}

Status decodeDepthImage(const uint8_t* data, std::size_t size, const char* name, Image16* image, IoError* err) {
  *image = Image16{};
  switch (sniffImageFormat(data, size)) {
    case ImageFormat::Pgm: return decodePgm(data, size, name, image, err);
    case ImageFormat::Png: return decodePng(data, size, name, image, err);
    case ImageFormat::Unknown: break;
  }
  char magic[9] = {};
  for (std::size_t i = 0; i < 4 && i < size; ++i) {
    std::snprintf(magic + 2 * i, 3, "%02x", data[i]);
  }
  const char* dot = std::strrchr(name, '.');
  const char* slash = std::strrchr(name, '/');
  const char* ext = dot != nullptr && (slash == nullptr || dot > slash) ? dot : "(none)";
  return ioFail(err, Status::Unsupported,
                "%s: not a depth image: first bytes %s (extension %s); expected a 16-bit PGM (P5/P2) or a "
                "greyscale PNG",
                name, size == 0 ? "(empty file)" : magic, ext);
}

Status readDepthImage(const char* path, Image16* image, IoError* err) {
  *image = Image16{};
  std::vector<uint8_t> bytes;
  FW_TRY(readFileBytes(path, &bytes, err));
  return decodeDepthImage(bytes.data(), bytes.size(), path, image, err);
}

}  // namespace fw::io
