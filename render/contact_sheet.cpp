#include "render/contact_sheet.hpp"

#include <cstring>

#include "firmware/io/png.hpp"
#include "render/font5x7.hpp"

namespace render {
namespace {

// '#' for the labels: font5x7.hpp has no '#' (it would draw '?'), so the sheet carries this one glyph.
constexpr uint8_t kHash[kGlyphHeight] = {0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A};

const uint8_t* labelGlyph(char c) { return c == '#' ? kHash : glyph(c); }

// Appends the decimal digits of v at p (no terminator); returns the new end.
char* putUnsigned(char* p, uint64_t v) {
  char digits[20];
  int n = 0;
  do {
    digits[n++] = static_cast<char>('0' + v % 10);
    v /= 10;
  } while (v != 0);
  while (n > 0) *p++ = digits[--n];
  return p;
}

// "#<frame> <seconds>.<tenths>s", seconds rounded to the nearest tenth, by hand: no printf machinery
// (and none of its locale or allocation questions) on the frame path. `out` holds at least 48 chars.
void formatLabel(char* out, uint64_t frame, int64_t t_ns) {
  char* p = out;
  *p++ = '#';
  p = putUnsigned(p, frame);
  *p++ = ' ';
  const bool neg = t_ns < 0;
  const uint64_t mag = neg ? uint64_t(-(t_ns + 1)) + 1 : uint64_t(t_ns);
  const uint64_t tenths = mag / 100'000'000 + (mag % 100'000'000 >= 50'000'000 ? 1 : 0);
  if (neg && tenths != 0) *p++ = '-';
  p = putUnsigned(p, tenths / 10);
  *p++ = '.';
  *p++ = static_cast<char>('0' + tenths % 10);
  *p++ = 's';
  *p = 0;
}

}  // namespace

fw::Status ContactSheet::init(const ContactSheetConfig& c) {
  ready_ = false;
  tiles_ = 0;
  offered_ = 0;
  stride_ = 1;
  const uint32_t side = kMaxContactSheetSide;
  if (c.columns == 0 || c.rows == 0 || c.tile_width == 0 || c.tile_height == 0) return fw::Status::InvalidArg;
  if (c.columns > side || c.rows > side || c.tile_width > side || c.tile_height > side || c.margin > side)
    return fw::Status::InvalidArg;
  if (uint64_t{c.columns} * c.rows > kMaxContactSheetTiles) return fw::Status::InvalidArg;
  if (c.label_scale > kMaxContactSheetLabelScale) return fw::Status::InvalidArg;
  const uint64_t band = c.label_scale == 0 ? 0 : uint64_t{kGlyphHeight + 2} * c.label_scale;
  const uint64_t w = uint64_t{c.columns} * c.tile_width + uint64_t{c.columns + 1} * c.margin;
  const uint64_t h = uint64_t{c.rows} * (c.tile_height + band) + uint64_t{c.rows + 1} * c.margin;
  if (w > side || h > side) return fw::Status::InvalidArg;

  cfg_ = c;
  band_ = static_cast<uint32_t>(band);
  canvas_.width = static_cast<uint32_t>(w);
  canvas_.height = static_cast<uint32_t>(h);
  canvas_.pixels.assign(static_cast<size_t>(w * h * 3), 0);
  fillRect(0, 0, canvas_.width, canvas_.height, cfg_.background);
  slots_.assign(c.columns * c.rows, Slot{});
  ready_ = true;
  return fw::Status::Ok;
}

void ContactSheet::cellOrigin(uint32_t i, uint32_t* x, uint32_t* y) const {
  const uint32_t col = i % cfg_.columns, row = i / cfg_.columns;
  *x = cfg_.margin + col * (cfg_.tile_width + cfg_.margin);
  *y = cfg_.margin + row * (cfg_.tile_height + band_ + cfg_.margin);
}

void ContactSheet::fillRect(uint32_t x, uint32_t y, uint32_t w, uint32_t h, const uint8_t rgb[3]) {
  for (uint32_t r = 0; r < h; ++r) {
    uint8_t* p = &canvas_.pixels[(size_t{y + r} * canvas_.width + x) * 3];
    for (uint32_t k = 0; k < w; ++k, p += 3) {
      p[0] = rgb[0];
      p[1] = rgb[1];
      p[2] = rgb[2];
    }
  }
}

void ContactSheet::repack() {
  const uint32_t kept = (tiles_ + 1) / 2;
  const uint32_t cell_h = cfg_.tile_height + band_;
  const size_t row_bytes = size_t{cfg_.tile_width} * 3;
  // Destination j < source 2j, ascending: a source is never overwritten before it is read.
  for (uint32_t j = 1; j < kept; ++j) {
    uint32_t sx, sy, dx, dy;
    cellOrigin(2 * j, &sx, &sy);
    cellOrigin(j, &dx, &dy);
    for (uint32_t r = 0; r < cell_h; ++r) {
      std::memcpy(&canvas_.pixels[(size_t{dy + r} * canvas_.width + dx) * 3],
                  &canvas_.pixels[(size_t{sy + r} * canvas_.width + sx) * 3], row_bytes);
    }
    slots_[j] = slots_[2 * j];
  }
  for (uint32_t j = kept; j < tiles_; ++j) {
    uint32_t x, y;
    cellOrigin(j, &x, &y);
    fillRect(x, y, cfg_.tile_width, cell_h, cfg_.background);
  }
  tiles_ = kept;
  stride_ *= 2;
}

void ContactSheet::drawTile(uint32_t i, const uint8_t* rgb, uint32_t sw, uint32_t sh) {
  const uint32_t tw = cfg_.tile_width, th = cfg_.tile_height;
  // Fit with the aspect ratio kept (rounded to the nearest pixel, at least 1).
  uint64_t dw, dh;
  if (uint64_t{sw} * th >= uint64_t{sh} * tw) {
    dw = tw;
    dh = (uint64_t{sh} * tw * 2 + sw) / (uint64_t{sw} * 2);
  } else {
    dh = th;
    dw = (uint64_t{sw} * th * 2 + sh) / (uint64_t{sh} * 2);
  }
  dw = dw < 1 ? 1 : (dw > tw ? tw : dw);
  dh = dh < 1 ? 1 : (dh > th ? th : dh);
  uint32_t x0, y0;
  cellOrigin(i, &x0, &y0);
  fillRect(x0, y0, tw, th, cfg_.letterbox);
  const uint32_t ox = x0 + static_cast<uint32_t>((tw - dw) / 2), oy = y0 + static_cast<uint32_t>((th - dh) / 2);

  // Exact area average. In units of 1/dw source pixel, destination column x covers [x*sw, (x+1)*sw) and
  // source column i covers [i*dw, (i+1)*dw); the overlap is i's weight, the weights of x sum to sw. Rows
  // likewise (sum sh), so a destination pixel is sum(wx * wy * p) / (sw * sh), rounded.
  const uint64_t total = uint64_t{sw} * sh;
  for (uint64_t y = 0; y < dh; ++y) {
    const uint64_t ya = y * sh, yb = (y + 1) * sh;
    const uint64_t sy0 = ya / dh, sy1 = (yb - 1) / dh;
    uint8_t* out = &canvas_.pixels[(size_t{oy + static_cast<uint32_t>(y)} * canvas_.width + ox) * 3];
    for (uint64_t x = 0; x < dw; ++x, out += 3) {
      const uint64_t xa = x * sw, xb = (x + 1) * sw;
      const uint64_t sx0 = xa / dw, sx1 = (xb - 1) / dw;
      uint64_t acc[3] = {0, 0, 0};
      for (uint64_t sy = sy0; sy <= sy1; ++sy) {
        const uint64_t lo = sy * dh > ya ? sy * dh : ya, hi = (sy + 1) * dh < yb ? (sy + 1) * dh : yb;
        const uint64_t wy = hi - lo;
        const uint8_t* row = rgb + static_cast<size_t>(sy) * sw * 3;
        uint64_t racc[3] = {0, 0, 0};
        for (uint64_t sx = sx0; sx <= sx1; ++sx) {
          const uint64_t l = sx * dw > xa ? sx * dw : xa, h = (sx + 1) * dw < xb ? (sx + 1) * dw : xb;
          const uint64_t wx = h - l;
          const uint8_t* p = row + static_cast<size_t>(sx) * 3;
          racc[0] += wx * p[0];
          racc[1] += wx * p[1];
          racc[2] += wx * p[2];
        }
        acc[0] += wy * racc[0];
        acc[1] += wy * racc[1];
        acc[2] += wy * racc[2];
      }
      for (int c = 0; c < 3; ++c) out[c] = static_cast<uint8_t>((acc[c] + total / 2) / total);
    }
  }
}

void ContactSheet::drawLabel(uint32_t i, const Slot& s) {
  uint32_t x0, y0;
  cellOrigin(i, &x0, &y0);
  const uint32_t by = y0 + cfg_.tile_height;
  fillRect(x0, by, cfg_.tile_width, band_, cfg_.background);
  const uint32_t px = cfg_.label_scale;
  if (px == 0) return;
  char text[48];
  formatLabel(text, s.frame, cfg_.time_from_first ? s.t_ns - t_first_ns_ : s.t_ns);
  const uint32_t adv = (kGlyphWidth + 1) * px;
  const uint32_t right = x0 + cfg_.tile_width;
  uint32_t gx = x0 + px;
  for (const char* c = text; *c != 0; ++c, gx += adv) {
    if (gx + kGlyphWidth * px > right) break;  // clipped to the cell: whole glyphs only
    const uint8_t* g = labelGlyph(*c);
    for (int row = 0; row < kGlyphHeight; ++row) {
      for (int bit = 0; bit < kGlyphWidth; ++bit) {
        if ((g[row] & (0x10 >> bit)) == 0) continue;
        fillRect(gx + static_cast<uint32_t>(bit) * px, by + px + static_cast<uint32_t>(row) * px, px, px, cfg_.label);
      }
    }
  }
}

fw::Status ContactSheet::add(const uint8_t* rgb, uint32_t width, uint32_t height, uint64_t frame, int64_t t_ns) {
  if (!ready_ || rgb == nullptr || width == 0 || height == 0 || width > kMaxContactSheetFrameSide ||
      height > kMaxContactSheetFrameSide)
    return fw::Status::InvalidArg;
  const uint64_t call = offered_++;
  if (call == 0) t_first_ns_ = t_ns;
  if (call % stride_ != 0) return fw::Status::Ok;
  const uint32_t capacity = cfg_.columns * cfg_.rows;
  while (tiles_ == capacity) {
    // A stride beyond 2^62 cannot be reached by a real run (and doubling it would wrap): skip the frame.
    if (stride_ > (uint64_t{1} << 62)) return fw::Status::Ok;
    repack();  // halves the tiles (a 1-cell sheet keeps its first frame: only the stride grows)
    if (call % stride_ != 0) return fw::Status::Ok;
  }
  const uint32_t i = tiles_++;
  slots_[i] = Slot{frame, t_ns};
  drawTile(i, rgb, width, height);
  drawLabel(i, slots_[i]);
  return fw::Status::Ok;
}

fw::Status ContactSheet::write(const char* path, fw::ErrorText* err) const {
  const char* name = path != nullptr ? path : "(null)";
  if (!ready_ || path == nullptr)
    return fw::fail(err, fw::Status::InvalidArg, "%s: contact sheet: not initialised or no path", name);
  if (tiles_ == 0) return fw::fail(err, fw::Status::NotReady, "%s: contact sheet: no frames added", name);
  const uint32_t rows_used = (tiles_ + cfg_.columns - 1) / cfg_.columns;
  const uint32_t h = cfg_.margin + rows_used * (cfg_.tile_height + band_ + cfg_.margin);
  if (h >= canvas_.height) return fw::io::writePng(path, canvas_, err);
  fw::io::ImageRgb8 crop;
  crop.width = canvas_.width;
  crop.height = h;
  crop.pixels.assign(canvas_.pixels.begin(),
                     canvas_.pixels.begin() + static_cast<std::ptrdiff_t>(size_t{h} * canvas_.width * 3));
  return fw::io::writePng(path, crop, err);
}

}  // namespace render
