#include "firmware/io/depth_image.hpp"

#include <cstdio>
#include <cstring>
#include <vector>

#include "firmware/base/back_project.hpp"
#include "firmware/io/pgm.hpp"
#include "firmware/io/png.hpp"

namespace fw::io {

ImageFormat sniffImageFormat(const uint8_t* data, std::size_t size) {
  static constexpr uint8_t kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (size >= 8 && std::memcmp(data, kPng, 8) == 0) return ImageFormat::Png;
  if (size >= 2 && data[0] == 'P' && (data[1] == '5' || data[1] == '2')) return ImageFormat::Pgm;
  return ImageFormat::Unknown;
}

Status decodeDepthImage(const uint8_t* data, std::size_t size, const char* name, Image16* image, fw::ErrorText* err) {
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
  return fw::fail(err, Status::Unsupported,
                  "%s: not a depth image: first bytes %s (extension %s); expected a 16-bit PGM (P5/P2) or a "
                  "greyscale PNG",
                  name, size == 0 ? "(empty file)" : magic, ext);
}

Status readDepthImage(const char* path, Image16* image, fw::ErrorText* err) {
  *image = Image16{};
  std::vector<uint8_t> bytes;
  FW_TRY(readFileBytes(path, &bytes, err));
  return decodeDepthImage(bytes.data(), bytes.size(), path, image, err);
}

hal::TofFrameView DepthPlanes::view() const {
  hal::TofFrameView v;
  v.x = x.data();
  v.y = y.data();
  v.z = z.data();
  v.width = static_cast<uint16_t>(width);
  v.height = static_cast<uint16_t>(height);
  return v;
}

Status backProjectDepth(const Image16& depth, const hal::TofIntrinsics& k, float unit_mm, DepthPlanes* out,
                        fw::ErrorText* err) {
  if (!(k.fx > 0) || !(k.fy > 0) || !(unit_mm > 0))
    return fw::fail(err, Status::InvalidArg, "intrinsics: fx, fy and the depth unit must be > 0");
  if (depth.width > 65535 || depth.height > 65535)
    return fw::fail(err, Status::InvalidArg, "depth image %ux%u is larger than a frame holds", depth.width,
                    depth.height);
  out->width = depth.width;
  out->height = depth.height;
  const std::size_t n = std::size_t{depth.width} * depth.height;
  out->x.resize(n);
  out->y.resize(n);
  out->z.resize(n);
  const float scale = fw::depthScaleM(unit_mm);
  for (uint32_t v = 0; v < depth.height; ++v) {
    const std::size_t i = std::size_t{v} * depth.width;
    fw::backProjectRow(depth.pixels.data() + i, depth.width, v, k.fx, k.fy, k.cx, k.cy, scale, out->x.data() + i,
                       out->y.data() + i, out->z.data() + i, nullptr);
  }
  return Status::Ok;
}

}  // namespace fw::io
