// render::ContactSheet: geometry checks, tile placement and colours, the area-average downscale (against a
// double-precision reference), the labels' pixels, the stride re-pack when the grid is full, zero
// allocations in add(), and write() read back as PNG.
//
// Allocations are counted by test_alloc_counter_process (tests/alloc_counter), which defines malloc/calloc/
// realloc/free in this executable (forwarding to glibc's __libc_* entry points): that interposes every malloc
// in the process, the firmware's static libraries and libstdc++'s operator new included. Every thread's
// allocations count; armed only around add().
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "firmware/io/png.hpp"
#include "render/contact_sheet.hpp"
#include "render/font5x7.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"
#include "tests/render/render_test_util.hpp"

namespace {

using render::ContactSheet;
using render::ContactSheetConfig;

struct Rgb {
  uint8_t r, g, b;
  bool operator==(const Rgb& o) const { return r == o.r && g == o.g && b == o.b; }
};
std::ostream& operator<<(std::ostream& os, const Rgb& c) {
  return os << "(" << int(c.r) << "," << int(c.g) << "," << int(c.b) << ")";
}

std::vector<uint8_t> solid(uint32_t w, uint32_t h, Rgb c) {
  std::vector<uint8_t> v(size_t{w} * h * 3);
  for (size_t i = 0; i < v.size(); i += 3) {
    v[i] = c.r;
    v[i + 1] = c.g;
    v[i + 2] = c.b;
  }
  return v;
}

Rgb at(const fw::io::ImageRgb8& img, uint32_t x, uint32_t y) {
  const uint8_t* p = &img.pixels[(size_t{y} * img.width + x) * 3];
  return {p[0], p[1], p[2]};
}

Rgb rgbOf(const uint8_t c[3]) { return {c[0], c[1], c[2]}; }

uint32_t bandOf(const ContactSheetConfig& c) { return c.label_scale ? (render::kGlyphHeight + 2) * c.label_scale : 0; }

// The cell origin, computed from the documented layout (independently of the class).
void cell(const ContactSheetConfig& c, uint32_t i, uint32_t* x, uint32_t* y) {
  *x = c.margin + (i % c.columns) * (c.tile_width + c.margin);
  *y = c.margin + (i / c.columns) * (c.tile_height + bandOf(c) + c.margin);
}

// A private temporary folder, removed (with the one file the tests write there) when the binary exits.
struct TempDir {
  std::string path;
  ~TempDir() {
    if (path.empty()) return;
    std::remove((path + "/sheet.png").c_str());
    rmdir(path.c_str());
  }
};
std::string tempPath(const char* name) {
  static TempDir dir;
  if (dir.path.empty()) {
    char tmpl[] = "/tmp/contact_sheet_XXXXXX";
    const char* d = mkdtemp(tmpl);
    if (d == nullptr) return std::string("/tmp/") + name;
    dir.path = d;
  }
  return dir.path + "/" + name;
}

TEST(ContactSheet, InitRejectsBadGeometry) {
  ContactSheet s;
  ContactSheetConfig c;
  EXPECT_EQ(s.init(c), fw::Status::Ok);
  EXPECT_EQ(s.canvas().width, 4u * 266 + 5 * 4);
  EXPECT_EQ(s.canvas().height, 3u * (160 + 9) + 4 * 4);
  EXPECT_EQ(s.canvas().pixels.size(), size_t{s.canvas().width} * s.canvas().height * 3);

  auto bad = [&](ContactSheetConfig b, const char* what) {
    ContactSheet t;
    EXPECT_EQ(t.init(b), fw::Status::InvalidArg) << what;
    const uint8_t px[3] = {1, 2, 3};
    EXPECT_EQ(t.add(px, 1, 1, 0, 0), fw::Status::InvalidArg) << what << ": add after a refused init";
  };
  ContactSheetConfig b = c;
  b.columns = 0;
  bad(b, "zero columns");
  b = c, b.rows = 0;
  bad(b, "zero rows");
  b = c, b.tile_width = 0;
  bad(b, "zero tile width");
  b = c, b.tile_height = 0;
  bad(b, "zero tile height");
  b = c, b.columns = 16;  // 16 * 266 + 17 * 4 = 4324 > 4096
  bad(b, "too wide");
  b = c, b.rows = 25;  // 25 * 169 > 4096
  bad(b, "too tall");
  b = c, b.columns = 33, b.rows = 32, b.tile_width = 1, b.tile_height = 1, b.margin = 0, b.label_scale = 0;
  bad(b, "too many tiles");
  b = c, b.label_scale = 9;
  bad(b, "label scale");
  b = c, b.margin = 5000;
  bad(b, "margin");
  b = c, b.tile_width = 0xFFFFFFFFu, b.columns = 0xFFFFFFFFu;
  bad(b, "overflowing sides");
  // The largest sheet is accepted.
  b = c, b.columns = 1, b.rows = 1, b.tile_width = 4096, b.tile_height = 4096, b.margin = 0, b.label_scale = 0;
  EXPECT_EQ(s.init(b), fw::Status::Ok);
  b.tile_width = 4097;
  EXPECT_EQ(s.init(b), fw::Status::InvalidArg);

  // Not initialised: add and write refuse.
  ContactSheet none;
  const uint8_t px[3] = {1, 2, 3};
  EXPECT_EQ(none.add(px, 1, 1, 0, 0), fw::Status::InvalidArg);
  fw::ErrorText err;
  EXPECT_EQ(none.write(tempPath("none.png").c_str(), &err), fw::Status::InvalidArg);
  EXPECT_NE(err.text[0], 0);
}

TEST(ContactSheet, RejectsBadFramesWithoutCountingThem) {
  ContactSheet s;
  ASSERT_EQ(s.init(ContactSheetConfig{}), fw::Status::Ok);
  const uint8_t px[3] = {1, 2, 3};
  EXPECT_EQ(s.add(nullptr, 8, 8, 0, 0), fw::Status::InvalidArg);
  EXPECT_EQ(s.add(px, 0, 1, 0, 0), fw::Status::InvalidArg);
  EXPECT_EQ(s.add(px, 1, 0, 0, 0), fw::Status::InvalidArg);
  EXPECT_EQ(s.add(px, fw::io::kMaxImageSide + 1, 1, 0, 0), fw::Status::InvalidArg);
  EXPECT_EQ(s.offered(), 0u);
  EXPECT_EQ(s.tiles(), 0u);
  EXPECT_EQ(s.add(px, 1, 1, 0, 0), fw::Status::Ok);
  EXPECT_EQ(s.tiles(), 1u);
}

TEST(ContactSheet, SolidFramesFillTheCellsInOrder) {
  ContactSheetConfig c;  // 4 x 3 of 266 x 160, as for 800 x 480 snapshots
  ContactSheet s;
  ASSERT_EQ(s.init(c), fw::Status::Ok);
  const Rgb bg = rgbOf(c.background);
  for (uint32_t i = 0; i < 12; ++i) {
    const Rgb col{uint8_t(20 * i + 5), uint8_t(250 - 20 * i), uint8_t(i * 7)};
    const auto f = solid(800, 480, col);
    ASSERT_EQ(s.add(f.data(), 800, 480, 20 * i, int64_t(i) * 900'000'000), fw::Status::Ok);
    ASSERT_EQ(s.tiles(), i + 1);
  }
  for (uint32_t i = 0; i < 12; ++i) {
    const Rgb col{uint8_t(20 * i + 5), uint8_t(250 - 20 * i), uint8_t(i * 7)};
    uint32_t x, y;
    cell(c, i, &x, &y);
    // 800 x 480 fits 266 x 160 exactly (160 = round(480 * 266 / 800)): no letterbox, solid stays solid.
    for (uint32_t ty = 0; ty < c.tile_height; ty += 1) {
      for (uint32_t tx = 0; tx < c.tile_width; tx += 1) {
        const Rgb p = at(s.canvas(), x + tx, y + ty);
        if (!(p == col)) {
          ADD_FAILURE() << "tile " << i << " pixel " << tx << "," << ty << " is " << p << ", expected " << col;
          return;
        }
      }
    }
    // Margins around the cell are background.
    EXPECT_EQ(at(s.canvas(), x - 1, y), bg) << i;
    EXPECT_EQ(at(s.canvas(), x + c.tile_width, y), bg) << i;
    EXPECT_EQ(at(s.canvas(), x, y - 1), bg) << i;
    EXPECT_EQ(s.tileFrame(i), 20u * i);
    EXPECT_EQ(s.tileTimeNs(i), int64_t(i) * 900'000'000);
  }
  EXPECT_EQ(at(s.canvas(), 0, 0), bg);
  EXPECT_EQ(at(s.canvas(), s.canvas().width - 1, s.canvas().height - 1), bg);
}

TEST(ContactSheet, LetterboxKeepsTheAspectRatio) {
  ContactSheetConfig c;
  ContactSheet s;
  ASSERT_EQ(s.init(c), fw::Status::Ok);
  const Rgb red{200, 10, 10}, lb = rgbOf(c.letterbox);
  const auto square = solid(100, 100, red);
  ASSERT_EQ(s.add(square.data(), 100, 100, 0, 0), fw::Status::Ok);  // upscaled to 160 x 160, centred: x 53..212
  uint32_t x, y;
  cell(c, 0, &x, &y);
  EXPECT_EQ(at(s.canvas(), x + 52, y + 80), lb);
  EXPECT_EQ(at(s.canvas(), x + 53, y + 80), red);
  EXPECT_EQ(at(s.canvas(), x + 53, y), red);
  EXPECT_EQ(at(s.canvas(), x + 212, y + 159), red);
  EXPECT_EQ(at(s.canvas(), x + 213, y + 80), lb);
  EXPECT_EQ(at(s.canvas(), x, y), lb);
  // A tall frame (100 x 400): 40 x 160, pillarboxed at x 113..152; a wide one (800 x 100): 266 x 33, y 63..95.
  const auto tall = solid(100, 400, red);
  ASSERT_EQ(s.add(tall.data(), 100, 400, 1, 0), fw::Status::Ok);
  cell(c, 1, &x, &y);
  EXPECT_EQ(at(s.canvas(), x + 112, y + 10), lb);
  EXPECT_EQ(at(s.canvas(), x + 113, y + 10), red);
  EXPECT_EQ(at(s.canvas(), x + 152, y + 10), red);
  EXPECT_EQ(at(s.canvas(), x + 153, y + 10), lb);
  const auto wide = solid(800, 100, red);
  ASSERT_EQ(s.add(wide.data(), 800, 100, 2, 0), fw::Status::Ok);
  cell(c, 2, &x, &y);
  EXPECT_EQ(at(s.canvas(), x + 5, y + 62), lb);
  EXPECT_EQ(at(s.canvas(), x + 5, y + 63), red);
  EXPECT_EQ(at(s.canvas(), x + 265, y + 95), red);
  EXPECT_EQ(at(s.canvas(), x + 5, y + 96), lb);
}

// Reference: exact area average in double precision, with the class's fitted size.
std::vector<double> referenceAverage(const std::vector<uint8_t>& src, uint32_t sw, uint32_t sh, uint32_t dw,
                                     uint32_t dh) {
  std::vector<double> out(size_t{dw} * dh * 3, 0.0);
  const double fx = double(sw) / dw, fy = double(sh) / dh;
  for (uint32_t y = 0; y < dh; ++y) {
    for (uint32_t x = 0; x < dw; ++x) {
      const double xa = x * fx, xb = (x + 1) * fx, ya = y * fy, yb = (y + 1) * fy;
      double acc[3] = {0, 0, 0}, wsum = 0;
      for (uint32_t sy = uint32_t(ya); sy < sh && sy < yb; ++sy) {
        const double wy = std::fmin(yb, sy + 1.0) - std::fmax(ya, double(sy));
        for (uint32_t sx = uint32_t(xa); sx < sw && sx < xb; ++sx) {
          const double wx = std::fmin(xb, sx + 1.0) - std::fmax(xa, double(sx));
          if (wx <= 0 || wy <= 0) continue;
          for (int ch = 0; ch < 3; ++ch) acc[ch] += wx * wy * src[(size_t{sy} * sw + sx) * 3 + ch];
          wsum += wx * wy;
        }
      }
      for (int ch = 0; ch < 3; ++ch) out[(size_t{y} * dw + x) * 3 + ch] = acc[ch] / wsum;
    }
  }
  return out;
}

TEST(ContactSheet, DownscaleIsAnAreaAverage) {
  // Exact 2:1: every thumbnail pixel is the rounded mean of a 2 x 2 block.
  ContactSheetConfig c;
  c.columns = 2, c.rows = 2, c.tile_width = 8, c.tile_height = 4, c.margin = 1, c.label_scale = 0;
  ContactSheet s;
  ASSERT_EQ(s.init(c), fw::Status::Ok);
  std::vector<uint8_t> f(16 * 8 * 3);
  for (uint32_t i = 0; i < f.size(); ++i) f[i] = uint8_t((i * 37 + (i / 48) * 11) % 256);
  ASSERT_EQ(s.add(f.data(), 16, 8, 0, 0), fw::Status::Ok);
  uint32_t x0, y0;
  cell(c, 0, &x0, &y0);
  for (uint32_t y = 0; y < 4; ++y) {
    for (uint32_t x = 0; x < 8; ++x) {
      for (int ch = 0; ch < 3; ++ch) {
        auto p = [&](uint32_t sx, uint32_t sy) { return uint32_t(f[(sy * 16 + sx) * 3 + ch]); };
        const uint32_t sum = p(2 * x, 2 * y) + p(2 * x + 1, 2 * y) + p(2 * x, 2 * y + 1) + p(2 * x + 1, 2 * y + 1);
        const uint8_t got = s.canvas().pixels[((y0 + y) * s.canvas().width + x0 + x) * 3 + ch];
        EXPECT_EQ(got, (sum + 2) / 4) << x << "," << y << " ch " << ch;
      }
    }
  }

  // Fractional 3:2 coverage: 3 x 2 source columns {0, 90, 255} into 2 x 1 (sic: 2 x round(2/3*2)=1 rows ->
  // the 2 x 4 tile keeps the aspect: 2 x 1), weights 2:1 and 1:2.
  ContactSheetConfig c2 = c;
  c2.tile_width = 2, c2.tile_height = 4;
  ContactSheet s2;
  ASSERT_EQ(s2.init(c2), fw::Status::Ok);
  const uint8_t three[3 * 1 * 3] = {0, 0, 0, 90, 90, 90, 255, 255, 255};
  ASSERT_EQ(s2.add(three, 3, 1, 0, 0), fw::Status::Ok);
  cell(c2, 0, &x0, &y0);
  // 3 x 1 into 2 x 4: 2 x round(1 * 2 / 3) = 2 x 1, centred at row (4 - 1) / 2 = 1.
  EXPECT_EQ(at(s2.canvas(), x0 + 0, y0 + 1).r, (2 * 0 + 90 + 1) / 3);    // 30
  EXPECT_EQ(at(s2.canvas(), x0 + 1, y0 + 1).r, (90 + 2 * 255 + 1) / 3);  // 200
  EXPECT_EQ(at(s2.canvas(), x0 + 0, y0 + 0), rgbOf(c2.letterbox));

  // A two-way gradient at the snapshot size (800 x 480 -> 266 x 160, a non-integer 3.0075:1 / 3:1) against
  // the double-precision reference: within 1 everywhere (rounding of exact .5 values aside, equal).
  ContactSheetConfig c3;
  ContactSheet s3;
  ASSERT_EQ(s3.init(c3), fw::Status::Ok);
  std::vector<uint8_t> g(800 * 480 * 3);
  for (uint32_t y = 0; y < 480; ++y) {
    for (uint32_t x = 0; x < 800; ++x) {
      uint8_t* p = &g[(y * 800 + x) * 3];
      p[0] = uint8_t(x * 255 / 799);
      p[1] = uint8_t(y * 255 / 479);
      p[2] = uint8_t(((x / 7) ^ (y / 5)) * 13);  // high-frequency detail
    }
  }
  ASSERT_EQ(s3.add(g.data(), 800, 480, 0, 0), fw::Status::Ok);
  const auto ref = referenceAverage(g, 800, 480, 266, 160);
  cell(c3, 0, &x0, &y0);
  int worst = 0;
  for (uint32_t y = 0; y < 160; ++y) {
    for (uint32_t x = 0; x < 266; ++x) {
      for (int ch = 0; ch < 3; ++ch) {
        const int got = s3.canvas().pixels[((y0 + y) * s3.canvas().width + x0 + x) * 3 + ch];
        const int d = std::abs(got - int(std::lround(ref[(y * 266 + x) * 3 + ch])));
        worst = d > worst ? d : worst;
      }
    }
  }
  EXPECT_LE(worst, 1);
  // The red ramp runs from 0 to 255 across the thumbnail, monotonically.
  EXPECT_LE(at(s3.canvas(), x0, y0 + 80).r, 2);
  EXPECT_GE(at(s3.canvas(), x0 + 265, y0 + 80).r, 253);
  for (uint32_t x = 1; x < 266; ++x)
    EXPECT_GE(at(s3.canvas(), x0 + x, y0 + 10).r, at(s3.canvas(), x0 + x - 1, y0 + 10).r);
}

// The label's expected pixels: text drawn at (x0 + px, band + px), advance 6 * px.
void expectLabel(const ContactSheet& s, const ContactSheetConfig& c, uint32_t i, const char* text) {
  static constexpr uint8_t kHash[7] = {0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A};
  uint32_t x0, y0;
  cell(c, i, &x0, &y0);
  const uint32_t px = c.label_scale, by = y0 + c.tile_height;
  const Rgb fg = rgbOf(c.label), bg = rgbOf(c.background);
  uint32_t lit = 0;
  for (uint32_t k = 0; text[k] != 0; ++k) {
    const uint8_t* g = text[k] == '#' ? kHash : render::glyph(text[k]);
    for (uint32_t row = 0; row < 7; ++row) {
      for (uint32_t bit = 0; bit < 5; ++bit) {
        const bool on = (g[row] & (0x10 >> bit)) != 0;
        for (uint32_t dy = 0; dy < px; ++dy) {
          for (uint32_t dx = 0; dx < px; ++dx) {
            const uint32_t x = x0 + px + k * 6 * px + bit * px + dx, y = by + px + row * px + dy;
            const Rgb got = at(s.canvas(), x, y);
            EXPECT_EQ(got, on ? fg : bg) << "'" << text[k] << "' of \"" << text << "\" row " << row << " bit " << bit;
            lit += on;
          }
        }
      }
    }
    // The column between glyphs is background.
    EXPECT_EQ(at(s.canvas(), x0 + px + k * 6 * px + 5 * px, by + px), bg);
  }
  EXPECT_GT(lit, 0u);
  // The band's first and last rows are background across the whole cell.
  for (uint32_t x = 0; x < c.tile_width; ++x) {
    EXPECT_EQ(at(s.canvas(), x0 + x, by), bg);
    EXPECT_EQ(at(s.canvas(), x0 + x, by + bandOf(c) - 1), bg);
  }
}

TEST(ContactSheet, LabelsShowFrameAndTime) {
  ContactSheetConfig c;
  ContactSheet s;
  ASSERT_EQ(s.init(c), fw::Status::Ok);
  const auto f = solid(800, 480, {0, 0, 255});
  ASSERT_EQ(s.add(f.data(), 800, 480, 0, 3'000'000'000), fw::Status::Ok);  // t0 = 3.0 s
  ASSERT_EQ(s.add(f.data(), 800, 480, 240, 3'000'000'000 + 10'800'000'000), fw::Status::Ok);
  ASSERT_EQ(s.add(f.data(), 800, 480, 1234567, 3'000'000'000 + 99'949'999'999), fw::Status::Ok);  // rounds down
  ASSERT_EQ(s.add(f.data(), 800, 480, 7, 3'000'000'000 - 1'250'000'000), fw::Status::Ok);         // before t0
  expectLabel(s, c, 0, "#0 0.0s");
  expectLabel(s, c, 1, "#240 10.8s");
  expectLabel(s, c, 2, "#1234567 99.9s");
  expectLabel(s, c, 3, "#7 -1.3s");

  // Absolute times and a larger font.
  ContactSheetConfig c2;
  c2.time_from_first = false;
  c2.label_scale = 2;
  c2.label[0] = 255, c2.label[1] = 255, c2.label[2] = 0;
  ContactSheet s2;
  ASSERT_EQ(s2.init(c2), fw::Status::Ok);
  ASSERT_EQ(s2.add(f.data(), 800, 480, 240, 10'849'999'999), fw::Status::Ok);
  expectLabel(s2, c2, 0, "#240 10.8s");

  // No labels: no band, the next row of cells follows the thumbnail and margin directly.
  ContactSheetConfig c3;
  c3.label_scale = 0;
  ContactSheet s3;
  ASSERT_EQ(s3.init(c3), fw::Status::Ok);
  EXPECT_EQ(s3.canvas().height, 3u * 160 + 4 * 4);
}

TEST(ContactSheet, LabelsAreClippedToTheCell) {
  ContactSheetConfig c;
  c.columns = 3, c.rows = 1, c.tile_width = 20, c.tile_height = 12, c.margin = 2;
  ContactSheet s;
  ASSERT_EQ(s.init(c), fw::Status::Ok);
  const auto f = solid(40, 24, {9, 9, 9});
  for (int i = 0; i < 3; ++i) ASSERT_EQ(s.add(f.data(), 40, 24, 123456789, 0), fw::Status::Ok);
  // Whole glyphs only: 1 + 6k + 5 <= 20 -> 3 glyphs ("#12"); every margin column stays background.
  const Rgb bg = rgbOf(c.background), fg = rgbOf(c.label);
  for (uint32_t y = 0; y < s.canvas().height; ++y) {
    for (uint32_t i = 0; i <= 3; ++i) {
      const uint32_t mx = i * (c.tile_width + c.margin);
      EXPECT_EQ(at(s.canvas(), mx, y), bg);
      EXPECT_EQ(at(s.canvas(), mx + 1, y), bg);
    }
  }
  uint32_t x0, y0;
  cell(c, 0, &x0, &y0);
  uint32_t lit_fourth = 0;
  for (uint32_t y = 0; y < 7; ++y)
    for (uint32_t x = 19; x < 20; ++x) lit_fourth += at(s.canvas(), x0 + x, y0 + c.tile_height + 1 + y) == fg;
  EXPECT_EQ(lit_fourth, 0u) << "no part of a fourth glyph";
  expectLabel(s, c, 0, "#12");
}

// A tiny frame whose colour encodes its call index, and the tile colour expected for it.
Rgb codeColour(uint64_t k) { return {uint8_t(k & 0xFF), uint8_t((k >> 8) & 0xFF), 77}; }

TEST(ContactSheet, StrideRepackKeepsTheWholeRunInOrder) {
  for (uint32_t cols : {1u, 2u, 3u, 5u, 4u}) {
    for (uint32_t rows : {1u, 3u}) {
      ContactSheetConfig c;
      c.columns = cols, c.rows = rows, c.tile_width = 16, c.tile_height = 8, c.margin = 2;
      ContactSheet s;
      ASSERT_EQ(s.init(c), fw::Status::Ok);
      const uint32_t cap = cols * rows;
      for (uint64_t k = 0; k < 1000; ++k) {
        const Rgb col = codeColour(k);
        const auto f = solid(4, 2, col);
        ASSERT_EQ(s.add(f.data(), 4, 2, 10 * k, int64_t(k) * 45'000'000), fw::Status::Ok);
        const uint32_t n = s.tiles();
        ASSERT_GE(n, 1u);
        ASSERT_LE(n, cap);
        if (cap > 1 && k + 1 >= cap) {
          ASSERT_GE(n, (cap + 1) / 2) << cap << " at call " << k;
        }
        // First frame kept, then every stride-th call, in order, and the newest within one stride.
        for (uint32_t i = 0; i < n; ++i) ASSERT_EQ(s.tileFrame(i), 10 * i * s.stride()) << cap << " tile " << i;
        if (cap > 1) {
          ASSERT_GT(s.tileFrame(n - 1) / 10 + s.stride(), k) << cap << " at call " << k;
        }
      }
      if (cap > 1) {
        // The newest tile is within one stride of the end and at least one stride from the start: past half.
        EXPECT_GE(s.tileFrame(s.tiles() - 1) / 10, 500u) << "the sheet spans the run";
      } else {
        EXPECT_EQ(s.tiles(), 1u);
      }
      // The pixels moved with their records: each tile shows its own frame's colour.
      for (uint32_t i = 0; i < s.tiles(); ++i) {
        uint32_t x, y;
        cell(c, i, &x, &y);
        EXPECT_EQ(at(s.canvas(), x + 8, y + 4), codeColour(s.tileFrame(i) / 10)) << cap << " tile " << i;
      }
      // The canvas equals a fresh sheet given only the kept frames (labels and emptied cells included).
      ContactSheet fresh;
      ASSERT_EQ(fresh.init(c), fw::Status::Ok);
      for (uint32_t i = 0; i < s.tiles(); ++i) {
        const uint64_t k = s.tileFrame(i) / 10;
        const auto f = solid(4, 2, codeColour(k));
        ASSERT_EQ(fresh.add(f.data(), 4, 2, 10 * k, int64_t(k) * 45'000'000), fw::Status::Ok);
      }
      ASSERT_EQ(fresh.tiles(), s.tiles());
      EXPECT_TRUE(fresh.canvas().pixels == s.canvas().pixels) << cols << "x" << rows;
    }
  }
}

TEST(ContactSheet, StrideScheduleForTwelveCells) {
  ContactSheet s;
  ASSERT_EQ(s.init(ContactSheetConfig{}), fw::Status::Ok);
  const auto f = solid(80, 48, {1, 2, 3});
  for (uint64_t k = 0; k < 100; ++k) ASSERT_EQ(s.add(f.data(), 80, 48, k, 0), fw::Status::Ok);
  // 12 cells: full at 12 calls (stride 1), then 24 (2), 48 (4), 96 (8): at call 96 stride 16 from 0 to 96.
  EXPECT_EQ(s.stride(), 16u);
  ASSERT_EQ(s.tiles(), 7u);
  for (uint32_t i = 0; i < 7; ++i) EXPECT_EQ(s.tileFrame(i), 16u * i);
  EXPECT_EQ(s.offered(), 100u);
}

TEST(ContactSheet, AddMakesNoAllocation) {
  // The instrument works (stored through volatiles: with the counter in its own object file the compiler
  // could otherwise optimise the malloc/free and new/delete pairs away).
  alloc_counter::arm();
  void* volatile p = std::malloc(32);
  int* volatile q = new int(1);
  alloc_counter::disarm();
  std::free(p);
  delete q;
  ASSERT_EQ(alloc_counter::count(), 2u);

  ContactSheet s;
  ASSERT_EQ(s.init(ContactSheetConfig{}), fw::Status::Ok);
  std::vector<uint8_t> frames[3] = {solid(800, 480, {255, 0, 0}), solid(800, 480, {0, 255, 0}),
                                    solid(640, 640, {0, 0, 255})};
  alloc_counter::arm();
  // 200 calls: fills the grid, re-packs five times (strides 2 .. 32), labels with growing frame numbers and times.
  for (uint64_t k = 0; k < 200; ++k) {
    const auto& f = frames[k % 3];
    const uint32_t w = k % 3 == 2 ? 640 : 800, h = k % 3 == 2 ? 640 : 480;
    if (s.add(f.data(), w, h, 10 * k, int64_t(k) * 450'000'000) != fw::Status::Ok) break;
  }
  alloc_counter::disarm();
  EXPECT_EQ(alloc_counter::count(), 0u);
  EXPECT_EQ(s.offered(), 200u);
  EXPECT_EQ(s.stride(), 32u);
}

TEST(ContactSheet, WriteGivesAReadablePng) {
  ContactSheetConfig c;
  ContactSheet s;
  ASSERT_EQ(s.init(c), fw::Status::Ok);
  fw::ErrorText err;
  const std::string path = tempPath("sheet.png");
  EXPECT_EQ(s.write(path.c_str(), &err), fw::Status::NotReady);
  EXPECT_NE(std::strstr(err.text, "no frames"), nullptr) << err.text;

  for (uint32_t i = 0; i < 5; ++i) {
    const auto f = solid(800, 480, {uint8_t(40 * i), 100, uint8_t(255 - 40 * i)});
    ASSERT_EQ(s.add(f.data(), 800, 480, 60 * i, int64_t(i) * 2'700'000'000), fw::Status::Ok);
  }
  err = {};
  ASSERT_EQ(s.write(path.c_str(), &err), fw::Status::Ok) << err.text;

  // Signature and IHDR by hand.
  std::vector<uint8_t> bytes;
  ASSERT_EQ(fw::io::readFileBytes(path.c_str(), &bytes, &err), fw::Status::Ok) << err.text;
  ASSERT_GE(bytes.size(), 33u);
  static constexpr uint8_t kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  EXPECT_EQ(std::memcmp(bytes.data(), kSig, 8), 0);
  EXPECT_EQ(std::memcmp(bytes.data() + 12, "IHDR", 4), 0);
  auto be32 = [&](size_t o) {
    return uint32_t(bytes[o]) << 24 | uint32_t(bytes[o + 1]) << 16 | uint32_t(bytes[o + 2]) << 8 | bytes[o + 3];
  };
  // Two rows of cells in use (5 tiles, 4 columns): cropped to 4 + 2 * (160 + 9 + 4) = 350 rows.
  const uint32_t want_h = c.margin + 2 * (c.tile_height + bandOf(c) + c.margin);
  EXPECT_EQ(be32(16), s.canvas().width);
  EXPECT_EQ(be32(20), want_h);
  EXPECT_EQ(bytes[24], 8);  // bit depth
  EXPECT_EQ(bytes[25], 2);  // colour type: RGB

  // fw::io's PNG reader is greyscale-only by design (Unsupported for colour): decode with libspng directly.
  fw::io::Image16 grey;
  EXPECT_EQ(fw::io::readPng(path.c_str(), &grey, &err), fw::Status::Unsupported);
  uint32_t w = 0, h = 0;
  std::vector<uint8_t> rgb;
  std::string why;
  ASSERT_TRUE(rtest::readPngRgb(path, &w, &h, &rgb, &why)) << why;
  ASSERT_EQ(w, s.canvas().width);
  ASSERT_EQ(h, want_h);
  ASSERT_EQ(rgb.size(), size_t{w} * h * 3);
  EXPECT_TRUE(std::equal(rgb.begin(), rgb.end(), s.canvas().pixels.begin())) << "the PNG is the canvas' top rows";

  // A full grid writes the whole canvas.
  for (uint32_t i = 5; i < 12; ++i) {
    const auto f = solid(8, 8, {1, 1, 1});
    ASSERT_EQ(s.add(f.data(), 8, 8, 60 * i, 0), fw::Status::Ok);
  }
  ASSERT_EQ(s.write(path.c_str(), &err), fw::Status::Ok) << err.text;
  ASSERT_TRUE(rtest::readPngRgb(path, &w, &h, &rgb, &why)) << why;
  EXPECT_EQ(h, s.canvas().height);
  EXPECT_TRUE(rgb == s.canvas().pixels);

  // An unwritable path: IoError naming it.
  err = {};
  const std::string bad = tempPath("no/such/dir/sheet.png");
  EXPECT_EQ(s.write(bad.c_str(), &err), fw::Status::IoError);
  EXPECT_NE(std::strstr(err.text, "no/such/dir"), nullptr) << err.text;
}

}  // namespace
