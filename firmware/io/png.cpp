#include "firmware/io/png.hpp"

#include <spng.h>

#include <cstdlib>

namespace fw::io {
namespace {

// Owns an spng context (and, for encoders, the PNG buffer it hands out).
class SpngCtx {
 public:
  explicit SpngCtx(int flags) : ctx_(spng_ctx_new(flags)) {}
  ~SpngCtx() {
    if (ctx_ != nullptr) spng_ctx_free(ctx_);
  }
  SpngCtx(const SpngCtx&) = delete;
  SpngCtx& operator=(const SpngCtx&) = delete;
  spng_ctx* get() const { return ctx_; }

 private:
  spng_ctx* ctx_;
};

constexpr std::size_t kMaxChunkBytes = std::size_t{64} << 20;   // one chunk
constexpr std::size_t kMaxChunkCache = std::size_t{128} << 20;  // all ancillary chunks kept

const char* colorTypeName(uint8_t t) {
  switch (t) {
    case SPNG_COLOR_TYPE_GRAYSCALE: return "grey";
    case SPNG_COLOR_TYPE_TRUECOLOR: return "RGB";
    case SPNG_COLOR_TYPE_INDEXED: return "palette";
    case SPNG_COLOR_TYPE_GRAYSCALE_ALPHA: return "grey+alpha";
    case SPNG_COLOR_TYPE_TRUECOLOR_ALPHA: return "RGBA";
  }
  return "unknown";
}

Status encode(const void* pixels, std::size_t bytes, uint32_t width, uint32_t height, uint8_t depth, uint8_t color_type,
              std::vector<uint8_t>* out, fw::ErrorText* err) {
  out->clear();
  SpngCtx ctx(SPNG_CTX_ENCODER);
  if (ctx.get() == nullptr) return fw::fail(err, Status::IoError, "PNG: cannot create a libspng encoder");
  int rc = spng_set_option(ctx.get(), SPNG_ENCODE_TO_BUFFER, 1);
  spng_ihdr ihdr{};
  ihdr.width = width;
  ihdr.height = height;
  ihdr.bit_depth = depth;
  ihdr.color_type = color_type;
  if (rc == 0) rc = spng_set_ihdr(ctx.get(), &ihdr);
  if (rc == 0) rc = spng_encode_image(ctx.get(), pixels, bytes, SPNG_FMT_PNG, SPNG_ENCODE_FINALIZE);
  if (rc != 0) return fw::fail(err, Status::IoError, "PNG: libspng encode failed: %s", spng_strerror(rc));
  std::size_t len = 0;
  int error = 0;
  void* png = spng_get_png_buffer(ctx.get(), &len, &error);
  if (png == nullptr || error != 0) {
    std::free(png);
    return fw::fail(err, Status::IoError, "PNG: libspng gave no output: %s", spng_strerror(error));
  }
  const uint8_t* b = static_cast<const uint8_t*>(png);
  out->assign(b, b + len);
  std::free(png);  // spng_get_png_buffer hands ownership to the caller
  return Status::Ok;
}

Status checkSize(uint32_t width, uint32_t height, std::size_t values, std::size_t per_pixel, fw::ErrorText* err) {
  if (width == 0 || height == 0 || width > kMaxImageSide || height > kMaxImageSide) {
    return fw::fail(err, Status::InvalidArg, "PNG: image %ux%u: sides must be 1..%u", width, height, kMaxImageSide);
  }
  if (values != std::size_t{width} * height * per_pixel) {
    return fw::fail(err, Status::InvalidArg, "PNG: image %ux%u has %zu values, expected %zu", width, height, values,
                    std::size_t{width} * height * per_pixel);
  }
  return Status::Ok;
}

template <typename Image>
Status writePngT(const char* path, const Image& image, fw::ErrorText* err) {
  std::vector<uint8_t> bytes;
  const Status s = encodePng(image, &bytes, err);
  return writeEncoded(path, s, bytes, err);
}

}  // namespace

Status decodePng(const uint8_t* data, std::size_t size, const char* name, Image16* image, fw::ErrorText* err) {
  *image = Image16{};
  static constexpr uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  bool signature_ok = size >= 8;
  for (std::size_t i = 0; signature_ok && i < 8; ++i) signature_ok = data[i] == kSignature[i];
  if (!signature_ok) return fw::fail(err, Status::BadData, "%s: not a PNG file (no PNG signature)", name);

  SpngCtx ctx(0);
  if (ctx.get() == nullptr) return fw::fail(err, Status::IoError, "%s: cannot create a libspng decoder", name);
  int rc = spng_set_image_limits(ctx.get(), kMaxImageSide, kMaxImageSide);
  if (rc == 0) rc = spng_set_chunk_limits(ctx.get(), kMaxChunkBytes, kMaxChunkCache);
  if (rc == 0) rc = spng_set_png_buffer(ctx.get(), data, size);
  spng_ihdr ihdr{};
  if (rc == 0) rc = spng_get_ihdr(ctx.get(), &ihdr);
  if (rc != 0) return fw::fail(err, Status::BadData, "%s: bad PNG header: %s", name, spng_strerror(rc));
  if (ihdr.color_type != SPNG_COLOR_TYPE_GRAYSCALE) {
    return fw::fail(err, Status::Unsupported,
                    "%s: PNG colour type %s (%u): only greyscale PNGs are read (a colour depth image is usually a "
                    "colour-mapped picture, not depths)",
                    name, colorTypeName(ihdr.color_type), ihdr.color_type);
  }
  const std::size_t count = std::size_t{ihdr.width} * ihdr.height;
  // Deflate expands at most ~1032:1: refuse a header whose image cannot come from this file before
  // allocating for it (a tiny file claiming 16384x16384 would otherwise cost 512 MiB).
  const std::size_t raw_bytes = count * (ihdr.bit_depth == 16 ? 2 : 1);
  if (raw_bytes / 1040 > size) {
    return fw::fail(err, Status::BadData, "%s: PNG header says %ux%u, impossible from a %zu-byte file (truncated?)",
                    name, ihdr.width, ihdr.height, size);
  }
  if (ihdr.bit_depth == 16) {
    // SPNG_FMT_RAW is documented as big-endian; convert ourselves rather than rely on host-endian output.
    std::size_t len = 0;
    rc = spng_decoded_image_size(ctx.get(), SPNG_FMT_RAW, &len);
    if (rc == 0 && len != count * 2) rc = SPNG_EINTERNAL;
    std::vector<uint8_t> raw;
    if (rc == 0) {
      raw.resize(len);
      rc = spng_decode_image(ctx.get(), raw.data(), raw.size(), SPNG_FMT_RAW, 0);
    }
    if (rc != 0) return fw::fail(err, Status::BadData, "%s: PNG decode failed: %s", name, spng_strerror(rc));
    image->pixels.resize(count);
    for (std::size_t i = 0; i < count; ++i) {
      image->pixels[i] = static_cast<uint16_t>((raw[2 * i] << 8) | raw[2 * i + 1]);
    }
    image->maxval = 65535;
  } else {
    std::size_t len = 0;
    rc = spng_decoded_image_size(ctx.get(), SPNG_FMT_G8, &len);
    if (rc == 0 && len != count) rc = SPNG_EINTERNAL;
    std::vector<uint8_t> g8;
    if (rc == 0) {
      g8.resize(len);
      rc = spng_decode_image(ctx.get(), g8.data(), g8.size(), SPNG_FMT_G8, 0);
    }
    if (rc != 0) return fw::fail(err, Status::BadData, "%s: PNG decode failed: %s", name, spng_strerror(rc));
    image->pixels.assign(g8.begin(), g8.end());
    image->maxval = 255;
  }
  image->width = ihdr.width;
  image->height = ihdr.height;
  return Status::Ok;
}

Status readPng(const char* path, Image16* image, fw::ErrorText* err) {
  *image = Image16{};
  std::vector<uint8_t> bytes;
  FW_TRY(readFileBytes(path, &bytes, err));
  return decodePng(bytes.data(), bytes.size(), path, image, err);
}

Status encodePng(const Image8& image, std::vector<uint8_t>* out, fw::ErrorText* err) {
  out->clear();
  FW_TRY(checkSize(image.width, image.height, image.pixels.size(), 1, err));
  return encode(image.pixels.data(), image.pixels.size(), image.width, image.height, 8, SPNG_COLOR_TYPE_GRAYSCALE, out,
                err);
}

Status encodePng(const Image16& image, std::vector<uint8_t>* out, fw::ErrorText* err) {
  out->clear();
  FW_TRY(checkSize(image.width, image.height, image.pixels.size(), 1, err));
  // libspng 0.7's encoder takes SPNG_FMT_PNG 16-bit samples in host byte order and writes them
  // big-endian (checked by IoPng.RoundTrips8And16BitGrey against the reader, which IoPng.ReadsHandBuiltGreyPngs
  // checks against a PNG assembled with zlib).
  return encode(image.pixels.data(), image.pixels.size() * 2, image.width, image.height, 16, SPNG_COLOR_TYPE_GRAYSCALE,
                out, err);
}

Status encodePng(const ImageRgb8& image, std::vector<uint8_t>* out, fw::ErrorText* err) {
  out->clear();
  FW_TRY(checkSize(image.width, image.height, image.pixels.size(), 3, err));
  return encode(image.pixels.data(), image.pixels.size(), image.width, image.height, 8, SPNG_COLOR_TYPE_TRUECOLOR, out,
                err);
}

Status writePng(const char* path, const Image8& image, fw::ErrorText* err) { return writePngT(path, image, err); }
Status writePng(const char* path, const Image16& image, fw::ErrorText* err) { return writePngT(path, image, err); }
Status writePng(const char* path, const ImageRgb8& image, fw::ErrorText* err) { return writePngT(path, image, err); }

}  // namespace fw::io
