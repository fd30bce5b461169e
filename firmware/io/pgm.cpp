#include "firmware/io/pgm.hpp"

#include <cstdio>
#include <cstring>

namespace fw::io {
namespace {

inline bool isWs(uint8_t c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f'; }

struct Cursor {
  const uint8_t* d;
  std::size_t n;
  std::size_t pos;
};

// Skips whitespace and '#' comments (to the end of the line).
void skipSpace(Cursor* c) {
  while (c->pos < c->n) {
    if (isWs(c->d[c->pos])) {
      ++c->pos;
    } else if (c->d[c->pos] == '#') {
      while (c->pos < c->n && c->d[c->pos] != '\n' && c->d[c->pos] != '\r') ++c->pos;
    } else {
      break;
    }
  }
}

// Reads an unsigned decimal number at the cursor (no sign), at most `max`.
Status readNumber(Cursor* c, const char* name, const char* what, uint32_t max, uint32_t* v, fw::ErrorText* err) {
  const std::size_t start = c->pos;
  if (start >= c->n)
    return fw::fail(err, Status::BadData, "%s: offset %zu: end of file, expected %s", name, start, what);
  if (c->d[start] < '0' || c->d[start] > '9') {
    const uint8_t b = c->d[start];
    return fw::fail(err, Status::BadData, "%s: offset %zu: expected %s (a number), got '%c'", name, start, what,
                    b >= 0x20 && b < 0x7f ? static_cast<char>(b) : '?');
  }
  uint64_t x = 0;
  while (c->pos < c->n && c->d[c->pos] >= '0' && c->d[c->pos] <= '9') {
    x = x * 10 + (c->d[c->pos] - '0');
    ++c->pos;
    if (x > max) {
      while (c->pos < c->n && c->d[c->pos] >= '0' && c->d[c->pos] <= '9') ++c->pos;
      return fw::fail(err, Status::BadData, "%s: offset %zu: %s %.*s is above the limit of %u", name, start, what,
                      static_cast<int>(c->pos - start < 20 ? c->pos - start : 20),
                      reinterpret_cast<const char*>(c->d + start), max);
    }
  }
  *v = static_cast<uint32_t>(x);
  return Status::Ok;
}

Status checkImage(const char* fmt, uint32_t width, uint32_t height, std::size_t pixels, std::size_t per_pixel,
                  fw::ErrorText* err) {
  if (width == 0 || height == 0 || width > kMaxImageSide || height > kMaxImageSide) {
    return fw::fail(err, Status::InvalidArg, "%s: image %ux%u: sides must be 1..%u", fmt, width, height, kMaxImageSide);
  }
  if (pixels != std::size_t{width} * height * per_pixel) {
    return fw::fail(err, Status::InvalidArg, "%s: image %ux%u has %zu values, expected %zu", fmt, width, height, pixels,
                    std::size_t{width} * height * per_pixel);
  }
  return Status::Ok;
}

void appendText(std::vector<uint8_t>* out, const char* s) { out->insert(out->end(), s, s + std::strlen(s)); }

template <typename Pixel>
Status encodePgmT(const char* fmt, uint32_t width, uint32_t height, uint32_t maxval, const std::vector<Pixel>& px,
                  PgmEncoding encoding, std::vector<uint8_t>* out, fw::ErrorText* err) {
  out->clear();
  FW_TRY(checkImage(fmt, width, height, px.size(), 1, err));
  if (maxval == 0) maxval = 65535;
  if (maxval > 65535) return fw::fail(err, Status::InvalidArg, "%s: maxval %u is above 65535", fmt, maxval);
  for (std::size_t i = 0; i < px.size(); ++i) {
    if (px[i] > maxval) {
      return fw::fail(err, Status::InvalidArg, "%s: pixel (%zu, %zu) = %u is above maxval %u", fmt, i % width,
                      i / width, static_cast<unsigned>(px[i]), maxval);
    }
  }
  char head[64];
  std::snprintf(head, sizeof head, "%s\n%u %u\n%u\n", encoding == PgmEncoding::Binary ? "P5" : "P2", width, height,
                maxval);
  appendText(out, head);
  if (encoding == PgmEncoding::Binary) {
    if (maxval < 256) {
      out->reserve(out->size() + px.size());
      for (const Pixel p : px) out->push_back(static_cast<uint8_t>(p));
    } else {
      out->reserve(out->size() + 2 * px.size());
      for (const Pixel p : px) {
        out->push_back(static_cast<uint8_t>(p >> 8));  // big-endian, as Netpbm specifies
        out->push_back(static_cast<uint8_t>(p & 0xff));
      }
    }
  } else {
    // Plain PGM: rows start on a new line; lines stay under 70 characters as Netpbm recommends.
    for (uint32_t y = 0; y < height; ++y) {
      std::size_t line_len = 0;
      for (uint32_t x = 0; x < width; ++x) {
        char v[8];
        const int n = std::snprintf(v, sizeof v, "%u", static_cast<unsigned>(px[std::size_t{y} * width + x]));
        if (line_len > 0 && line_len + 1 + n > 69) {
          out->push_back('\n');
          line_len = 0;
        } else if (line_len > 0) {
          out->push_back(' ');
          ++line_len;
        }
        out->insert(out->end(), v, v + n);
        line_len += n;
      }
      out->push_back('\n');
    }
  }
  return Status::Ok;
}

}  // namespace

Status decodePgm(const uint8_t* data, std::size_t size, const char* name, Image16* image, fw::ErrorText* err) {
  *image = Image16{};
  if (size < 2 || data[0] != 'P') {
    return fw::fail(err, Status::BadData, "%s: not a PGM file (expected magic P5 or P2)", name);
  }
  const uint8_t kind = data[1];
  if (kind != '5' && kind != '2') {
    const char* what = (kind == '1' || kind == '4')   ? "a PBM (bitmap)"
                       : (kind == '3' || kind == '6') ? "a PPM (colour)"
                       : kind == '7'                  ? "a PAM"
                                                      : "not a PGM";
    return fw::fail(err, Status::BadData, "%s: magic P%c: %s file, expected greyscale PGM (P5 or P2)", name,
                    kind >= 0x20 && kind < 0x7f ? static_cast<char>(kind) : '?', what);
  }
  const bool plain = kind == '2';
  Cursor c{data, size, 2};
  if (c.pos < c.n && !isWs(c.d[c.pos]) && c.d[c.pos] != '#') {
    return fw::fail(err, Status::BadData, "%s: offset 2: expected whitespace after the magic P%c", name, kind);
  }
  uint32_t width = 0, height = 0, maxval = 0;
  skipSpace(&c);
  FW_TRY(readNumber(&c, name, "width", kMaxImageSide, &width, err));
  skipSpace(&c);
  FW_TRY(readNumber(&c, name, "height", kMaxImageSide, &height, err));
  skipSpace(&c);
  const std::size_t maxval_at = c.pos;
  FW_TRY(readNumber(&c, name, "maxval", 65535, &maxval, err));
  if (width == 0 || height == 0) {
    return fw::fail(err, Status::BadData, "%s: size %ux%u: width and height must be at least 1", name, width, height);
  }
  if (maxval == 0)
    return fw::fail(err, Status::BadData, "%s: offset %zu: maxval 0 (must be 1..65535)", name, maxval_at);
  if (c.pos >= c.n || !isWs(c.d[c.pos])) {
    return fw::fail(err, Status::BadData, "%s: offset %zu: expected one whitespace byte after maxval", name, c.pos);
  }
  ++c.pos;  // the single whitespace byte that ends the header

  const std::size_t count = std::size_t{width} * height;
  if (!plain) {
    const std::size_t bps = maxval < 256 ? 1 : 2;
    const std::size_t need = count * bps;
    if (c.n - c.pos < need) {
      return fw::fail(err, Status::BadData,
                      "%s: offset %zu: raster truncated: %ux%u x %zu bytes = %zu needed, %zu left", name, c.pos, width,
                      height, bps, need, c.n - c.pos);
    }
    image->pixels.resize(count);
    const uint8_t* r = c.d + c.pos;
    for (std::size_t i = 0; i < count; ++i) {
      const uint32_t v = bps == 1 ? r[i] : (uint32_t{r[2 * i]} << 8) | r[2 * i + 1];
      if (v > maxval) {
        *image = Image16{};
        return fw::fail(err, Status::BadData, "%s: offset %zu: pixel (%zu, %zu) = %u is above maxval %u", name,
                        c.pos + i * bps, i % width, i / width, v, maxval);
      }
      image->pixels[i] = static_cast<uint16_t>(v);
    }
  } else {
    // Each sample needs at least one digit and one separator: refuse an absurd size before allocating.
    if ((c.n - c.pos) / 2 + 1 < count) {
      return fw::fail(err, Status::BadData,
                      "%s: offset %zu: plain raster truncated: %zu samples cannot fit in %zu bytes", name, c.pos, count,
                      c.n - c.pos);
    }
    image->pixels.resize(count);
    for (std::size_t i = 0; i < count; ++i) {
      while (c.pos < c.n && isWs(c.d[c.pos])) ++c.pos;
      const std::size_t at = c.pos;
      uint32_t v = 0;
      if (const Status s = readNumber(&c, name, "a sample", maxval, &v, err); s != Status::Ok) {
        *image = Image16{};
        if (at >= c.n) {
          return fw::fail(err, Status::BadData, "%s: offset %zu: end of file after %zu of %zu samples", name, at, i,
                          count);
        }
        return s;
      }
      if (c.pos < c.n && !isWs(c.d[c.pos])) {
        *image = Image16{};
        return fw::fail(err, Status::BadData, "%s: offset %zu: garbage after sample %zu", name, c.pos, i);
      }
      image->pixels[i] = static_cast<uint16_t>(v);
    }
  }
  image->width = width;
  image->height = height;
  image->maxval = maxval;
  return Status::Ok;
}

Status readPgm(const char* path, Image16* image, fw::ErrorText* err) {
  *image = Image16{};
  std::vector<uint8_t> bytes;
  FW_TRY(readFileBytes(path, &bytes, err));
  return decodePgm(bytes.data(), bytes.size(), path, image, err);
}

Status readPgm(const char* path, Image8* image, fw::ErrorText* err) {
  *image = Image8{};
  Image16 wide;
  FW_TRY(readPgm(path, &wide, err));
  if (wide.maxval > 255) {
    return fw::fail(err, Status::Unsupported, "%s: maxval %u: a 16-bit PGM, expected 8-bit (maxval <= 255)", path,
                    wide.maxval);
  }
  image->width = wide.width;
  image->height = wide.height;
  image->pixels.assign(wide.pixels.begin(), wide.pixels.end());
  return Status::Ok;
}

Status encodePgm(const Image16& image, PgmEncoding encoding, std::vector<uint8_t>* out, fw::ErrorText* err) {
  return encodePgmT("PGM", image.width, image.height, image.maxval, image.pixels, encoding, out, err);
}

Status encodePgm(const Image8& image, PgmEncoding encoding, std::vector<uint8_t>* out, fw::ErrorText* err) {
  return encodePgmT("PGM", image.width, image.height, 255, image.pixels, encoding, out, err);
}

namespace {
template <typename Image>
Status writePgmT(const char* path, const Image& image, fw::ErrorText* err, PgmEncoding encoding) {
  std::vector<uint8_t> bytes;
  const Status s = encodePgm(image, encoding, &bytes, err);
  return writeEncoded(path, s, bytes, err);
}
}  // namespace

Status writePgm(const char* path, const Image16& image, fw::ErrorText* err, PgmEncoding encoding) {
  return writePgmT(path, image, err, encoding);
}
Status writePgm(const char* path, const Image8& image, fw::ErrorText* err, PgmEncoding encoding) {
  return writePgmT(path, image, err, encoding);
}

}  // namespace fw::io
