#include "render/y4m_writer.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>

namespace render {
namespace {

constexpr uint32_t kMaxSide = 16384;

}  // namespace

void rgbToYcbcr(uint8_t r, uint8_t g, uint8_t b, uint8_t* y, uint8_t* cb, uint8_t* cr) {
  // ITU-R BT.601 (Kr = 0.299, Kb = 0.114), Y' in 16..235 and Cb/Cr in 16..240, in the usual 8-bit fixed
  // point (coefficients x 256, rounded); within one level of the exact formula.
  const int R = r, G = g, B = b;
  *y = static_cast<uint8_t>(((66 * R + 129 * G + 25 * B + 128) >> 8) + 16);
  *cb = static_cast<uint8_t>(((-38 * R - 74 * G + 112 * B + 128) >> 8) + 128);
  *cr = static_cast<uint8_t>(((112 * R - 94 * G - 18 * B + 128) >> 8) + 128);
}

Y4mWriter::~Y4mWriter() {
  if (f_ != nullptr) std::fclose(f_);
}

fw::Status Y4mWriter::open(const char* path, uint32_t width, uint32_t height, uint32_t fps_num, uint32_t fps_den,
                           Chroma chroma, fw::ErrorText* err) {
  if (f_ != nullptr) {
    std::fclose(f_);
    f_ = nullptr;
  }
  if (width == 0 || height == 0 || width > kMaxSide || height > kMaxSide)
    return fail(err, fw::Status::InvalidArg, "%s: y4m size %ux%u outside 1..%u", path, width, height, kMaxSide);
  if (chroma == Chroma::C420 && ((width | height) & 1u))
    return fail(err, fw::Status::InvalidArg, "%s: 4:2:0 needs an even width and height (got %ux%u)", path, width,
                height);
  if (fps_num == 0 || fps_den == 0)
    return fail(err, fw::Status::InvalidArg, "%s: frame rate %u/%u", path, fps_num, fps_den);
  f_ = std::fopen(path, "wb");
  if (f_ == nullptr) return fail(err, fw::Status::IoError, "%s: cannot create: %s", path, std::strerror(errno));
  std::snprintf(path_, sizeof path_, "%s", path);
  width_ = width;
  height_ = height;
  chroma_ = chroma;
  frames_ = 0;
  const std::size_t luma = std::size_t{width} * height;
  chroma_bytes_ = chroma == Chroma::C444 ? luma : luma / 4;
  y_ = std::make_unique<uint8_t[]>(luma);
  cb_ = std::make_unique<uint8_t[]>(chroma_bytes_);
  cr_ = std::make_unique<uint8_t[]>(chroma_bytes_);
  if (std::fprintf(f_, "YUV4MPEG2 W%u H%u F%u:%u Ip A1:1 %s\n", width, height, fps_num, fps_den,
                   chroma == Chroma::C444 ? "C444" : "C420jpeg") < 0) {
    const int e = errno;
    std::fclose(f_);
    f_ = nullptr;
    return fail(err, fw::Status::IoError, "%s: cannot write the header: %s", path, std::strerror(e));
  }
  return fw::Status::Ok;
}

fw::Status Y4mWriter::writeFrame(const uint8_t* rgb, std::size_t bytes, fw::ErrorText* err) {
  if (f_ == nullptr) return fail(err, fw::Status::NotReady, "y4m writer: not open");
  const std::size_t w = width_, h = height_;
  if (rgb == nullptr || bytes < 3 * w * h)
    return fail(err, fw::Status::InvalidArg, "%s: frame of %zu bytes, %zu needed", path_, bytes, 3 * w * h);
  if (chroma_ == Chroma::C444) {
    for (std::size_t i = 0; i < w * h; ++i)
      rgbToYcbcr(rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2], &y_[i], &cb_[i], &cr_[i]);
  } else {
    for (std::size_t by = 0; by < h; by += 2) {
      for (std::size_t bx = 0; bx < w; bx += 2) {
        unsigned sum_cb = 0, sum_cr = 0;
        for (std::size_t k = 0; k < 4; ++k) {
          const std::size_t i = (by + k / 2) * w + bx + k % 2;
          uint8_t cb = 0, cr = 0;
          rgbToYcbcr(rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2], &y_[i], &cb, &cr);
          sum_cb += cb;
          sum_cr += cr;
        }
        const std::size_t c = (by / 2) * (w / 2) + bx / 2;
        cb_[c] = static_cast<uint8_t>((sum_cb + 2) / 4);
        cr_[c] = static_cast<uint8_t>((sum_cr + 2) / 4);
      }
    }
  }
  const bool ok = std::fputs("FRAME\n", f_) >= 0 && std::fwrite(y_.get(), 1, w * h, f_) == w * h &&
                  std::fwrite(cb_.get(), 1, chroma_bytes_, f_) == chroma_bytes_ &&
                  std::fwrite(cr_.get(), 1, chroma_bytes_, f_) == chroma_bytes_;
  if (!ok)
    return fail(err, fw::Status::IoError, "%s: write failed at frame %u: %s", path_, frames_, std::strerror(errno));
  ++frames_;
  return fw::Status::Ok;
}

fw::Status Y4mWriter::close(fw::ErrorText* err) {
  if (f_ == nullptr) return fw::Status::Ok;
  const bool ok = std::fclose(f_) == 0;
  f_ = nullptr;
  if (!ok) return fail(err, fw::Status::IoError, "%s: close failed: %s", path_, std::strerror(errno));
  return fw::Status::Ok;
}

}  // namespace render
