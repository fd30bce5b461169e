// Tests of fw::io: LZF, PCD (all three encodings, PCL's own bun0.pcd), PGM, PNG, depth-image sniffing,
// and a fuzz-style robustness pass (truncations and deterministic byte mutations of valid files: every
// reader must return an error with a message or a consistent result, never crash; run under ASan/UBSan).
//
// Suites are named Io* so that `ctest -R Io` selects them (and IoLzf / IoPcd / IoPgm / IoPng / IoDepth /
// IoFuzz select one part).

#include <gtest/gtest.h>
#include <spng.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <dirent.h>
#include <string>
#include <vector>

#include "firmware/io/depth_image.hpp"
#include "firmware/io/lzf.hpp"
#include "firmware/io/pcd.hpp"
#include "firmware/io/pgm.hpp"
#include "firmware/io/png.hpp"

using fw::Status;
using namespace fw::io;

namespace {

// Deterministic PRNG (splitmix64), identical on every architecture.
struct Rng {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  uint32_t below(uint32_t n) { return static_cast<uint32_t>(next() % n); }
  float unit() { return static_cast<float>(next() >> 40) / static_cast<float>(1 << 24); }
};

std::string dataPath(const char* rel) { return std::string(BACKREACH_DATA_DIR) + rel; }
bool exists(const std::string& p) { return access(p.c_str(), R_OK) == 0; }

#define SKIP_IF_MISSING(path)                                                      \
  do {                                                                             \
    if (!exists(path)) {                                                           \
      GTEST_SKIP() << "shared test data not found: " << (path)                     \
                   << " (set -DBACKREACH_DATA_DIR=... to the shared/data folder)"; \
    }                                                                              \
  } while (0)

std::string tempPath(const char* name) {
  return testing::TempDir() + "backreach_test_io_" + std::to_string(getpid()) + "_" + name;
}

std::vector<uint8_t> bytesOf(const std::string& s) { return std::vector<uint8_t>(s.begin(), s.end()); }

template <typename T>
void appendRaw(std::vector<uint8_t>* out, T v) {
  uint8_t b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out->insert(out->end(), b, b + sizeof(T));
}

bool sameBits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// ------------------------------------------------------------------------------------------------ LZF

std::vector<uint8_t> lzfRoundTrip(const std::vector<uint8_t>& in, std::size_t* compressed_size) {
  std::vector<uint8_t> packed(lzfMaxCompressedSize(in.size()));
  const fw::Result<std::size_t> c = lzfCompress(in.data(), in.size(), packed.data(), packed.size());
  EXPECT_TRUE(c.ok());
  if (!c.ok()) return {};
  *compressed_size = c.value();
  std::vector<uint8_t> out(in.size());
  fw::ErrorText err;
  const fw::Result<std::size_t> d = lzfDecompress(packed.data(), c.value(), out.data(), out.size(), &err);
  EXPECT_TRUE(d.ok()) << err.text;
  if (!d.ok()) return {};
  EXPECT_EQ(d.value(), in.size());
  out.resize(d.value());
  return out;
}

TEST(IoLzf, RoundTripRandom) {
  Rng rng{1};
  for (const std::size_t n : {0u, 1u, 2u, 3u, 4u, 31u, 32u, 33u, 64u, 1000u, 100000u}) {
    std::vector<uint8_t> in(n);
    for (auto& b : in) b = static_cast<uint8_t>(rng.next());
    std::size_t c = 0;
    EXPECT_EQ(lzfRoundTrip(in, &c), in) << "size " << n;
    EXPECT_LE(c, lzfMaxCompressedSize(n));
  }
}

TEST(IoLzf, RoundTripRepetitive) {
  std::vector<uint8_t> zeros(100000, 0);
  std::size_t c = 0;
  EXPECT_EQ(lzfRoundTrip(zeros, &c), zeros);
  EXPECT_LT(c, zeros.size() / 50);  // long runs use 264-byte back-references

  std::vector<uint8_t> pattern(50000);
  for (std::size_t i = 0; i < pattern.size(); ++i) pattern[i] = static_cast<uint8_t>("backreach"[i % 9]);
  EXPECT_EQ(lzfRoundTrip(pattern, &c), pattern);
  EXPECT_LT(c, pattern.size() / 20);

  // Matches at the largest offset (8192) and just beyond it, mixed with noise.
  Rng rng{2};
  std::vector<uint8_t> block(8192);
  for (auto& b : block) b = static_cast<uint8_t>(rng.next());
  std::vector<uint8_t> mixed = block;
  mixed.insert(mixed.end(), block.begin(), block.end());
  mixed.push_back(7);
  mixed.insert(mixed.end(), block.begin(), block.end());
  for (int i = 0; i < 5000; ++i) mixed.push_back(static_cast<uint8_t>(rng.below(4)));
  EXPECT_EQ(lzfRoundTrip(mixed, &c), mixed);
  EXPECT_LT(c, mixed.size() * 3 / 4);
}

TEST(IoLzf, DecodesLiblzfStream) {
  // Literal "abc", a short back-reference (len 6, 3 back), a long one (len 20, extra length byte).
  const std::vector<uint8_t> stream = {0x02, 'a', 'b', 'c', 0x80, 0x02, 0xE0, 11, 0x02};
  std::vector<uint8_t> out(64);
  const fw::Result<std::size_t> d = lzfDecompress(stream.data(), stream.size(), out.data(), out.size());
  ASSERT_TRUE(d.ok());
  std::string expect = "abc";
  for (int i = 0; i < 26; ++i) expect += "abc"[i % 3];
  EXPECT_EQ(std::string(out.begin(), out.begin() + static_cast<long>(d.value())), expect);
}

TEST(IoLzf, DecodesStreamFromDebianLiblzf) {
  // Made by liblzf 3.6 (Debian liblzf1) lzf_compress; our decoder must reproduce the input exactly.
  const char* text =
      "backreach backreach backreach! x y z x y z x y z 0000000000000000000000000000000000000000000000 end";
  const std::vector<uint8_t> stream = {0x0a, 0x62, 0x61, 0x63, 0x6b, 0x72, 0x65, 0x61, 0x63, 0x68, 0x20, 0x62,
                                       0xe0, 0x09, 0x09, 0x06, 0x21, 0x20, 0x78, 0x20, 0x79, 0x20, 0x7a, 0xe0,
                                       0x04, 0x05, 0x00, 0x30, 0xe0, 0x24, 0x00, 0x03, 0x20, 0x65, 0x6e, 0x64};
  std::vector<uint8_t> out(std::strlen(text));
  fw::ErrorText err;
  const fw::Result<std::size_t> d = lzfDecompress(stream.data(), stream.size(), out.data(), out.size(), &err);
  ASSERT_TRUE(d.ok()) << err.text;
  EXPECT_EQ(std::string(out.begin(), out.begin() + static_cast<long>(d.value())), text);
}

TEST(IoLzf, RejectsMalformed) {
  std::vector<uint8_t> out(16);
  fw::ErrorText err;
  // Back-reference before the start of the output.
  const std::vector<uint8_t> before = {0x20, 0x00};
  fw::Result<std::size_t> d = lzfDecompress(before.data(), before.size(), out.data(), out.size(), &err);
  EXPECT_EQ(d.status(), Status::BadData);
  EXPECT_NE(std::strstr(err.text, "back-reference"), nullptr) << err.text;
  const std::vector<uint8_t> too_far = {0x01, 'a', 'b', 0x20, 0x05};  // 6 back, 2 written
  EXPECT_EQ(lzfDecompress(too_far.data(), too_far.size(), out.data(), out.size(), &err).status(), Status::BadData);
  // Output overflow: literal run and back-reference.
  const std::vector<uint8_t> lit = {0x03, 'a', 'b', 'c', 'd'};
  EXPECT_EQ(lzfDecompress(lit.data(), lit.size(), out.data(), 3, &err).status(), Status::NoSpace);
  const std::vector<uint8_t> ref = {0x00, 'a', 0xE0, 200, 0x00};
  EXPECT_EQ(lzfDecompress(ref.data(), ref.size(), out.data(), out.size(), &err).status(), Status::NoSpace);
  // Truncated streams.
  using Bytes = std::vector<uint8_t>;
  for (const Bytes& t : {
           Bytes{0x05,  'a'},
           Bytes{    0x00,       'a',    0x20},
           Bytes{ 0x00,   'a',     0xE0},
           Bytes{ 0x00, 'a',      0xE0, 1}
  }) {
    EXPECT_EQ(lzfDecompress(t.data(), t.size(), out.data(), out.size(), &err).status(), Status::BadData);
  }
  // Compressing into a buffer that is too small.
  std::vector<uint8_t> in(100);
  for (std::size_t i = 0; i < in.size(); ++i) in[i] = static_cast<uint8_t>(i * 37);
  EXPECT_EQ(lzfCompress(in.data(), in.size(), out.data(), out.size()).status(), Status::NoSpace);
}

TEST(IoLzf, RandomStreamsNeverOverrun) {
  Rng rng{3};
  for (int iter = 0; iter < 3000; ++iter) {
    std::vector<uint8_t> in(1 + rng.below(64));
    for (auto& b : in) b = static_cast<uint8_t>(rng.next());
    std::vector<uint8_t> out(rng.below(200));
    const fw::Result<std::size_t> d = lzfDecompress(in.data(), in.size(), out.data(), out.size());
    if (d.ok()) {
      EXPECT_LE(d.value(), out.size());
    }
  }
}

// ------------------------------------------------------------------------------------------------ PCD

PointCloud randomCloud(uint32_t width, uint32_t height, uint64_t seed, bool with_nan) {
  Rng rng{seed};
  PointCloud c;
  c.width = width;
  c.height = height;
  for (uint32_t i = 0; i < width * height; ++i) {
    hal::Vec3 p{rng.unit() - 0.5f, rng.unit() * 2.0f, 0.3f + rng.unit()};
    if (i % 7 == 0) p = {0.001f * static_cast<float>(i % 13), 0.25f, 1.0f};  // repeats: exercises LZF matches
    if (with_nan && i % 5 == 3) p = {NAN, NAN, NAN};
    c.points.push_back(p);
  }
  return c;
}

void expectSameCloud(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.points.size(), b.points.size());
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    const hal::Vec3 p = a.points[i], q = b.points[i];
    if (std::isnan(p.x)) {
      EXPECT_TRUE(std::isnan(q.x) && std::isnan(q.y) && std::isnan(q.z)) << i;
    } else {
      EXPECT_TRUE(sameBits(p.x, q.x) && sameBits(p.y, q.y) && sameBits(p.z, q.z)) << "point " << i;
    }
  }
}

TEST(IoPcd, ReadsPclBun0) {
  const std::string path = dataPath("/pcl/bun0.pcd");
  SKIP_IF_MISSING(path);
  PointCloud c;
  fw::ErrorText err;
  ASSERT_EQ(readPcd(path.c_str(), &c, &err), Status::Ok) << err.text;
  ASSERT_EQ(c.points.size(), 397u);
  EXPECT_EQ(c.width, 397u);
  EXPECT_EQ(c.height, 1u);
  EXPECT_EQ(c.non_finite, 0u);
  // The points PCL's test_filters.cpp asserts (StatisticalOutlierRemoval: last inlier / last outlier).
  EXPECT_NEAR(c.points[390].x, -0.034667, 1e-6);
  EXPECT_NEAR(c.points[390].y, 0.15131, 1e-6);
  EXPECT_NEAR(c.points[390].z, -0.00071029, 1e-6);
  EXPECT_NEAR(c.points[396].x, -0.07793, 1e-6);
  EXPECT_NEAR(c.points[396].y, 0.17516, 1e-6);
  EXPECT_NEAR(c.points[396].z, -0.0444, 1e-6);
  // First point, as parsed as float (same as PCL's istream >> float).
  EXPECT_EQ(c.points[0].x, 0.0054215998f);
  EXPECT_EQ(c.points[0].y, 0.11349f);
  EXPECT_EQ(c.points[0].z, 0.040748999f);
}

TEST(IoPcd, Bun0RoundTripsInAllEncodings) {
  const std::string path = dataPath("/pcl/bun0.pcd");
  SKIP_IF_MISSING(path);
  PointCloud c;
  fw::ErrorText err;
  ASSERT_EQ(readPcd(path.c_str(), &c, &err), Status::Ok) << err.text;
  for (const PcdEncoding e : {PcdEncoding::Ascii, PcdEncoding::Binary, PcdEncoding::BinaryCompressed}) {
    const std::string out = tempPath("bun0_rt.pcd");
    ASSERT_EQ(writePcd(out.c_str(), c, e, &err), Status::Ok) << err.text;
    PointCloud back;
    ASSERT_EQ(readPcd(out.c_str(), &back, &err), Status::Ok) << pcdEncodingName(e) << ": " << err.text;
    expectSameCloud(c, back);
    std::remove(out.c_str());
  }
}

TEST(IoPcd, OrganizedWithNanRoundTrips) {
  const PointCloud c = randomCloud(40, 30, 11, true);
  for (const PcdEncoding e : {PcdEncoding::Ascii, PcdEncoding::Binary, PcdEncoding::BinaryCompressed}) {
    std::vector<uint8_t> bytes;
    fw::ErrorText err;
    ASSERT_EQ(encodePcd(c, e, &bytes, &err), Status::Ok) << err.text;
    PointCloud back;
    ASSERT_EQ(decodePcd(bytes.data(), bytes.size(), "mem.pcd", {}, &back, &err), Status::Ok)
        << pcdEncodingName(e) << ": " << err.text;
    expectSameCloud(c, back);
    EXPECT_EQ(back.non_finite, 240u);

    PointCloud dense;
    ASSERT_EQ(decodePcd(bytes.data(), bytes.size(), "mem.pcd", {.skip_non_finite = true}, &dense, &err), Status::Ok);
    EXPECT_EQ(dense.points.size(), 1200u - 240u);
    EXPECT_EQ(dense.width, 960u);
    EXPECT_EQ(dense.height, 1u);
    EXPECT_EQ(dense.non_finite, 240u);
  }
}

TEST(IoPcd, CompressedIsPclFieldMajorLayout) {
  PointCloud c;
  c.points = {
      {1, 2, 3},
      {4, 5, 6}
  };
  std::vector<uint8_t> bytes;
  fw::ErrorText err;
  ASSERT_EQ(encodePcd(c, PcdEncoding::BinaryCompressed, &bytes, &err), Status::Ok);
  const std::string text(bytes.begin(), bytes.end());
  const std::size_t data = text.find("DATA binary_compressed\n");
  ASSERT_NE(data, std::string::npos);
  EXPECT_EQ(text.find("WIDTH 2\nHEIGHT 1\n"), text.find("WIDTH"));
  const std::size_t at = data + std::strlen("DATA binary_compressed\n");
  uint32_t csize = 0, usize = 0;
  std::memcpy(&csize, &bytes[at], 4);
  std::memcpy(&usize, &bytes[at + 4], 4);
  EXPECT_EQ(usize, 24u);
  ASSERT_EQ(at + 8 + csize, bytes.size());
  std::vector<uint8_t> raw(usize);
  ASSERT_TRUE(lzfDecompress(&bytes[at + 8], csize, raw.data(), raw.size()).ok());
  float f[6];
  std::memcpy(f, raw.data(), sizeof f);
  EXPECT_EQ(f[0], 1);  // x0
  EXPECT_EQ(f[1], 4);  // x1
  EXPECT_EQ(f[2], 2);  // y0
  EXPECT_EQ(f[5], 6);  // z1
}

TEST(IoPcd, EmptyCloudRoundTrips) {
  for (const PcdEncoding e : {PcdEncoding::Ascii, PcdEncoding::Binary, PcdEncoding::BinaryCompressed}) {
    std::vector<uint8_t> bytes;
    fw::ErrorText err;
    ASSERT_EQ(encodePcd(PointCloud{}, e, &bytes, &err), Status::Ok);
    PointCloud back;
    ASSERT_EQ(decodePcd(bytes.data(), bytes.size(), "empty.pcd", {}, &back, &err), Status::Ok) << err.text;
    EXPECT_TRUE(back.points.empty());
    EXPECT_EQ(back.width, 0u);
    EXPECT_EQ(back.height, 0u);
  }
}

// An empty cloud read from a file keeps the shape the file gave it (WIDTH 0 x HEIGHT 0, 0 x 1, 0 x 5) through
// a write and a read in every encoding (the fuzzer found 0 x 0 coming back as 0 x 1).
TEST(IoPcd, EmptyCloudKeepsItsShape) {
  for (const char* dims : {"WIDTH 0\nHEIGHT 0\n", "WIDTH 0\n", "WIDTH 0\nHEIGHT 5\n", "POINTS 0\n"}) {
    const std::string text = std::string("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n") + dims + "DATA binary\n";
    PointCloud cloud;
    fw::ErrorText err;
    ASSERT_EQ(decodePcd(reinterpret_cast<const uint8_t*>(text.data()), text.size(), "dims.pcd", {}, &cloud, &err),
              Status::Ok)
        << dims << err.text;
    for (const PcdEncoding e : {PcdEncoding::Ascii, PcdEncoding::Binary, PcdEncoding::BinaryCompressed}) {
      std::vector<uint8_t> bytes;
      ASSERT_EQ(encodePcd(cloud, e, &bytes, &err), Status::Ok) << err.text;
      PointCloud back;
      ASSERT_EQ(decodePcd(bytes.data(), bytes.size(), "re.pcd", {}, &back, &err), Status::Ok) << err.text;
      EXPECT_EQ(back.width, cloud.width) << dims;
      EXPECT_EQ(back.height, cloud.height) << dims;
      EXPECT_TRUE(back.points.empty());
    }
  }
}

// A header with mixed types, COUNT > 1 and a "_" padding field, x/y/z not first and of different types.
const char* kMixedHeader =
    "# mixed layout\n"
    "FIELDS rgb x label _ y z normal\n"
    "SIZE 4 4 2 1 2 8 4\n"
    "TYPE U F U U I F F\n"
    "COUNT 1 1 1 3 1 1 3\n"
    "WIDTH 3\nHEIGHT 1\nPOINTS 3\n";

struct MixedPoint {
  uint32_t rgb;
  float x;
  uint16_t label;
  int16_t y;
  double z;
  float normal[3];
};
const MixedPoint kMixed[3] = {
    {0xff0000u, 1.5f,   7, -3,    0.25, {0, 0, 1}},
    {0x00ff00u, -2.0f,  8, 12000, 1e-3, {1, 0, 0}},
    {0x0000ffu, 0.125f, 9, 0,     -7.5, {0, 1, 0}}
};

void expectMixed(const PointCloud& c) {
  ASSERT_EQ(c.points.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(c.points[i].x, kMixed[i].x);
    EXPECT_EQ(c.points[i].y, static_cast<float>(kMixed[i].y));
    EXPECT_EQ(c.points[i].z, static_cast<float>(kMixed[i].z));
  }
}

std::vector<uint8_t> mixedBinary() {
  std::vector<uint8_t> b = bytesOf(std::string(kMixedHeader) + "DATA binary\n");
  for (const MixedPoint& p : kMixed) {
    appendRaw(&b, p.rgb);
    appendRaw(&b, p.x);
    appendRaw(&b, p.label);
    for (int k = 0; k < 3; ++k) appendRaw(&b, uint8_t{0xAA});
    appendRaw(&b, p.y);
    appendRaw(&b, p.z);
    for (float n : p.normal) appendRaw(&b, n);
  }
  return b;
}

std::vector<uint8_t> mixedCompressed() {
  // PCL's layout: field-major, padding fields left out.
  std::vector<uint8_t> soa;
  for (const MixedPoint& p : kMixed) appendRaw(&soa, p.rgb);
  for (const MixedPoint& p : kMixed) appendRaw(&soa, p.x);
  for (const MixedPoint& p : kMixed) appendRaw(&soa, p.label);
  for (const MixedPoint& p : kMixed) appendRaw(&soa, p.y);
  for (const MixedPoint& p : kMixed) appendRaw(&soa, p.z);
  for (const MixedPoint& p : kMixed)
    for (float n : p.normal) appendRaw(&soa, n);
  std::vector<uint8_t> packed(lzfMaxCompressedSize(soa.size()));
  const fw::Result<std::size_t> c = lzfCompress(soa.data(), soa.size(), packed.data(), packed.size());
  EXPECT_TRUE(c.ok());
  std::vector<uint8_t> b = bytesOf(std::string(kMixedHeader) + "DATA binary_compressed\n");
  appendRaw(&b, static_cast<uint32_t>(c.value()));
  appendRaw(&b, static_cast<uint32_t>(soa.size()));
  b.insert(b.end(), packed.begin(), packed.begin() + static_cast<long>(c.value()));
  return b;
}

std::vector<uint8_t> mixedAscii() {
  return bytesOf(std::string(kMixedHeader) +
                 "DATA ascii\n"
                 "16711680 1.5 7 170 170 170 -3 0.25 0 0 1\n"
                 "\n"
                 "65280 -2 8 170 170 170 12000 1e-3 1 0 0\r\n"
                 "255\t0.125 9 170 170 170 +0 -7.5 0 1 0");
}

TEST(IoPcd, ReadsMixedFieldLayouts) {
  fw::ErrorText err;
  for (const std::vector<uint8_t>& b : {mixedBinary(), mixedCompressed(), mixedAscii()}) {
    PointCloud c;
    ASSERT_EQ(decodePcd(b.data(), b.size(), "mixed.pcd", {}, &c, &err), Status::Ok) << err.text;
    expectMixed(c);
    EXPECT_EQ(c.width, 3u);
    EXPECT_EQ(c.height, 1u);
  }
}

TEST(IoPcd, ReadsOldStyleHeaders) {
  fw::ErrorText err;
  PointCloud c;
  // 0.6 style: no VERSION, no TYPE/COUNT (default F/1), no WIDTH/HEIGHT (POINTS x 1).
  const std::vector<uint8_t> old = bytesOf("COLUMNS x y z\nSIZE 4 4 4\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n");
  ASSERT_EQ(decodePcd(old.data(), old.size(), "old.pcd", {}, &c, &err), Status::Ok) << err.text;
  ASSERT_EQ(c.points.size(), 2u);
  EXPECT_EQ(c.points[1].z, 6.0f);
  EXPECT_EQ(c.width, 2u);
  EXPECT_EQ(c.height, 1u);
  // WIDTH only: HEIGHT defaults to 1, POINTS to WIDTH.
  const std::vector<uint8_t> w =
      bytesOf("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\nnan 0 inf\n");
  ASSERT_EQ(decodePcd(w.data(), w.size(), "w.pcd", {}, &c, &err), Status::Ok) << err.text;
  EXPECT_EQ(c.non_finite, 1u);
  // Values too small for float underflow to zero (as strtod/PCL would read them); too large ones are refused.
  const std::vector<uint8_t> tiny = bytesOf(
      "FIELDS x y z\nWIDTH 1\nDATA ascii\n1e-50 -0.0000000000000000000000000000000000000000000000001 1.4e-45\n");
  ASSERT_EQ(decodePcd(tiny.data(), tiny.size(), "tiny.pcd", {}, &c, &err), Status::Ok) << err.text;
  EXPECT_EQ(c.points[0].x, 0.0f);
  EXPECT_TRUE(std::signbit(c.points[0].y));
  EXPECT_GT(c.points[0].z, 0.0f);
  const std::vector<uint8_t> f8 =
      bytesOf("FIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nWIDTH 1\nDATA ascii\n1e300 1e-400 0\n");
  ASSERT_EQ(decodePcd(f8.data(), f8.size(), "f8.pcd", {}, &c, &err), Status::Ok) << err.text;
  EXPECT_TRUE(std::isinf(c.points[0].x));  // a finite double beyond float range becomes inf (non-finite)
  EXPECT_EQ(c.points[0].y, 0.0f);
  EXPECT_EQ(c.non_finite, 1u);
}

struct BadPcd {
  const char* text;
  const char* expect;  // substring of the message
};

TEST(IoPcd, RejectsMalformedHeadersWithMessages) {
  const BadPcd cases[] = {
      {"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA foo\n",
       "bad.pcd:9: DATA 'foo' is not ascii, binary or binary_compressed"                                                                                                 },
      {"FIELDS x y\nSIZE 4 4\nWIDTH 1\nDATA ascii\n1 2\n",                                                        "bad.pcd:1: no field 'z'"                              },
      {"FIELDS x y z\nSIZE 4 4\nWIDTH 1\nDATA ascii\n1 2 3\n",                                                    "SIZE has 2 entries, FIELDS has 3"                     },
      {"FIELDS x y z\nSIZE 4 4 3\nWIDTH 1\nDATA ascii\n1 2 3\n",                                                  "SIZE '3' of field 'z' is not 1, 2, 4 or 8"            },
      {"FIELDS x y z\nSIZE 4 4 2\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n",                                      "field 'z' has TYPE F with SIZE 2"                     },
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\nWIDTH 1\nDATA ascii\n1 2 3\n",                                      "TYPE 'Q' of field 'z'"                                },
      {"FIELDS x y z\nSIZE 4 4 4\nCOUNT 1 2 1\nWIDTH 1\nDATA ascii\n1 2 3 4\n",                                   "field 'y' has COUNT 2"                                },
      {"FIELDS x y z x\nSIZE 4 4 4 4\nWIDTH 1\nDATA ascii\n1 2 3 4\n",                                            "field 'x' appears twice"                              },
      {"SIZE 4 4 4\nFIELDS x y z\nWIDTH 1\nDATA ascii\n1 2 3\n",                                                  "bad.pcd:1: SIZE before FIELDS"                        },
      {"FIELDS x y z\nWIDTH 2\nHEIGHT 2\nPOINTS 3\nDATA ascii\n",                                                 "WIDTH 2 x HEIGHT 2 != POINTS 3"                       },
      {"FIELDS x y z\nWIDTH 60000000\nDATA ascii\n",                                                              "WIDTH '60000000' is not a whole number in 0..50000000"},
      {"FIELDS x y z\nWIDTH 20000\nHEIGHT 20000\nDATA binary\n",                                                  "more than the limit of 50000000"                      },
      {"FIELDS x y z\nWIDTH -1\nDATA ascii\n",                                                                    "WIDTH '-1' is not a whole number"                     },
      {"FIELDS x y z\nWIDTH 99999999999999999999999\nDATA ascii\n",                                               "is not a whole number"                                },
      {"FIELDS x y z\nHEIGHT 2\nDATA ascii\n",                                                                    "HEIGHT given but no WIDTH"                            },
      {"FIELDS x y z\nDATA ascii\n",                                                                              "no WIDTH, HEIGHT or POINTS"                           },
      {"WIDTH 1\nDATA ascii\n1 2 3\n",                                                                            "no FIELDS line before DATA"                           },
      {"FIELDS x y z\nWIDTH 1\nVIEWPOINT 0 0 0 1 0 0\nDATA ascii\n1 2 3\n",                                       "VIEWPOINT needs 7 numbers"                            },
      {"FIELDS x y z\nWIDTH 1\nCOLOR red\nDATA ascii\n1 2 3\n",                                                   "bad.pcd:3: unknown header keyword 'COLOR'"            },
      {"FIELDS x y z\nWIDTH 1\n",                                                                                 "end of file before the DATA line"                     },
      {"",                                                                                                        "end of file before the DATA line"                     },
      {"\x89PNG\r\n\x1a\n",                                                                                       "unknown header keyword '?PNG'"                        },
      {"FIELDS x y z\nWIDTH 2\nDATA ascii\n1.000000 2.000000 3.000000\n",                                         "bad.pcd:4: end of file after 1 of 2 points"           },
      {"FIELDS x y z\nWIDTH 1\nDATA ascii\n1 2 3\n4 5 6\n",                                                       "bad.pcd:5: data beyond the 1 points"                  },
      {"FIELDS x y z\nWIDTH 1\nDATA ascii\n1.0000 2.0000\n",                                                      "bad.pcd:4: 2 values, expected 3"                      },
      {"FIELDS x y z\nWIDTH 1\nDATA ascii\n1 2 zz\n",                                                             "bad.pcd:4: value 3 'zz' is not a number"              },
      {"FIELDS x y z\nWIDTH 1\nDATA ascii\n1 2 1e999\n",                                                          "value 3 '1e999' is not a number (or out of range)"    },
      {"FIELDS x y z\nWIDTH 1000\nDATA ascii\n1 2 3\n",                                                           "ascii data truncated"                                 },
      {"FIELDS x y z\nWIDTH 2\nDATA binary\n0123456789abcdef",                                                    "binary data truncated: 2 points x 12 bytes = 24"      },
      {"FIELDS x y z\nWIDTH 2\nDATA binary_compressed\n\x05",                                                     "truncated: 1 of the 8 size bytes"                     },
  };
  for (const BadPcd& b : cases) {
    const std::vector<uint8_t> bytes = bytesOf(b.text);
    PointCloud c;
    fw::ErrorText err;
    EXPECT_EQ(decodePcd(bytes.data(), bytes.size(), "bad.pcd", {}, &c, &err), Status::BadData) << b.text;
    EXPECT_NE(std::strstr(err.text, b.expect), nullptr) << "message: " << err.text << "\nexpected: " << b.expect;
    EXPECT_EQ(std::strncmp(err.text, "bad.pcd", 7), 0) << err.text;
    EXPECT_TRUE(c.points.empty());
  }
}

TEST(IoPcd, RejectsBadCompressedSizes) {
  const std::string head = "FIELDS x y z\nWIDTH 2\nDATA binary_compressed\n";
  auto make = [&](uint32_t csize, uint32_t usize, std::vector<uint8_t> payload) {
    std::vector<uint8_t> b = bytesOf(head);
    appendRaw(&b, csize);
    appendRaw(&b, usize);
    b.insert(b.end(), payload.begin(), payload.end());
    return b;
  };
  std::vector<uint8_t> lit24(25, 0);
  lit24[0] = 23;  // literal run of 24 bytes
  const std::vector<uint8_t> zero3(3, 0);
  const std::vector<uint8_t> spaces25(25, 0x20);
  struct Case {
    std::vector<uint8_t> bytes;
    const char* expect;
  } cases[] = {
      {make(100, 24,          lit24),    "compressed size 100, only 25 bytes follow"  },
      {make(25,  12,          lit24),    "uncompressed size 12, expected 24"          },
      {make(3,   4000000000u, zero3),    "is impossible from 3 LZF bytes"             },
      {make(25,  28,          lit24),    "LZF data gives 24 bytes, the header says 28"},
      {make(25,  24,          spaces25), "back-reference"                             },
  };
  for (const Case& c : cases) {
    PointCloud cloud;
    fw::ErrorText err;
    EXPECT_EQ(decodePcd(c.bytes.data(), c.bytes.size(), "z.pcd", {}, &cloud, &err), Status::BadData);
    EXPECT_NE(std::strstr(err.text, c.expect), nullptr) << err.text << " / expected " << c.expect;
  }
  // And the valid one decodes.
  PointCloud cloud;
  fw::ErrorText err;
  const std::vector<uint8_t> ok = make(25, 24, lit24);
  EXPECT_EQ(decodePcd(ok.data(), ok.size(), "z.pcd", {}, &cloud, &err), Status::Ok) << err.text;
  EXPECT_EQ(cloud.points.size(), 2u);
}

TEST(IoPcd, WriterValidatesAndReportsPath) {
  PointCloud c = randomCloud(4, 3, 5, false);
  c.width = 5;
  fw::ErrorText err;
  std::vector<uint8_t> bytes;
  EXPECT_EQ(encodePcd(c, PcdEncoding::Binary, &bytes, &err), Status::InvalidArg);
  EXPECT_NE(std::strstr(err.text, "width 5 x height 3 != 12 points"), nullptr) << err.text;
  c.width = 4;
  EXPECT_EQ(writePcd("/nonexistent-dir/x.pcd", c, PcdEncoding::Ascii, &err), Status::IoError);
  EXPECT_NE(std::strstr(err.text, "/nonexistent-dir/x.pcd: cannot create"), nullptr) << err.text;
  PointCloud back;
  EXPECT_EQ(readPcd("/nonexistent-dir/x.pcd", &back, &err), Status::IoError);
  EXPECT_NE(std::strstr(err.text, "/nonexistent-dir/x.pcd: cannot open"), nullptr) << err.text;
}

// ------------------------------------------------------------------------------------------------ PGM

Image16 rampImage(uint32_t w, uint32_t h, uint32_t maxval) {
  Image16 img;
  img.width = w;
  img.height = h;
  img.maxval = maxval;
  for (uint32_t i = 0; i < w * h; ++i) {
    img.pixels.push_back(static_cast<uint16_t>((i * 2654435761u >> 7) % (maxval + 1)));
  }
  img.pixels[0] = static_cast<uint16_t>(maxval);
  return img;
}

void expectSameImage(const Image16& a, const Image16& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.maxval, b.maxval);
  EXPECT_EQ(a.pixels, b.pixels);
}

TEST(IoPgm, RoundTrips8And16Bit) {
  for (const uint32_t maxval : {1u, 100u, 255u, 256u, 1000u, 65535u}) {
    for (const PgmEncoding e : {PgmEncoding::Binary, PgmEncoding::Ascii}) {
      const Image16 img = rampImage(37, 11, maxval);
      std::vector<uint8_t> bytes;
      fw::ErrorText err;
      ASSERT_EQ(encodePgm(img, e, &bytes, &err), Status::Ok) << err.text;
      Image16 back;
      ASSERT_EQ(decodePgm(bytes.data(), bytes.size(), "mem.pgm", &back, &err), Status::Ok) << err.text;
      expectSameImage(img, back);
    }
  }
  Image8 g;
  g.width = 3;
  g.height = 2;
  g.pixels = {0, 1, 2, 253, 254, 255};
  const std::string path = tempPath("g8.pgm");
  fw::ErrorText err;
  ASSERT_EQ(writePgm(path.c_str(), g, &err), Status::Ok) << err.text;
  Image8 back;
  ASSERT_EQ(readPgm(path.c_str(), &back, &err), Status::Ok) << err.text;
  EXPECT_EQ(back.pixels, g.pixels);
  std::remove(path.c_str());
}

TEST(IoPgm, SixteenBitIsBigEndian) {
  Image16 img;
  img.width = 2;
  img.height = 1;
  img.maxval = 65535;
  img.pixels = {0x0102, 0xfffe};
  std::vector<uint8_t> bytes;
  fw::ErrorText err;
  ASSERT_EQ(encodePgm(img, PgmEncoding::Binary, &bytes, &err), Status::Ok);
  const std::string head = "P5\n2 1\n65535\n";
  ASSERT_EQ(bytes.size(), head.size() + 4);
  EXPECT_EQ(std::string(bytes.begin(), bytes.begin() + static_cast<long>(head.size())), head);
  EXPECT_EQ(bytes[head.size() + 0], 0x01);
  EXPECT_EQ(bytes[head.size() + 1], 0x02);
  EXPECT_EQ(bytes[head.size() + 2], 0xff);
  EXPECT_EQ(bytes[head.size() + 3], 0xfe);
}

TEST(IoPgm, AcceptsHeaderComments) {
  const std::vector<uint8_t> b = bytesOf("P5\n# made by hand\n2 # width\n# height next\n 2\n255\nABCD");
  Image16 img;
  fw::ErrorText err;
  ASSERT_EQ(decodePgm(b.data(), b.size(), "c.pgm", &img, &err), Status::Ok) << err.text;
  EXPECT_EQ(img.width, 2u);
  EXPECT_EQ(img.maxval, 255u);
  EXPECT_EQ(img.pixels, (std::vector<uint16_t>{'A', 'B', 'C', 'D'}));
  const std::vector<uint8_t> p2 = bytesOf("P2\n# plain\n3 1\n7\n0 7\n 3\n");
  ASSERT_EQ(decodePgm(p2.data(), p2.size(), "p2.pgm", &img, &err), Status::Ok) << err.text;
  EXPECT_EQ(img.pixels, (std::vector<uint16_t>{0, 7, 3}));
}

TEST(IoPgm, ReadsSr305DepthFrame) {
  const std::string path = dataPath("/sr305-hands/20210326-230536/110.pgm");
  SKIP_IF_MISSING(path);
  Image16 img;
  fw::ErrorText err;
  ASSERT_EQ(readPgm(path.c_str(), &img, &err), Status::Ok) << err.text;
  EXPECT_EQ(img.width, 640u);
  EXPECT_EQ(img.height, 480u);
  EXPECT_EQ(img.maxval, 65535u);
  uint32_t valid = 0, lo = 65535, hi = 0;
  for (const uint16_t v : img.pixels) {
    if (v == 0) continue;
    ++valid;
    lo = v < lo ? v : lo;
    hi = v > hi ? v : hi;
  }
  EXPECT_EQ(valid, 54008u);  // the data's README
  EXPECT_EQ(lo, 462u);
  EXPECT_EQ(hi, 1070u);
  // Through the depth helper, and as a 16-bit PNG and back.
  Image16 same;
  ASSERT_EQ(readDepthImage(path.c_str(), &same, &err), Status::Ok) << err.text;
  expectSameImage(img, same);
  const std::string png = tempPath("110.png");
  ASSERT_EQ(writePng(png.c_str(), img, &err), Status::Ok) << err.text;
  Image16 from_png;
  ASSERT_EQ(readDepthImage(png.c_str(), &from_png, &err), Status::Ok) << err.text;
  expectSameImage(img, from_png);
  std::remove(png.c_str());
  // An 8-bit reader refuses it clearly.
  Image8 narrow;
  EXPECT_EQ(readPgm(path.c_str(), &narrow, &err), Status::Unsupported);
  EXPECT_NE(std::strstr(err.text, "16-bit PGM"), nullptr) << err.text;
}

TEST(IoPgm, ReadsFaceImages) {
  const std::string dir = dataPath("/faces/pgm");
  SKIP_IF_MISSING(dir);
  DIR* d = opendir(dir.c_str());
  ASSERT_NE(d, nullptr);
  int files = 0;
  while (const dirent* e = readdir(d)) {
    const std::string name = e->d_name;
    if (name.size() < 4 || name.substr(name.size() - 4) != ".pgm") continue;
    Image8 img;
    fw::ErrorText err;
    EXPECT_EQ(readPgm((dir + "/" + name).c_str(), &img, &err), Status::Ok) << err.text;
    EXPECT_GT(img.width, 0u);
    EXPECT_EQ(img.pixels.size(), std::size_t{img.width} * img.height);
    if (name == "2007_007763.pgm") {
      EXPECT_EQ(img.width, 500u);
      EXPECT_EQ(img.height, 375u);
      EXPECT_EQ(img.pixels[0], 0x3a);
    }
    ++files;
  }
  closedir(d);
  EXPECT_GT(files, 0);
}

TEST(IoPgm, ReadsAzureKinectDepth) {
  const std::string path = dataPath("/azure-kinect/depth_mm.pgm");
  SKIP_IF_MISSING(path);
  Image16 img;
  fw::ErrorText err;
  ASSERT_EQ(readDepthImage(path.c_str(), &img, &err), Status::Ok) << err.text;
  EXPECT_EQ(img.pixels.size(), std::size_t{img.width} * img.height);
}

TEST(IoPgm, RejectsMalformedWithMessages) {
  const struct {
    std::string text;
    const char* expect;
  } cases[] = {
      {"P6\n1 1\n255\nabc",                 "magic P6: a PPM (colour) file"                     },
      {"GIF89a",                            "not a PGM file"                                    },
      {"P5\n2 2\n0\nabcd",                  "maxval 0 (must be 1..65535)"                       },
      {"P5\n2 2\n70000\nabcd",              "maxval 70000 is above the limit of 65535"          },
      {"P5\n0 2\n255\n",                    "width and height must be at least 1"               },
      {"P5\n20000 2\n255\n",                "width 20000 is above the limit of 16384"           },
      {"P5\n99999999999999999999 2\n255\n", "above the limit"                                   },
      {"P5\n2 2\n255\nabc",                 "raster truncated: 2x2 x 1 bytes = 4 needed, 3 left"},
      {"P5\n2 2\n65535\nabcdef",            "raster truncated"                                  },
      {"P5\n2 2\n255",                      "expected one whitespace byte after maxval"         },
      {"P5\n2 x\n255\n",                    "expected height (a number), got 'x'"               },
      {"P52 2\n255\n",                      "expected whitespace after the magic"               },
      {"P5\n1 1\n100\n\xC8",                "pixel (0, 0) = 200 is above maxval 100"            },
      {"P2\n2 1\n9\n1 10\n",                "a sample 10 is above the limit of 9"               },
      {"P2\n2 1\n9\n1\n",                   "end of file after 1 of 2 samples"                  },
      {"P2\n2 1\n9\n1 2x\n",                "garbage after sample 1"                            },
  };
  for (const auto& c : cases) {
    const std::vector<uint8_t> b = bytesOf(c.text);
    Image16 img;
    fw::ErrorText err;
    EXPECT_EQ(decodePgm(b.data(), b.size(), "bad.pgm", &img, &err), Status::BadData) << c.text;
    EXPECT_NE(std::strstr(err.text, c.expect), nullptr) << "message: " << err.text << "\nexpected: " << c.expect;
    EXPECT_EQ(std::strncmp(err.text, "bad.pgm", 7), 0);
    EXPECT_TRUE(img.pixels.empty());
  }
  Image16 bad = rampImage(4, 4, 100);
  bad.pixels[5] = 101;
  std::vector<uint8_t> out;
  fw::ErrorText err;
  EXPECT_EQ(encodePgm(bad, PgmEncoding::Binary, &out, &err), Status::InvalidArg);
  EXPECT_NE(std::strstr(err.text, "pixel (1, 1) = 101 is above maxval 100"), nullptr) << err.text;
  bad.pixels.pop_back();
  EXPECT_EQ(encodePgm(bad, PgmEncoding::Binary, &out, &err), Status::InvalidArg);
}

// ------------------------------------------------------------------------------------------------ PNG

void putBe32(std::vector<uint8_t>* b, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) b->push_back(static_cast<uint8_t>(v >> s));
}

void pngChunk(std::vector<uint8_t>* png, const char* type, const std::vector<uint8_t>& data) {
  putBe32(png, static_cast<uint32_t>(data.size()));
  const std::size_t start = png->size();
  png->insert(png->end(), type, type + 4);
  png->insert(png->end(), data.begin(), data.end());
  const uLong crc = crc32(0, png->data() + start, static_cast<uInt>(png->size() - start));
  putBe32(png, static_cast<uint32_t>(crc));
}

// A PNG built by hand with zlib (filter type 0 on every row): an independent check of the reader.
std::vector<uint8_t> handPng(uint32_t w, uint32_t h, uint8_t depth, uint8_t color, const std::vector<uint8_t>& rows) {
  std::vector<uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<uint8_t> ihdr;
  putBe32(&ihdr, w);
  putBe32(&ihdr, h);
  ihdr.insert(ihdr.end(), {depth, color, 0, 0, 0});
  pngChunk(&png, "IHDR", ihdr);
  uLongf zlen = compressBound(static_cast<uLong>(rows.size()));
  std::vector<uint8_t> z(zlen);
  EXPECT_EQ(compress2(z.data(), &zlen, rows.data(), static_cast<uLong>(rows.size()), 6), Z_OK);
  z.resize(zlen);
  pngChunk(&png, "IDAT", z);
  pngChunk(&png, "IEND", {});
  return png;
}

// Recomputes every chunk CRC (so that mutations reach libspng's decoder, not just its CRC check).
void fixPngCrcs(std::vector<uint8_t>* png) {
  std::size_t pos = 8;
  while (pos + 12 <= png->size()) {
    const uint32_t len = (uint32_t{(*png)[pos]} << 24) | (uint32_t{(*png)[pos + 1]} << 16) |
                         (uint32_t{(*png)[pos + 2]} << 8) | (*png)[pos + 3];
    if (len > png->size() - pos - 12) return;
    const uLong crc = crc32(0, png->data() + pos + 4, len + 4);
    for (int i = 0; i < 4; ++i) (*png)[pos + 8 + len + i] = static_cast<uint8_t>(crc >> (24 - 8 * i));
    pos += 12 + len;
  }
}

TEST(IoPng, ReadsHandBuiltGreyPngs) {
  fw::ErrorText err;
  Image16 img;
  // 16-bit, 3x2: samples big-endian in the file.
  const std::vector<uint8_t> rows16 = {0, 0x01, 0x02, 0xff, 0xff, 0x00, 0x00,  //
                                       0, 0x12, 0x34, 0x00, 0x01, 0x80, 0x00};
  const std::vector<uint8_t> p16 = handPng(3, 2, 16, 0, rows16);
  ASSERT_EQ(decodePng(p16.data(), p16.size(), "h16.png", &img, &err), Status::Ok) << err.text;
  EXPECT_EQ(img.width, 3u);
  EXPECT_EQ(img.height, 2u);
  EXPECT_EQ(img.maxval, 65535u);
  EXPECT_EQ(img.pixels, (std::vector<uint16_t>{0x0102, 0xffff, 0x0000, 0x1234, 0x0001, 0x8000}));
  // 8-bit.
  const std::vector<uint8_t> p8 = handPng(2, 1, 8, 0, {0, 7, 250});
  ASSERT_EQ(decodePng(p8.data(), p8.size(), "h8.png", &img, &err), Status::Ok) << err.text;
  EXPECT_EQ(img.maxval, 255u);
  EXPECT_EQ(img.pixels, (std::vector<uint16_t>{7, 250}));
  // 2-bit grey: libspng scales to 8 bits (0, 85, 170, 255).
  const std::vector<uint8_t> p2 = handPng(4, 1, 2, 0, {0, 0b00011011});
  ASSERT_EQ(decodePng(p2.data(), p2.size(), "h2.png", &img, &err), Status::Ok) << err.text;
  EXPECT_EQ(img.maxval, 255u);
  EXPECT_EQ(img.pixels, (std::vector<uint16_t>{0, 85, 170, 255}));
  // Colour is refused with a reason.
  const std::vector<uint8_t> rgb = handPng(1, 1, 8, 2, {0, 1, 2, 3});
  EXPECT_EQ(decodePng(rgb.data(), rgb.size(), "rgb.png", &img, &err), Status::Unsupported);
  EXPECT_NE(std::strstr(err.text, "rgb.png: PNG colour type RGB (2): only greyscale"), nullptr) << err.text;
}

TEST(IoPng, RoundTrips8And16BitGrey) {
  fw::ErrorText err;
  Image8 g8;
  g8.width = 33;
  g8.height = 7;
  for (uint32_t i = 0; i < g8.width * g8.height; ++i) g8.pixels.push_back(static_cast<uint8_t>(i * 13));
  const std::string path8 = tempPath("g8.png");
  ASSERT_EQ(writePng(path8.c_str(), g8, &err), Status::Ok) << err.text;
  Image16 back;
  ASSERT_EQ(readPng(path8.c_str(), &back, &err), Status::Ok) << err.text;
  EXPECT_EQ(back.maxval, 255u);
  EXPECT_EQ(std::vector<uint8_t>(back.pixels.begin(), back.pixels.end()), g8.pixels);
  std::remove(path8.c_str());

  Image16 g16 = rampImage(41, 9, 65535);
  g16.pixels[1] = 0x0102;
  g16.pixels[2] = 0;
  const std::string path16 = tempPath("g16.png");
  ASSERT_EQ(writePng(path16.c_str(), g16, &err), Status::Ok) << err.text;
  ASSERT_EQ(readPng(path16.c_str(), &back, &err), Status::Ok) << err.text;
  expectSameImage(g16, back);
  std::remove(path16.c_str());
}

TEST(IoPng, WritesRgb) {
  ImageRgb8 rgb;
  rgb.width = 5;
  rgb.height = 4;
  for (uint32_t i = 0; i < 3 * rgb.width * rgb.height; ++i) rgb.pixels.push_back(static_cast<uint8_t>(i * 7 + 1));
  std::vector<uint8_t> png;
  fw::ErrorText err;
  ASSERT_EQ(encodePng(rgb, &png, &err), Status::Ok) << err.text;
  // Decode with libspng directly (our reader only takes grey).
  spng_ctx* ctx = spng_ctx_new(0);
  ASSERT_NE(ctx, nullptr);
  ASSERT_EQ(spng_set_png_buffer(ctx, png.data(), png.size()), 0);
  spng_ihdr ihdr{};
  ASSERT_EQ(spng_get_ihdr(ctx, &ihdr), 0);
  EXPECT_EQ(ihdr.width, 5u);
  EXPECT_EQ(ihdr.height, 4u);
  EXPECT_EQ(ihdr.color_type, SPNG_COLOR_TYPE_TRUECOLOR);
  EXPECT_EQ(ihdr.bit_depth, 8);
  std::vector<uint8_t> out(rgb.pixels.size());
  ASSERT_EQ(spng_decode_image(ctx, out.data(), out.size(), SPNG_FMT_RGB8, 0), 0);
  spng_ctx_free(ctx);
  EXPECT_EQ(out, rgb.pixels);
  const std::string path = tempPath("rgb.png");
  ASSERT_EQ(writePng(path.c_str(), rgb, &err), Status::Ok) << err.text;
  Image16 grey;
  EXPECT_EQ(readPng(path.c_str(), &grey, &err), Status::Unsupported);
  std::remove(path.c_str());
  rgb.pixels.pop_back();
  EXPECT_EQ(encodePng(rgb, &png, &err), Status::InvalidArg);
  EXPECT_NE(std::strstr(err.text, "expected 60"), nullptr) << err.text;
}

TEST(IoPng, RejectsMalformed) {
  fw::ErrorText err;
  Image16 img;
  const std::vector<uint8_t> good = handPng(2, 2, 8, 0, {0, 1, 2, 0, 3, 4});
  std::vector<uint8_t> bad_crc = handPng(2, 2, 8, 0, {0, 1, 2, 0, 3, 4});
  bad_crc.at(20) ^= 1;  // inside IHDR
  EXPECT_EQ(decodePng(bad_crc.data(), bad_crc.size(), "crc.png", &img, &err), Status::BadData);
  EXPECT_NE(std::strstr(err.text, "crc.png:"), nullptr) << err.text;
  const std::vector<uint8_t> cut(good.begin(), good.begin() + 40);
  EXPECT_EQ(decodePng(cut.data(), cut.size(), "cut.png", &img, &err), Status::BadData);
  const std::vector<uint8_t> not_png = bytesOf("P5\n1 1\n255\n\x01");
  EXPECT_EQ(decodePng(not_png.data(), not_png.size(), "x.png", &img, &err), Status::BadData);
  EXPECT_NE(std::strstr(err.text, "x.png: not a PNG file"), nullptr) << err.text;
  const std::vector<uint8_t> huge = handPng(20000, 1, 8, 0, {0, 0});
  EXPECT_EQ(decodePng(huge.data(), huge.size(), "huge.png", &img, &err), Status::BadData);
  const std::vector<uint8_t> claims = handPng(16000, 16000, 16, 0, {0, 0});
  EXPECT_EQ(decodePng(claims.data(), claims.size(), "claims.png", &img, &err), Status::BadData);
  EXPECT_NE(std::strstr(err.text, "says 16000x16000, impossible from a"), nullptr) << err.text;
}

// ------------------------------------------------------------------------------------------------ depth

TEST(IoDepth, SniffsFormatByMagic) {
  Image16 img = rampImage(3, 3, 65535);
  std::vector<uint8_t> pgm, png;
  fw::ErrorText err;
  ASSERT_EQ(encodePgm(img, PgmEncoding::Binary, &pgm, &err), Status::Ok);
  ASSERT_EQ(encodePng(img, &png, &err), Status::Ok);
  EXPECT_EQ(sniffImageFormat(pgm.data(), pgm.size()), ImageFormat::Pgm);
  EXPECT_EQ(sniffImageFormat(png.data(), png.size()), ImageFormat::Png);
  Image16 a, b;
  ASSERT_EQ(decodeDepthImage(pgm.data(), pgm.size(), "d.png", &a, &err), Status::Ok) << err.text;  // magic wins
  ASSERT_EQ(decodeDepthImage(png.data(), png.size(), "d.pgm", &b, &err), Status::Ok) << err.text;
  expectSameImage(img, a);
  expectSameImage(img, b);
  const std::vector<uint8_t> gif = bytesOf("GIF89a....");
  EXPECT_EQ(decodeDepthImage(gif.data(), gif.size(), "dir.v2/frame.gif", &a, &err), Status::Unsupported);
  EXPECT_NE(std::strstr(err.text, "dir.v2/frame.gif: not a depth image: first bytes 47494638 (extension .gif)"),
            nullptr)
      << err.text;
  EXPECT_EQ(decodeDepthImage(gif.data(), 0, "empty", &a, &err), Status::Unsupported);
  EXPECT_NE(std::strstr(err.text, "(empty file) (extension (none))"), nullptr) << err.text;
  EXPECT_EQ(readDepthImage("/nonexistent-dir/d.pgm", &a, &err), Status::IoError);
}

// ------------------------------------------------------------------------------------------------ fuzz

using Decoder = Status (*)(const std::vector<uint8_t>&, std::string* why);

Status fuzzPcd(const std::vector<uint8_t>& b, std::string* why) {
  PointCloud c;
  fw::ErrorText err;
  const Status s = decodePcd(b.data(), b.size(), "f.pcd", {}, &c, &err);
  if (s == Status::Ok) {
    if (std::size_t{c.width} * c.height != c.points.size()) *why = "width x height != points";
  } else if (err.text[0] == 0 || !c.points.empty()) {
    *why = "error without message or with points";
  }
  return s;
}

Status fuzzPgm(const std::vector<uint8_t>& b, std::string* why) {
  Image16 img;
  fw::ErrorText err;
  const Status s = decodePgm(b.data(), b.size(), "f.pgm", &img, &err);
  if (s == Status::Ok) {
    if (std::size_t{img.width} * img.height != img.pixels.size()) *why = "size mismatch";
    for (const uint16_t v : img.pixels)
      if (v > img.maxval) *why = "pixel above maxval";
  } else if (err.text[0] == 0) {
    *why = "error without message";
  }
  return s;
}

Status fuzzDepth(const std::vector<uint8_t>& b, std::string* why) {
  Image16 img;
  fw::ErrorText err;
  const Status s = decodeDepthImage(b.data(), b.size(), "f.img", &img, &err);
  if (s == Status::Ok) {
    if (std::size_t{img.width} * img.height != img.pixels.size()) *why = "size mismatch";
  } else if (err.text[0] == 0) {
    *why = "error without message";
  }
  return s;
}

struct FuzzStats {
  int ok = 0, failed = 0;
};

// Every truncation (or ~300 spread-out ones for big inputs), then `variants` mutated copies (1-4 bytes set
// to random values, or bits flipped), optionally with PNG CRCs repaired.
FuzzStats fuzz(const char* label, const std::vector<uint8_t>& valid, Decoder decode, uint64_t seed, int variants,
               bool fix_crc = false) {
  FuzzStats st;
  std::string why;
  EXPECT_EQ(decode(valid, &why), Status::Ok) << "the unmutated input must decode";
  const std::size_t n = valid.size();
  const std::size_t step = n <= 2048 ? 1 : n / 300;
  for (std::size_t len = 0; len < n; len += step) {
    std::vector<uint8_t> cut(valid.begin(), valid.begin() + static_cast<long>(len));
    cut.shrink_to_fit();  // so ASan sees any read past the end
    (decode(cut, &why) == Status::Ok ? st.ok : st.failed)++;
    EXPECT_TRUE(why.empty()) << why << " at truncation " << len;
    why.clear();
  }
  Rng rng{seed};
  for (int v = 0; v < variants; ++v) {
    std::vector<uint8_t> m = valid;
    const int edits = 1 + static_cast<int>(rng.below(4));
    for (int e = 0; e < edits; ++e) {
      const std::size_t at = rng.below(static_cast<uint32_t>(n));
      if (rng.below(2) == 0) {
        m[at] = static_cast<uint8_t>(rng.next());
      } else {
        m[at] ^= static_cast<uint8_t>(1u << rng.below(8));
      }
    }
    if (fix_crc) fixPngCrcs(&m);
    (decode(m, &why) == Status::Ok ? st.ok : st.failed)++;
    EXPECT_TRUE(why.empty()) << why << " at variant " << v;
    why.clear();
  }
  std::printf("[ fuzz     ] %-28s %6zu bytes: %5d decoded, %5d rejected\n", label, n, st.ok, st.failed);
  return st;
}

std::vector<uint8_t> smallCloudBytes(PcdEncoding e) {
  std::vector<uint8_t> b;
  fw::ErrorText err;
  EXPECT_EQ(encodePcd(randomCloud(6, 4, 21, true), e, &b, &err), Status::Ok);
  return b;
}

TEST(IoFuzz, PcdReaderSurvivesTruncationAndMutation) {
  for (const PcdEncoding e : {PcdEncoding::Ascii, PcdEncoding::Binary, PcdEncoding::BinaryCompressed}) {
    const FuzzStats st = fuzz(pcdEncodingName(e), smallCloudBytes(e), fuzzPcd, 100 + static_cast<int>(e), 3000);
    EXPECT_GT(st.failed, 0);
    EXPECT_GT(st.ok, 0);
  }
  fuzz("mixed fields binary", mixedBinary(), fuzzPcd, 7, 2000);
  fuzz("mixed fields compressed", mixedCompressed(), fuzzPcd, 8, 2000);
  fuzz("mixed fields ascii", mixedAscii(), fuzzPcd, 9, 2000);
  const std::string path = dataPath("/pcl/bun0.pcd");
  if (exists(path)) {
    std::vector<uint8_t> bun;
    fw::ErrorText err;
    ASSERT_EQ(readFileBytes(path.c_str(), &bun, &err), Status::Ok);
    fuzz("bun0.pcd", bun, fuzzPcd, 10, 500);
  }
}

TEST(IoFuzz, PgmReaderSurvivesTruncationAndMutation) {
  for (const uint32_t maxval : {255u, 65535u, 1000u}) {
    for (const PgmEncoding e : {PgmEncoding::Binary, PgmEncoding::Ascii}) {
      std::vector<uint8_t> b;
      fw::ErrorText err;
      ASSERT_EQ(encodePgm(rampImage(9, 5, maxval), e, &b, &err), Status::Ok);
      std::vector<uint8_t> commented = bytesOf("P5\n# c\n");
      b.insert(b.begin() + 3, commented.begin() + 3, commented.end());  // a comment after the magic
      char label[40];
      std::snprintf(label, sizeof label, "pgm %s maxval %u", e == PgmEncoding::Binary ? "P5" : "P2", maxval);
      fuzz(label, b, fuzzPgm, maxval + static_cast<int>(e), 2000);
    }
  }
}

TEST(IoFuzz, PngReaderSurvivesTruncationAndMutation) {
  for (const bool wide : {false, true}) {
    std::vector<uint8_t> b;
    fw::ErrorText err;
    if (wide) {
      ASSERT_EQ(encodePng(rampImage(17, 9, 65535), &b, &err), Status::Ok);
    } else {
      Image8 g;
      g.width = 17;
      g.height = 9;
      for (uint32_t i = 0; i < 17 * 9; ++i) g.pixels.push_back(static_cast<uint8_t>(i * i));
      ASSERT_EQ(encodePng(g, &b, &err), Status::Ok);
    }
    fuzz(wide ? "png 16-bit" : "png 8-bit", b, fuzzDepth, 40 + wide, 1500);
    fuzz(wide ? "png 16-bit, CRCs repaired" : "png 8-bit, CRCs repaired", b, fuzzDepth, 50 + wide, 1500,
         /*fix_crc=*/true);
  }
}

}  // namespace
