// Recording format, recorder, black box and deterministic replay.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "tests/reserved_frame.hpp"
#include "firmware/base/build_info.hpp"
#include "firmware/record/black_box.hpp"
#include "firmware/record/codec.hpp"
#include "firmware/record/reader.hpp"
#include "firmware/record/recorder.hpp"
#include "firmware/record/replay.hpp"
#include "firmware/record/writer.hpp"
#include "tests/firmware/record/record_test_util.hpp"

namespace {

using fw::Status;
using namespace fw::rec;
using namespace rectest;

hal::TofDeviceInfo testInfo(uint16_t w = 16, uint16_t h = 12) {
  hal::TofDeviceInfo i;
  std::snprintf(i.serial, sizeof i.serial, "TEST-0042");
  std::snprintf(i.firmware, sizeof i.firmware, "fw-3.1");
  i.width = w;
  i.height = h;
  i.intrinsics = {200.5f, 201.25f, 8.0f, 6.0f};
  return i;
}

rt::PipelineParams oddParams() {
  rt::PipelineParams p;
  p.amplitude_min = 231;
  p.min_range_m = 0.0625f;
  p.max_range_m = 2.3456789f;
  p.background = false;
  p.background_frames = 7;
  p.downsample = rt::DownsampleMode::TwoByTwo;
  p.rule = rt::ClusterRule::InVolume;
  p.alpha = 0.1f;
  p.gate_m = 1.0f / 3.0f;
  p.volume.min = {-0.3f, -0.1f, 0.05f};
  p.camera_to_display.r[0][1] = -0.70710677f;
  p.camera_to_display.r[2][2] = -1.0f;
  p.camera_to_display.t = {0.001f, -0.25f, 1e-7f};
  p.tracking = false;
  return p;
}

// ---- configuration ------------------------------------------------------------------------------
TEST(RecordConfig, RoundTripsEveryParameterBitForBit) {
  const rt::PipelineParams p = oddParams();
  uint8_t buf[kConfigMaxBytes];
  const uint32_t n = encodeConfig(p, buf, sizeof buf);
  ASSERT_GT(n, 4u);
  rt::PipelineParams q;
  uint32_t missing = 99;
  fw::ErrorText e;
  ASSERT_EQ(decodeConfig(buf, n, q, &missing, &e), Status::Ok) << e.text;
  EXPECT_EQ(missing, 0u);
  // PipelineParams has no padding-sensitive fields that differ: compare field by field through a re-encode.
  uint8_t buf2[kConfigMaxBytes];
  ASSERT_EQ(encodeConfig(q, buf2, sizeof buf2), n);
  EXPECT_EQ(std::memcmp(buf, buf2, n), 0);
  EXPECT_EQ(q.amplitude_min, 231);
  EXPECT_EQ(std::memcmp(&q.max_range_m, &p.max_range_m, 4), 0);
  EXPECT_EQ(std::memcmp(&q.gate_m, &p.gate_m, 4), 0);
  EXPECT_EQ(std::memcmp(&q.camera_to_display, &p.camera_to_display, sizeof p.camera_to_display), 0);
  EXPECT_EQ(q.rule, rt::ClusterRule::InVolume);
  EXPECT_EQ(q.downsample, rt::DownsampleMode::TwoByTwo);
  EXPECT_FALSE(q.background);
  EXPECT_FALSE(q.tracking);
  EXPECT_EQ(encodeConfig(p, buf, 100), 0u) << "a buffer too small is refused, not overrun";
}

std::vector<uint8_t> confText(const char* text) {
  std::vector<uint8_t> b(4 + std::strlen(text));
  b[0] = uint8_t(kConfigVersion);
  b[1] = uint8_t(kConfigVersion >> 8);
  std::memcpy(b.data() + 4, text, std::strlen(text));
  return b;
}

TEST(RecordConfig, RejectsUnknownKeysBadValuesAndOtherVersions) {
  rt::PipelineParams q;
  fw::ErrorText e;
  uint32_t missing = 0;
  auto dec = [&](const char* t) {
    e = {};
    const auto b = confText(t);
    return decodeConfig(b.data(), uint32_t(b.size()), q, &missing, &e);
  };
  EXPECT_EQ(dec("k=30\n"), Status::Ok);
  EXPECT_EQ(missing, 39u) << "absent keys keep the defaults and are counted";
  EXPECT_EQ(dec("k=30\nfrobnicate=1\n"), Status::BadData);
  EXPECT_NE(std::strstr(e.text, "line 2: unknown key 'frobnicate'"), nullptr) << e.text;
  EXPECT_EQ(dec("k=-3\n"), Status::BadData);
  EXPECT_NE(std::strstr(e.text, "key 'k': bad value '-3'"), nullptr) << e.text;
  EXPECT_EQ(dec("amplitude_min=70000\n"), Status::BadData);
  EXPECT_EQ(dec("alpha=0.1x\n"), Status::BadData);
  EXPECT_EQ(dec("rule=biggest\n"), Status::BadData);
  EXPECT_EQ(dec("tracking=yes\n"), Status::BadData);
  EXPECT_EQ(dec("k=30\nk=31\n"), Status::BadData);
  EXPECT_NE(std::strstr(e.text, "given twice"), nullptr) << e.text;
  EXPECT_EQ(dec("k=30"), Status::BadData) << "an unterminated last line";
  EXPECT_EQ(dec("just words\n"), Status::BadData);
  auto b = confText("k=30\n");
  b[0] = uint8_t(kConfigVersion + 1);
  EXPECT_EQ(decodeConfig(b.data(), uint32_t(b.size()), q, &missing, &e), Status::BadData);
  EXPECT_NE(std::strstr(e.text, "config version"), nullptr) << e.text;
}

// ---- frame codec --------------------------------------------------------------------------------
TEST(RecordCodec, FramesRoundTripBitForBitWithAndWithoutCompression) {
  auto f = testutil::reservedFrame();
  auto g = testutil::reservedFrame();
  auto buf = std::make_unique<uint8_t[]>(payloadBytesFor(cfg::kTofPixels));
  FrameDecoder dec;
  ASSERT_EQ(dec.reserve(cfg::kTofPixels), Status::Ok);
  for (int level : {0, 1, 6})
    for (Codec codec : {kCodecDeflate, kCodecZstd}) {
      FrameEncoder enc(level, codec);
      ASSERT_EQ(enc.reserve(cfg::kTofPixels), Status::Ok);
      ASSERT_TRUE(enc.ok());
      for (uint32_t i = 0; i < 3; ++i) {
        syntheticFrame(i + 10, 40, 30, *f);
        hal::TofFrameView v = f->view();
        if (i == 1) v.amplitude = nullptr, v.grey = nullptr;  // a source without those planes
        if (i == 2) v.distance_m = nullptr;
        const uint32_t n = enc.encode(v, 12345 + i, buf.get(), payloadBytesFor(cfg::kTofPixels));
        ASSERT_GT(n, kFrameHeaderBytes);
        FrameMeta m;
        fw::ErrorText e;
        ASSERT_EQ(dec.decode(buf.get(), n, *g, m, &e), Status::Ok) << e.text;
        EXPECT_EQ(m.codec, level == 0 ? kCodecRaw : codec);
        EXPECT_EQ(m.t_receive_ns, 12345 + i);
        EXPECT_TRUE(samePlanes(v, viewOf(*g, m.planes))) << "level " << level << " frame " << i;
      }
    }
  // Unusable views are refused.
  FrameEncoder enc(1);
  ASSERT_EQ(enc.reserve(cfg::kTofPixels), Status::Ok);
  hal::TofFrameView v = f->view();
  v.z = nullptr;
  EXPECT_EQ(enc.encode(v, 0, buf.get(), payloadBytesFor(cfg::kTofPixels)), 0u);
  v = f->view();
  EXPECT_EQ(enc.encode(v, 0, buf.get(), 100), 0u) << "a buffer too small is refused, not overrun";
}

TEST(RecordCodec, SimulatedFrameCompressesAndRoundTrips) {
  drv::ManualClock clock;
  auto cam = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
  auto f = testutil::reservedFrame();
  auto g = testutil::reservedFrame();
  cam->render(200, *f, nullptr);
  auto buf = std::make_unique<uint8_t[]>(payloadBytesFor(cfg::kTofPixels));
  FrameEncoder enc(1);
  ASSERT_EQ(enc.reserve(cfg::kTofPixels), Status::Ok);
  FrameDecoder dec;
  ASSERT_EQ(dec.reserve(cfg::kTofPixels), Status::Ok);
  const uint32_t n = enc.encode(f->view(), 0, buf.get(), payloadBytesFor(cfg::kTofPixels));
  ASSERT_GT(n, 0u);
  FrameMeta m;
  fw::ErrorText e;
  ASSERT_EQ(dec.decode(buf.get(), n, *g, m, &e), Status::Ok) << e.text;
  EXPECT_TRUE(samePlanes(f->view(), g->view()));
  EXPECT_EQ(m.codec, kDefaultCodec);
  EXPECT_LT(n, rawFrameBytes(cfg::kTofPixels)) << "compression must pay on a real frame";
  std::printf("simulated 200x200 frame: %u raw bytes, %u stored (%.1f%%)\n", rawFrameBytes(cfg::kTofPixels), n,
              100.0 * n / rawFrameBytes(cfg::kTofPixels));
  // A damaged stream is caught by the decoder itself (zlib's adler32, zstd's checksum; the chunk CRC normally
  // catches it first).
  buf[kFrameHeaderBytes + n / 2] ^= 0x55;
  EXPECT_EQ(dec.decode(buf.get(), n, *g, m, &e), Status::BadData);
}

// ---- native planes (a Z16 camera's counts) -------------------------------------------------------
TEST(RecordCodec, NativeFramesStoreTheCountsAndReplayTheDriversPoints) {
  auto f = testutil::reservedFrame();
  auto g = testutil::reservedFrame();
  auto buf = std::make_unique<uint8_t[]>(payloadBytesFor(cfg::kTofPixels));
  FrameDecoder dec;
  ASSERT_EQ(dec.reserve(cfg::kTofPixels), Status::Ok);
  const uint16_t w = 64, h = 48;
  for (int level : {0, 1, 3})
    for (Codec codec : {kCodecDeflate, kCodecZstd})
      for (int bits : {0, 8, 16}) {
        FrameEncoder enc(level, codec);
        ASSERT_EQ(enc.reserve(cfg::kTofPixels), Status::Ok);
        syntheticNativeFrame(uint32_t(7 + bits), w, h, bits, *f);
        const hal::TofFrameView v = f->view();
        ASSERT_NE(v.depth, nullptr);
        ASSERT_EQ(v.grey, nullptr);
        const uint32_t n = enc.encode(v, 99, buf.get(), payloadBytesFor(cfg::kTofPixels));
        ASSERT_GT(n, kFrameHeaderBytes);
        const uint8_t want = uint8_t(1u << kPlaneDepth) | (bits == 8    ? uint8_t(1u << kPlaneAmplitude8)
                                                           : bits == 16 ? uint8_t(1u << kPlaneAmplitude)
                                                                        : 0);
        // The counts and the infrared as they came: 2 + 1 (or 2) bytes a pixel before compression, not 20.
        EXPECT_EQ(get32(buf.get() + 48), uint32_t(w) * h * (2 + bits / 8));
        EXPECT_LE(n, kFrameHeaderBytes + uint32_t(w) * h * (2 + bits / 8));
        FrameMeta m;
        fw::ErrorText e;
        ASSERT_EQ(dec.decode(buf.get(), n, *g, m, &e), Status::Ok) << e.text;
        EXPECT_EQ(m.planes, want);
        EXPECT_EQ(m.codec, level == 0 ? kCodecRaw : codec);
        EXPECT_EQ(m.depth_unit_mm, 0.125f);
        const hal::TofFrameView r = viewOf(*g, m.planes);
        // x, y, z and distance remade by the driver's conversion: the same bits as the live frame's.
        EXPECT_TRUE(samePlanes(v, r)) << "level " << level << " codec " << int(codec) << " amplitude bits " << bits;
        EXPECT_EQ(r.amplitude_bits, bits == 8 ? 8 : 16);
      }
}

TEST(RecordCodec, AnAmplitudeThatDoesNotFitAByteIsKeptWhole) {
  auto f = testutil::reservedFrame();
  auto g = testutil::reservedFrame();
  auto buf = std::make_unique<uint8_t[]>(payloadBytesFor(cfg::kTofPixels));
  syntheticNativeFrame(3, 16, 12, 8, *f);
  f->amplitude[5] = 300;  // a driver that said 8 bits and was wrong loses nothing
  FrameEncoder enc(1);
  ASSERT_EQ(enc.reserve(cfg::kTofPixels), Status::Ok);
  FrameDecoder dec;
  ASSERT_EQ(dec.reserve(cfg::kTofPixels), Status::Ok);
  const uint32_t n = enc.encode(f->view(), 0, buf.get(), payloadBytesFor(cfg::kTofPixels));
  FrameMeta m;
  fw::ErrorText e;
  ASSERT_EQ(dec.decode(buf.get(), n, *g, m, &e), Status::Ok) << e.text;
  EXPECT_EQ(m.planes, uint8_t((1u << kPlaneDepth) | (1u << kPlaneAmplitude)));
  EXPECT_EQ(g->amplitude[5], 300);
}

TEST(RecordCodec, NativeFramesWithBadMasksOrUnitsAreRefused) {
  auto f = testutil::reservedFrame();
  auto g = testutil::reservedFrame();
  auto buf = std::make_unique<uint8_t[]>(payloadBytesFor(cfg::kTofPixels));
  syntheticNativeFrame(1, 16, 12, 8, *f);
  FrameEncoder enc(0);  // raw: the fields can be edited in place
  ASSERT_EQ(enc.reserve(cfg::kTofPixels), Status::Ok);
  FrameDecoder dec;
  ASSERT_EQ(dec.reserve(cfg::kTofPixels), Status::Ok);
  const uint32_t n = enc.encode(f->view(), 0, buf.get(), payloadBytesFor(cfg::kTofPixels));
  ASSERT_GT(n, 0u);
  uint8_t c[1024];
  ASSERT_LE(n, sizeof c);
  FrameMeta m;
  fw::ErrorText e;
  auto edited = [&](auto&& edit) {
    std::memcpy(c, buf.get(), n);
    edit(c);
    e = {};
    return dec.decode(c, n, *g, m, &e);
  };
  EXPECT_EQ(edited([](uint8_t*) {}), Status::Ok) << e.text;
  EXPECT_EQ(edited([](uint8_t* p) { p[28] |= 1u << kPlaneZ; }), Status::BadData) << "depth counts with a z plane";
  EXPECT_NE(std::strstr(e.text, "plane mask"), nullptr) << e.text;
  EXPECT_EQ(edited([](uint8_t* p) { p[28] |= 1u << kPlaneAmplitude; }), Status::BadData) << "two amplitude planes";
  EXPECT_EQ(edited([](uint8_t* p) { putF32(p + 4, 0.0f); }), Status::BadData);
  EXPECT_NE(std::strstr(e.text, "depth unit"), nullptr) << e.text;
  EXPECT_EQ(edited([](uint8_t* p) { putF32(p + 4, std::nanf("")); }), Status::BadData);
}

// A recording of native frames through the writer and the reader: three 8x6 frames (zstd, zlib, raw) with
// 8-bit, 16-bit and no infrared. BACKREACH_WRITE_NATIVE_SEED=PATH also leaves a copy there (how the fuzz
// corpus's seed-native-3-frames-8x6.brec was made).
TEST(RecordNative, ARecordingOfNativeFramesReadsBackWithTheDriversPoints) {
  TempDir dir;
  const std::string path = dir.path("native.brec");
  RecordingWriter w;
  fw::ErrorText e;
  ASSERT_EQ(w.create(path.c_str(), 0, &e), Status::Ok) << e.text;
  hal::TofDeviceInfo info = testInfo(8, 6);
  info.depth_counts = true;
  ASSERT_EQ(w.writeStart(info, oddParams(), &e), Status::Ok) << e.text;
  std::vector<std::unique_ptr<hal::TofFrame>> live;
  auto buf = std::make_unique<uint8_t[]>(payloadBytesFor(cfg::kTofPixels));
  const Codec codecs[3] = {kCodecZstd, kCodecDeflate, kCodecZstd};
  const int levels[3] = {1, 1, 0}, bits[3] = {8, 16, 0};
  for (uint32_t i = 0; i < 3; ++i) {
    live.push_back(testutil::reservedFrame());
    syntheticNativeFrame(i, 8, 6, bits[i], *live.back());
    FrameEncoder enc(levels[i], codecs[i]);
    ASSERT_EQ(enc.reserve(cfg::kTofPixels), Status::Ok);
    const uint32_t n = enc.encode(live.back()->view(), 500 + i, buf.get(), payloadBytesFor(cfg::kTofPixels));
    ASSERT_GT(n, 0u);
    ASSERT_EQ(w.chunk(kChunkFrame, buf.get(), n, &e), Status::Ok) << e.text;
  }
  EndTotals t;
  t.frames = 3;
  uint8_t end[kEndBytes];
  t.bytes = w.bytes() + RecordingWriter::chunkBytes(kEndBytes);
  encodeEnd(t, end);
  ASSERT_EQ(w.chunk(kChunkEnd, end, kEndBytes, &e), Status::Ok);
  ASSERT_EQ(w.close(&e), Status::Ok);
  if (const char* seed = std::getenv("BACKREACH_WRITE_NATIVE_SEED")) {
    const std::string cmd = "cp '" + path + "' '" + seed + "'";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
  }
  RecordingReader rd;
  ASSERT_EQ(rd.open(path.c_str(), &e), Status::Ok) << e.text;
  EXPECT_EQ(rd.versionMinor(), kVersionMinor);
  ReadItem item;
  uint32_t frames = 0;
  while (rd.next(item, &e) == Status::Ok) {
    if (item.type != kChunkFrame) continue;
    ASSERT_LT(frames, 3u);
    EXPECT_TRUE(samePlanes(live[frames]->view(), rd.view())) << "frame " << frames;
    EXPECT_EQ(rd.view().amplitude == nullptr, bits[frames] == 0);
    ++frames;
  }
  EXPECT_EQ(frames, 3u) << e.text;
}

// The corpus's format 1.0 recording (float planes, zlib) still reads, every frame of it.
TEST(RecordNative, OldRecordingsStillRead) {
  const std::string path = std::string(BACKREACH_SOURCE_DIR) + "/tests/fuzz/corpus/recording/seed-3-frames-4x3.brec";
  RecordingReader rd;
  fw::ErrorText e;
  ASSERT_EQ(rd.open(path.c_str(), &e), Status::Ok) << e.text;
  EXPECT_EQ(rd.versionMinor(), 0u);
  ReadItem item;
  uint32_t frames = 0;
  Status s;
  while ((s = rd.next(item, &e)) == Status::Ok) {
    if (item.type != kChunkFrame) continue;
    EXPECT_EQ(rd.view().depth, nullptr);
    EXPECT_NE(rd.view().z, nullptr);
    ++frames;
  }
  EXPECT_EQ(frames, 3u) << e.text;
}

// ---- writer and reader --------------------------------------------------------------------------
struct Written {
  std::vector<uint64_t> chunk_offsets;  // header offset of every chunk, then the file size
  std::vector<uint32_t> chunk_types;
  uint32_t frames = 0;
};

//! A recording of `frames` synthetic frames with eye observations and a mark, closed with an end chunk.
Written writeSynthetic(const std::string& path, uint32_t frames, bool end = true) {
  Written out;
  RecordingWriter w;
  fw::ErrorText e;
  EXPECT_EQ(w.create(path.c_str(), 0, &e), Status::Ok) << e.text;
  out.chunk_offsets.push_back(w.bytes());
  EXPECT_EQ(w.writeStart(testInfo(), oddParams(), &e), Status::Ok);
  out.chunk_types = {kChunkInfo, kChunkConfig, kChunkBuild};
  out.chunk_offsets.clear();
  out.chunk_offsets.push_back(kFileHeaderBytes);
  // the CONF chunk's offset: INFO is fixed size; so is BILD, the last of the start
  out.chunk_offsets.push_back(kFileHeaderBytes + kChunkHeaderBytes + kInfoBytes);
  out.chunk_offsets.push_back(w.bytes() - kChunkHeaderBytes - kBuildBytes);
  auto f = testutil::reservedFrame();
  auto buf = std::make_unique<uint8_t[]>(payloadBytesFor(cfg::kTofPixels));
  FrameEncoder enc(1);
  EXPECT_EQ(enc.reserve(cfg::kTofPixels), Status::Ok);
  for (uint32_t i = 0; i < frames; ++i) {
    syntheticFrame(i, 16, 12, *f);
    const uint32_t n = enc.encode(f->view(), 1000 + i, buf.get(), payloadBytesFor(cfg::kTofPixels));
    out.chunk_offsets.push_back(w.bytes());
    out.chunk_types.push_back(kChunkFrame);
    EXPECT_EQ(w.chunk(kChunkFrame, buf.get(), n, &e), Status::Ok);
    ++out.frames;
    if (i % 3 == 1) {
      rt::EyePositions eyes;
      eyes.left = {-0.03f, 0.01f * i, -0.6f};
      eyes.t_ns = 77 + i;
      eyes.tracked = 1;
      uint8_t b[kEyesBytes];
      encodeEyes(eyes, b);
      out.chunk_offsets.push_back(w.bytes());
      out.chunk_types.push_back(kChunkEyes);
      EXPECT_EQ(w.chunk(kChunkEyes, b, kEyesBytes, &e), Status::Ok);
    }
    if (i == 2) {
      uint8_t b[kMarkBytes];
      encodeMark(Mark{MarkReason::DeadlineMiss, 2, 90'000'000, 3, 4}, b);
      out.chunk_offsets.push_back(w.bytes());
      out.chunk_types.push_back(kChunkMark);
      EXPECT_EQ(w.chunk(kChunkMark, b, kMarkBytes, &e), Status::Ok);
    }
  }
  if (end) {
    EndTotals t;
    t.frames = frames;
    t.bytes = w.bytes() + RecordingWriter::chunkBytes(kEndBytes);
    uint8_t b[kEndBytes];
    encodeEnd(t, b);
    out.chunk_offsets.push_back(w.bytes());
    out.chunk_types.push_back(kChunkEnd);
    EXPECT_EQ(w.chunk(kChunkEnd, b, kEndBytes, &e), Status::Ok);
  }
  out.chunk_offsets.push_back(w.bytes());
  EXPECT_EQ(w.close(&e), Status::Ok);
  return out;
}

struct ReadBack {
  Status open = Status::Ok;
  Status last = Status::Ok;
  uint32_t frames = 0, eyes = 0, marks = 0;
  bool frames_exact = true;
  bool ended = false;
  std::string error;
};

ReadBack readBack(const std::string& path) {
  ReadBack r;
  RecordingReader rd;
  fw::ErrorText e;
  r.open = rd.open(path.c_str(), &e);
  if (r.open != Status::Ok) {
    r.error = e.text;
    return r;
  }
  auto f = testutil::reservedFrame();
  ReadItem it;
  for (;;) {
    r.last = rd.next(it, &e);
    if (r.last != Status::Ok) break;
    if (it.type == kChunkFrame) {
      syntheticFrame(r.frames, 16, 12, *f);
      r.frames_exact = r.frames_exact && samePlanes(f->view(), rd.view()) && rd.meta().t_receive_ns == 1000 + r.frames;
      ++r.frames;
    }
    r.eyes += it.type == kChunkEyes;
    r.marks += it.type == kChunkMark;
  }
  r.ended = rd.sawEnd();
  if (r.last != Status::NotReady) r.error = e.text;
  return r;
}

TEST(RecordFile, WritesAndReadsEveryChunkType) {
  TempDir d;
  const std::string p = d.path("a.brec");
  writeSynthetic(p, 8);
  RecordingReader rd;
  fw::ErrorText e;
  ASSERT_EQ(rd.open(p.c_str(), &e), Status::Ok) << e.text;
  EXPECT_STREQ(rd.info().serial, "TEST-0042");
  EXPECT_STREQ(rd.info().firmware, "fw-3.1");
  EXPECT_EQ(rd.info().width, 16);
  const hal::TofDeviceInfo want = testInfo();
  EXPECT_EQ(std::memcmp(&rd.info().intrinsics, &want.intrinsics, sizeof(hal::TofIntrinsics)), 0);
  EXPECT_EQ(rd.params().amplitude_min, 231);
  ReadItem it;
  uint32_t frames = 0;
  bool saw_eyes = false, saw_mark = false, saw_end = false;
  Status s;
  while ((s = rd.next(it, &e)) == Status::Ok) {
    if (it.type == kChunkFrame) ++frames;
    if (it.type == kChunkEyes && !saw_eyes) {
      saw_eyes = true;
      EXPECT_EQ(it.eyes.t_ns, 78);
      EXPECT_FLOAT_EQ(it.eyes.left.y, 0.01f);
      EXPECT_EQ(it.eyes.tracked, 1);
    }
    if (it.type == kChunkMark) {
      saw_mark = true;
      EXPECT_EQ(it.mark.reason, MarkReason::DeadlineMiss);
      EXPECT_EQ(it.mark.seq, 2u);
      EXPECT_EQ(it.mark.post_frames, 4u);
    }
    if (it.type == kChunkEnd) {
      saw_end = true;
      EXPECT_EQ(it.end.frames, 8u);
    }
  }
  EXPECT_EQ(s, Status::NotReady) << e.text;
  EXPECT_EQ(frames, 8u);
  EXPECT_TRUE(saw_eyes && saw_mark && saw_end);
  const ReadBack r = readBack(p);
  EXPECT_TRUE(r.frames_exact);
  EXPECT_TRUE(r.ended);
}

TEST(RecordFile, TruncatedAtManyOffsetsGivesTheValidPrefixAndAClearError) {
  TempDir d;
  const std::string p = d.path("full.brec"), cut = d.path("cut.brec");
  const Written w = writeSynthetic(p, 10);
  const std::vector<uint8_t> bytes = readAll(p);
  ASSERT_EQ(bytes.size(), w.chunk_offsets.back());
  std::set<uint64_t> offsets;
  for (uint64_t o : w.chunk_offsets)
    for (int64_t dlt : {-25, -1, 0, 1, 8, 23, 24, 25, 60})
      if (int64_t(o) + dlt >= 0 && uint64_t(int64_t(o) + dlt) <= bytes.size())
        offsets.insert(uint64_t(int64_t(o) + dlt));
  for (uint64_t o = 0; o < bytes.size(); o += 97) offsets.insert(o);
  for (uint64_t o = 0; o < 40; ++o) offsets.insert(o);
  uint32_t checked = 0;
  for (uint64_t o : offsets) {
    writeAll(cut, bytes.data(), o);
    const ReadBack r = readBack(cut);
    // Frames wholly before the cut.
    uint32_t whole = 0;
    for (size_t c = 0; c + 1 < w.chunk_offsets.size(); ++c)
      if (w.chunk_types[c] == kChunkFrame && w.chunk_offsets[c + 1] <= o) ++whole;
    const bool start_whole = o >= w.chunk_offsets[3];  // file header, INFO, CONF and BILD complete
    if (o == bytes.size()) {
      EXPECT_EQ(r.last, Status::NotReady);
      EXPECT_EQ(r.frames, 10u);
      continue;
    }
    if (!start_whole) {
      EXPECT_NE(r.open, Status::Ok) << "cut at " << o;
      EXPECT_FALSE(r.error.empty());
      continue;
    }
    ++checked;
    ASSERT_EQ(r.open, Status::Ok) << "cut at " << o << ": " << r.error;
    EXPECT_EQ(r.last, Status::BadData) << "cut at " << o;
    EXPECT_EQ(r.frames, whole) << "cut at " << o;
    EXPECT_TRUE(r.frames_exact) << "cut at " << o;
    EXPECT_NE(r.error.find("truncated"), std::string::npos) << "cut at " << o << ": " << r.error;
  }
  EXPECT_GT(checked, 100u);
}

TEST(RecordFile, FlippedBytesAreCaughtAtTheDamagedChunk) {
  TempDir d;
  const std::string p = d.path("full.brec"), bad = d.path("bad.brec");
  const Written w = writeSynthetic(p, 10);
  const std::vector<uint8_t> bytes = readAll(p);
  uint32_t checked = 0;
  for (uint64_t o = 0; o < bytes.size(); o += (o < 200 ? 1 : 53)) {
    std::vector<uint8_t> b = bytes;
    b[o] ^= uint8_t(1u << (o % 8));
    writeAll(bad, b.data(), b.size());
    const ReadBack r = readBack(bad);
    size_t c = 0;  // the chunk holding byte o (c = 0: the file header)
    while (c < w.chunk_offsets.size() && w.chunk_offsets[c] <= o) ++c;
    if (o < w.chunk_offsets[3] + 0 || c <= 3) {  // file header, INFO, CONF or BILD
      EXPECT_NE(r.open, Status::Ok) << "flip at " << o;
      EXPECT_FALSE(r.error.empty());
      continue;
    }
    const size_t damaged = c - 1;  // index into chunk_offsets/types
    uint32_t before = 0;
    for (size_t k = 0; k < damaged; ++k) before += w.chunk_types[k] == kChunkFrame;
    ASSERT_EQ(r.open, Status::Ok) << "flip at " << o << ": " << r.error;
    EXPECT_EQ(r.last, Status::BadData) << "flip at " << o;
    EXPECT_EQ(r.frames, before) << "flip at " << o;
    EXPECT_TRUE(r.frames_exact);
    EXPECT_FALSE(r.error.empty());
    ++checked;
  }
  EXPECT_GT(checked, 50u);
}

TEST(RecordFile, ForgedChunksGetSpecificErrors) {
  TempDir d;
  const std::string p = d.path("full.brec"), bad = d.path("bad.brec");
  const Written w = writeSynthetic(p, 4);
  const std::vector<uint8_t> bytes = readAll(p);
  auto expectError = [&](const std::vector<uint8_t>& b, const char* what, uint32_t frames) {
    writeAll(bad, b.data(), b.size());
    const ReadBack r = readBack(bad);
    EXPECT_NE(r.error.find(what), std::string::npos) << "want '" << what << "', got: " << r.error;
    EXPECT_EQ(r.frames, frames) << what;
  };
  // A length beyond the format's limit, with a correct header CRC (a reader must not trust it).
  {
    std::vector<uint8_t> b = bytes;
    uint8_t* h = b.data() + w.chunk_offsets[4];
    put32(h + 12, 0x7fffffffu);
    put32(h + 20, crc32Of(h, 20));
    expectError(b, "exceeds the", 1);
  }
  // A missing chunk: the index sequence has a gap.
  {
    std::vector<uint8_t> b(bytes.begin(), bytes.begin() + long(w.chunk_offsets[4]));
    b.insert(b.end(), bytes.begin() + long(w.chunk_offsets[5]), bytes.end());
    expectError(b, "expected 4", 1);
  }
  // Bytes after the end chunk.
  {
    std::vector<uint8_t> b = bytes;
    b.push_back(0);
    expectError(b, "follow the end chunk", 4);
  }
  // Frame fields inconsistent with a valid CRC: an absurd resolution.
  {
    std::vector<uint8_t> b = bytes;
    uint8_t* h = b.data() + w.chunk_offsets[4];
    const uint32_t n = get32(h + 12);
    put16(h + kChunkHeaderBytes + 24, 60000);
    put32(h + 16, crc32Of(h + kChunkHeaderBytes, n));
    put32(h + 20, crc32Of(h, 20));
    expectError(b, "resolution", 1);
  }
  // Not a recording at all, an empty file, another major version.
  expectError(std::vector<uint8_t>{'h', 'e', 'l', 'l', 'o'}, "not a backreach recording", 0);
  expectError(std::vector<uint8_t>{}, "not a backreach recording", 0);
  {
    std::vector<uint8_t> b = bytes;
    ASSERT_GT(b.size(), 32u);
    uint8_t* h = &b[0];
    h[8] = uint8_t(kVersionMajor + 1);
    put32(h + 28, crc32Of(h, 28));
    expectError(b, "format version", 0);
  }
  // A missing file.
  RecordingReader rd;
  fw::ErrorText e;
  EXPECT_EQ(rd.open(d.path("nope.brec").c_str(), &e), Status::IoError);
  EXPECT_NE(std::strstr(e.text, "cannot open"), nullptr);
}

TEST(RecordFile, UnknownChunkTypesAreSkipped) {
  TempDir d;
  const std::string p = d.path("a.brec");
  RecordingWriter w;
  fw::ErrorText e;
  ASSERT_EQ(w.create(p.c_str(), 0, &e), Status::Ok);
  ASSERT_EQ(w.writeStart(testInfo(), oddParams(), &e), Status::Ok);
  const uint8_t x[5] = {1, 2, 3, 4, 5};
  ASSERT_EQ(w.chunk(fourcc('X', 'T', 'R', 'A'), x, 5, &e), Status::Ok);
  auto f = testutil::reservedFrame();
  syntheticFrame(0, 16, 12, *f);
  auto buf = std::make_unique<uint8_t[]>(payloadBytesFor(cfg::kTofPixels));
  FrameEncoder enc(1);
  ASSERT_EQ(enc.reserve(cfg::kTofPixels), Status::Ok);
  const uint32_t n = enc.encode(f->view(), 1000, buf.get(), payloadBytesFor(cfg::kTofPixels));
  ASSERT_EQ(w.chunk(kChunkFrame, buf.get(), n, &e), Status::Ok);
  ASSERT_EQ(w.close(&e), Status::Ok);
  RecordingReader rd;
  ASSERT_EQ(rd.open(p.c_str(), &e), Status::Ok);
  ReadItem it;
  ASSERT_EQ(rd.next(it, &e), Status::Ok);
  EXPECT_EQ(it.type, uint32_t{kChunkFrame});
  EXPECT_EQ(rd.chunksSkipped(), 1u);
  EXPECT_EQ(rd.next(it, &e), Status::BadData) << "no end chunk: reported as not closed";
  EXPECT_NE(std::strstr(e.text, "no end chunk"), nullptr) << e.text;
}

// ---- the writing build's identity (BILD) --------------------------------------------------------
// Writes INFO, CONF, an optional BILD made from `stamp` and one frame; `minor` goes into the file header.
void writeWithStamp(const std::string& p, uint16_t minor, const BuildStamp* stamp) {
  RecordingWriter w;
  fw::ErrorText e;
  ASSERT_EQ(w.create(p.c_str(), 0, &e), Status::Ok);
  uint8_t inf[kInfoBytes];
  encodeInfo(testInfo(), inf);
  ASSERT_EQ(w.chunk(kChunkInfo, inf, kInfoBytes, &e), Status::Ok);
  uint8_t conf[kConfigMaxBytes];
  const uint32_t n = encodeConfig(oddParams(), conf, sizeof conf);
  ASSERT_GT(n, 0u);
  ASSERT_EQ(w.chunk(kChunkConfig, conf, n, &e), Status::Ok);
  if (stamp) {
    uint8_t b[kBuildBytes];
    encodeBuild(*stamp, b);
    ASSERT_EQ(w.chunk(kChunkBuild, b, kBuildBytes, &e), Status::Ok);
  }
  auto f = testutil::reservedFrame();
  syntheticFrame(0, 16, 12, *f);
  auto buf = std::make_unique<uint8_t[]>(payloadBytesFor(cfg::kTofPixels));
  FrameEncoder enc(1);
  ASSERT_EQ(enc.reserve(cfg::kTofPixels), Status::Ok);
  const uint32_t fn = enc.encode(f->view(), 1000, buf.get(), payloadBytesFor(cfg::kTofPixels));
  ASSERT_EQ(w.chunk(kChunkFrame, buf.get(), fn, &e), Status::Ok);
  ASSERT_EQ(w.close(&e), Status::Ok);
  std::vector<uint8_t> bytes = readAll(p);
  put16(bytes.data() + 10, minor);
  put32(bytes.data() + 28, crc32Of(bytes.data(), 28));
  writeAll(p, bytes.data(), bytes.size());
}

BuildStamp ownStamp() {
  uint8_t conf[kConfigMaxBytes];
  const uint32_t n = encodeConfig(oddParams(), conf, sizeof conf);
  return ownBuildStamp(conf, n);
}

bool hasNote(const BuildCheck& c, const char* what, BuildNote::Level level) {
  for (uint32_t i = 0; i < c.count; ++i)
    if (!std::strcmp(c.notes[i].what, what) && c.notes[i].level == level) return true;
  return false;
}

TEST(RecordBuild, EveryRecordingCarriesTheWritingBuild) {
  TempDir d;
  const std::string p = d.path("a.brec");
  writeSynthetic(p, 2);
  RecordingReader rd;
  fw::ErrorText e;
  ASSERT_EQ(rd.open(p.c_str(), &e), Status::Ok) << e.text;
  EXPECT_EQ(rd.versionMinor(), kVersionMinor);
  ASSERT_TRUE(rd.hasBuild());
  const BuildStamp own = ownStamp();
  EXPECT_STREQ(rd.build().firmware_version, fw::buildInfo().firmware_version);
  EXPECT_STREQ(rd.build().arch, fw::buildInfo().arch);
  EXPECT_STREQ(rd.build().fp_rules, fw::buildInfo().fp_rules);
  EXPECT_NE(std::strstr(rd.build().fp_rules, "fp-contract=off"), nullptr);
  EXPECT_EQ(rd.build().config_hash, own.config_hash);
  EXPECT_EQ(rd.configHashRead(), own.config_hash);
  const BuildCheck c = checkBuild(rd);
  EXPECT_EQ(c.count, 0u) << (c.count ? c.notes[0].text : "");
  EXPECT_FALSE(c.refuse());
  // The frames still follow.
  ReadItem it;
  ASSERT_EQ(rd.next(it, &e), Status::Ok) << e.text;
  EXPECT_EQ(it.type, uint32_t{kChunkFrame});
}

TEST(RecordBuild, ReplayFlagsEachMismatchForWhatItMeans) {
  TempDir d;
  const std::string p = d.path("a.brec");
  RecordingReader rd;
  fw::ErrorText e;
  // Another architecture, the same rules: a warning that says the results are bit-identical.
  BuildStamp b = ownStamp();
  std::snprintf(b.arch, sizeof b.arch, "%s", std::strcmp(fw::buildInfo().arch, "aarch64") ? "aarch64" : "x86_64");
  writeWithStamp(p, kVersionMinor, &b);
  ASSERT_EQ(rd.open(p.c_str(), &e), Status::Ok) << e.text;
  BuildCheck c = checkBuild(rd);
  EXPECT_TRUE(hasNote(c, "arch", BuildNote::Level::Warning));
  EXPECT_NE(std::strstr(c.notes[0].text, "bit-identical"), nullptr) << c.notes[0].text;
  EXPECT_FALSE(c.refuse());
  EXPECT_EQ(c.count, 1u);
  // Other floating-point rules: refused.
  b = ownStamp();
  std::snprintf(b.fp_rules, sizeof b.fp_rules, "%s", "ieee754,fp-contract=fast");
  writeWithStamp(p, kVersionMinor, &b);
  ASSERT_EQ(rd.open(p.c_str(), &e), Status::Ok) << e.text;
  c = checkBuild(rd);
  EXPECT_TRUE(hasNote(c, "fp_rules", BuildNote::Level::Refuse));
  EXPECT_TRUE(c.refuse());
  // Another firmware version and a configuration that is not the one recorded: warnings.
  b = ownStamp();
  std::snprintf(b.firmware_version, sizeof b.firmware_version, "%s", "0.0.9");
  b.config_hash ^= 1;
  writeWithStamp(p, kVersionMinor, &b);
  ASSERT_EQ(rd.open(p.c_str(), &e), Status::Ok) << e.text;
  c = checkBuild(rd);
  EXPECT_TRUE(hasNote(c, "firmware", BuildNote::Level::Warning));
  EXPECT_TRUE(hasNote(c, "config", BuildNote::Level::Warning));
  EXPECT_FALSE(c.refuse());
  // A 1.1 file must have BILD third.
  writeWithStamp(p, kVersionMinor, nullptr);
  EXPECT_EQ(rd.open(p.c_str(), &e), Status::BadData);
  EXPECT_NE(std::strstr(e.text, "BILD"), nullptr) << e.text;
}

TEST(RecordBuild, RecordingsFromBeforeTheStampStillRead) {
  // Format 1.0: INFO, CONF, then the frames, no BILD.
  TempDir d;
  const std::string p = d.path("old.brec");
  writeWithStamp(p, 0, nullptr);
  RecordingReader rd;
  fw::ErrorText e;
  ASSERT_EQ(rd.open(p.c_str(), &e), Status::Ok) << e.text;
  EXPECT_EQ(rd.versionMinor(), 0u);
  EXPECT_FALSE(rd.hasBuild());
  const BuildCheck c = checkBuild(rd);
  EXPECT_TRUE(hasNote(c, "stamp", BuildNote::Level::Warning));
  EXPECT_FALSE(c.refuse());
  ReadItem it;
  ASSERT_EQ(rd.next(it, &e), Status::Ok) << e.text;
  EXPECT_EQ(it.type, uint32_t{kChunkFrame});
}

// ---- recorder -----------------------------------------------------------------------------------
//! Pushes frame i of the synthetic sequence, waiting (this is a test's producer, not an RT thread) while
//! the ring is full.
void pushWaiting(Recorder& r, const hal::TofFrame& f, int64_t t) {
  Status s;
  while ((s = r.push(f.view(), t)) == Status::NoSpace) std::this_thread::sleep_for(std::chrono::microseconds(200));
  ASSERT_EQ(s, Status::Ok);
}

TEST(Recorder, RecordsEveryFrameAndObservation) {
  TempDir d;
  const std::string p = d.path("r.brec");
  RecorderConfig c;
  c.slots = 3;
  Recorder rec(c);
  fw::ErrorText e;
  ASSERT_EQ(rec.start(p.c_str(), testInfo(), oddParams(), &e), Status::Ok) << e.text;
  auto f = testutil::reservedFrame();
  for (uint32_t i = 0; i < 30; ++i) {
    syntheticFrame(i, 16, 12, *f);
    pushWaiting(rec, *f, 1000 + i);
    if (i % 3 == 1) {
      rt::EyePositions eyes;
      eyes.t_ns = i;
      while (rec.pushEyes(eyes) == Status::NoSpace) std::this_thread::yield();
    }
  }
  ASSERT_EQ(rec.stop(&e), Status::Ok) << e.text;
  const RecorderCounters k = rec.counters();
  EXPECT_EQ(k.frames_written, 30u);
  EXPECT_EQ(k.eyes_written, 10u);
  EXPECT_EQ(k.frames_pushed, 30u);
  EXPECT_EQ(k.files, 1u);
  const ReadBack r = readBack(p);
  EXPECT_EQ(r.last, Status::NotReady) << r.error;
  EXPECT_EQ(r.frames, 30u);
  EXPECT_EQ(r.eyes, 10u);
  EXPECT_TRUE(r.frames_exact);
  EXPECT_EQ(k.bytes_written, readAll(p).size());
  EXPECT_EQ(rec.push(f->view(), 0), Status::NotReady) << "after stop()";
}

TEST(Recorder, AFullRingDropsAndCounts) {
  TempDir d;
  const std::string p = d.path("r.brec");
  RecorderConfig c;
  c.slots = 2;
  c.level = 9;  // slow writer
  Recorder rec(c);
  fw::ErrorText e;
  ASSERT_EQ(rec.start(p.c_str(), testInfo(200, 200), oddParams(), &e), Status::Ok) << e.text;
  drv::ManualClock clock;
  auto cam = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
  auto f = testutil::reservedFrame();
  cam->render(150, *f, nullptr);
  uint32_t ok = 0, full = 0;
  for (uint32_t i = 0; i < 40; ++i) {
    f->seq = i;
    const Status s = rec.push(f->view(), i);  // never waits
    ok += s == Status::Ok;
    full += s == Status::NoSpace;
  }
  ASSERT_EQ(rec.stop(&e), Status::Ok);
  const RecorderCounters k = rec.counters();
  EXPECT_GT(full, 0u);
  EXPECT_EQ(k.frames_dropped, full);
  EXPECT_EQ(k.frames_written, ok);
  EXPECT_EQ(ok + full, 40u);
  RecordingReader rd;
  ASSERT_EQ(rd.open(p.c_str(), &e), Status::Ok);
  ReadItem it;
  uint32_t frames = 0;
  while (rd.next(it, &e) == Status::Ok) {
    frames += it.type == kChunkFrame;
    if (it.type == kChunkEnd) {
      EXPECT_EQ(it.end.dropped, full);
    }
  }
  EXPECT_EQ(frames, ok);
}

TEST(Recorder, StopsAtTheSizeCap) {
  TempDir d;
  const std::string p = d.path("r.brec");
  RecorderConfig c;
  c.max_bytes = minRecordingBytes(cfg::kTofPixels);
  c.level = 0;  // raw frames: 16x12x20 bytes each, predictable sizes
  Recorder rec(c);
  fw::ErrorText e;
  ASSERT_EQ(rec.start(p.c_str(), testInfo(), oddParams(), &e), Status::Ok);
  auto f = testutil::reservedFrame();
  const uint64_t per_frame = RecordingWriter::chunkBytes(kFrameHeaderBytes + 16 * 12 * 20);
  const uint32_t frames = uint32_t(minRecordingBytes(cfg::kTofPixels) / per_frame) + 20;
  uint32_t pushed = 0;
  for (uint32_t i = 0; i < frames; ++i) {
    syntheticFrame(i, 16, 12, *f);
    Status s;
    while ((s = rec.push(f->view(), 1000 + i)) == Status::NoSpace) std::this_thread::yield();
    if (s != Status::Ok) break;
    ++pushed;
  }
  ASSERT_EQ(rec.stop(&e), Status::Ok);
  const RecorderCounters k = rec.counters();
  EXPECT_TRUE(k.capped);
  EXPECT_LT(k.frames_written, frames);
  EXPECT_GT(k.frames_refused, 0u);
  const std::vector<uint8_t> bytes = readAll(p);
  EXPECT_LE(bytes.size(), c.max_bytes);
  EXPECT_GT(bytes.size() + per_frame + RecordingWriter::chunkBytes(kEndBytes), c.max_bytes) << "filled up to the cap";
  RecordingReader rd;
  ASSERT_EQ(rd.open(p.c_str(), &e), Status::Ok);
  ReadItem it;
  uint32_t n = 0;
  Status s;
  while ((s = rd.next(it, &e)) == Status::Ok) {
    n += it.type == kChunkFrame;
    if (it.type == kChunkEnd) {
      EXPECT_EQ(it.end.stop, StopReason::SizeCap);
    }
  }
  EXPECT_EQ(s, Status::NotReady) << e.text;
  EXPECT_EQ(n, k.frames_written);
  EXPECT_EQ(rd.sawEnd(), true);
}

TEST(Recorder, RotatesIntoSelfContainedFiles) {
  TempDir d;
  const std::string p = d.path("r.brec");
  RecorderConfig c;
  c.max_bytes = minRecordingBytes(cfg::kTofPixels);
  c.on_cap = CapPolicy::Rotate;
  c.max_files = 3;
  c.level = 0;
  Recorder rec(c);
  fw::ErrorText e;
  ASSERT_EQ(rec.start(p.c_str(), testInfo(), oddParams(), &e), Status::Ok);
  auto f = testutil::reservedFrame();
  const uint64_t per_frame = RecordingWriter::chunkBytes(kFrameHeaderBytes + 16 * 12 * 20);
  const uint32_t frames = uint32_t(4 * minRecordingBytes(cfg::kTofPixels) / per_frame);
  for (uint32_t i = 0; i < frames; ++i) {
    syntheticFrame(i, 16, 12, *f);
    Status s;
    while ((s = rec.push(f->view(), 1000 + i)) == Status::NoSpace) std::this_thread::yield();
    if (s != Status::Ok) break;
  }
  ASSERT_EQ(rec.stop(&e), Status::Ok);
  const RecorderCounters k = rec.counters();
  EXPECT_EQ(k.files, 3u);
  EXPECT_EQ(k.rotations, 2u);
  EXPECT_TRUE(k.capped);
  uint32_t total = 0;
  for (const char* name : {"r.brec", "r.brec.1", "r.brec.2"}) {
    RecordingReader rd;
    ASSERT_EQ(rd.open(d.path(name).c_str(), &e), Status::Ok) << e.text;
    EXPECT_STREQ(rd.info().serial, "TEST-0042");
    ReadItem it;
    Status s;
    uint32_t in_file = 0;
    while ((s = rd.next(it, &e)) == Status::Ok) {
      if (it.type != kChunkFrame) continue;
      EXPECT_EQ(rd.meta().seq, total) << "frames continue across the files in order";
      ++total;
      ++in_file;
    }
    EXPECT_EQ(s, Status::NotReady) << name << ": " << e.text;
    EXPECT_GT(in_file, 0u);
    EXPECT_LE(readAll(d.path(name)).size(), c.max_bytes);
  }
  EXPECT_EQ(total, k.frames_written);
  EXPECT_TRUE(readAll(d.path("r.brec.3")).empty());
}

TEST(Recorder, RefusesBadViewsAndReportsStartErrors) {
  TempDir d;
  RecorderConfig c;
  {
    Recorder rec(c);
    fw::ErrorText e;
    EXPECT_EQ(rec.start(d.path("no/such/dir/r.brec").c_str(), testInfo(), oddParams(), &e), Status::IoError);
    EXPECT_NE(std::strstr(e.text, "cannot create"), nullptr) << e.text;
    auto f = testutil::reservedFrame();
    EXPECT_EQ(rec.push(f->view(), 0), Status::NotReady) << "not started";
  }
  {
    RecorderConfig small = c;
    small.max_bytes = 1000;
    Recorder rec(small);
    fw::ErrorText e;
    EXPECT_EQ(rec.start(d.path("r.brec").c_str(), testInfo(), oddParams(), &e), Status::InvalidArg);
  }
  if (access("/dev/full", W_OK) == 0) {
    Recorder rec(c);
    fw::ErrorText e;
    EXPECT_EQ(rec.start("/dev/full", testInfo(), oddParams(), &e), Status::IoError);
    EXPECT_NE(std::strstr(e.text, "write failed"), nullptr) << e.text;
  } else {
    std::printf("SKIPPED part: /dev/full is not writable here (disk-full write error)\n");
  }
  {
    Recorder rec(c);
    fw::ErrorText e;
    ASSERT_EQ(rec.start(d.path("v.brec").c_str(), testInfo(), oddParams(), &e), Status::Ok);
    auto f = testutil::reservedFrame();
    hal::TofFrameView v = f->view();
    v.z = nullptr;
    EXPECT_EQ(rec.push(v, 0), Status::InvalidArg);
    v = f->view();
    v.width = 0;
    EXPECT_EQ(rec.push(v, 0), Status::InvalidArg);
    ASSERT_EQ(rec.stop(&e), Status::Ok);
    EXPECT_EQ(rec.counters().frames_invalid, 2u);
    EXPECT_EQ(rec.counters().frames_written, 0u);
  }
}

// ---- black box ----------------------------------------------------------------------------------
void pushBb(BlackBox& bb, uint32_t i, hal::TofFrame& f) {
  syntheticFrame(i, 16, 12, f);
  ASSERT_EQ(bb.push(f.view(), 1000 + i), Status::Ok);
  ASSERT_TRUE(waitFor([&] { return bb.queued() == 0; }));
}

std::vector<uint32_t> dumpFrames(const char* path, Mark* mark, bool* exact, bool* flagged) {
  std::vector<uint32_t> seqs;
  RecordingReader rd;
  fw::ErrorText e;
  EXPECT_EQ(rd.open(path, &e), Status::Ok) << e.text;
  *flagged = (rd.fileFlags() & kFileFlagBlackBox) != 0;
  *exact = true;
  auto f = testutil::reservedFrame();
  ReadItem it;
  Status s;
  while ((s = rd.next(it, &e)) == Status::Ok) {
    if (it.type == kChunkMark) *mark = it.mark;
    if (it.type != kChunkFrame) continue;
    seqs.push_back(rd.meta().seq);
    syntheticFrame(rd.meta().seq, 16, 12, *f);
    *exact = *exact && samePlanes(f->view(), rd.view()) && rd.meta().t_receive_ns == 1000 + rd.meta().seq;
  }
  EXPECT_EQ(s, Status::NotReady) << e.text;
  return seqs;
}

TEST(BlackBox, DumpsThePrefixTheLastSecondsAndThePostTriggerFrames) {
  TempDir d;
  BlackBoxConfig c;
  c.seconds = 0.5f;  // frames at 45 ms: the trigger frame and the 11 before it
  c.post_frames = 3;
  c.prefix_frames = 4;
  BlackBox bb(c);
  fw::ErrorText e;
  ASSERT_EQ(bb.start(d.dir().c_str(), testInfo(), oddParams(), &e), Status::Ok) << e.text;
  auto f = testutil::reservedFrame();
  for (uint32_t i = 0; i <= 20; ++i) pushBb(bb, i, *f);
  ASSERT_TRUE(bb.trigger(MarkReason::DeadlineMiss, 20, 20 * 45'000'000LL));
  EXPECT_FALSE(bb.trigger(MarkReason::TrackingLost, 20, 20 * 45'000'000LL)) << "coalesced into the pending one";
  for (uint32_t i = 21; i <= 40; ++i) pushBb(bb, i, *f);
  ASSERT_TRUE(waitFor([&] { return bb.counters().dumps == 1 && !bb.busy(); }));
  ASSERT_EQ(bb.stop(&e), Status::Ok) << e.text;
  const BlackBoxCounters k = bb.counters();
  EXPECT_EQ(k.triggers, 1u);
  EXPECT_EQ(k.coalesced, 1u);
  EXPECT_EQ(k.frames_dropped, 0u);
  EXPECT_EQ(k.prefix_frames, 4u);
  char path[256];
  bb.lastDump(path, sizeof path);
  EXPECT_EQ(std::string(path), d.path("blackbox-000.brec"));
  Mark m;
  bool exact = false, flagged = false;
  const std::vector<uint32_t> seqs = dumpFrames(path, &m, &exact, &flagged);
  std::vector<uint32_t> want = {0, 1, 2, 3};
  for (uint32_t i = 9; i <= 23; ++i) want.push_back(i);  // t >= 20*45 - 500 ms = 400 ms: frame 9 on
  EXPECT_EQ(seqs, want);
  EXPECT_TRUE(exact) << "every frame bit-identical to what was pushed";
  EXPECT_TRUE(flagged);
  EXPECT_EQ(m.reason, MarkReason::DeadlineMiss);
  EXPECT_EQ(m.seq, 20u);
  EXPECT_EQ(m.pre_frames, 12u);
  EXPECT_EQ(m.post_frames, 3u);
}

TEST(BlackBox, RefusesAfterMaxDumpsAndEvictsForSpace) {
  TempDir d;
  BlackBoxConfig c;
  c.seconds = 10.0f;
  c.post_frames = 0;
  c.prefix_frames = 0;
  c.max_dumps = 1;
  c.history_bytes = payloadBytesFor(cfg::kTofPixels);  // the smallest allowed
  c.level = 0;                                         // raw 16x12 frames: 3896 bytes each, about 206 fit
  BlackBox bb(c);
  fw::ErrorText e;
  ASSERT_EQ(bb.start(d.dir().c_str(), testInfo(), oddParams(), &e), Status::Ok);
  auto f = testutil::reservedFrame();
  for (uint32_t i = 0; i < 260; ++i) pushBb(bb, i, *f);
  const BlackBoxCounters before = bb.counters();
  EXPECT_GT(before.frames_evicted_space, 0u);
  EXPECT_EQ(before.history_frames + before.frames_evicted_space, 260u);
  ASSERT_TRUE(bb.trigger(MarkReason::TrackingLost, 259, 259 * 45'000'000LL));
  ASSERT_TRUE(waitFor([&] { return bb.counters().dumps == 1 && !bb.busy(); }));
  EXPECT_FALSE(bb.trigger(MarkReason::TrackingLost, 259, 0));
  ASSERT_EQ(bb.stop(&e), Status::Ok);
  EXPECT_EQ(bb.counters().refused, 1u);
  Mark m;
  bool exact = false, flagged = false;
  const std::vector<uint32_t> seqs = dumpFrames(d.path("blackbox-000.brec").c_str(), &m, &exact, &flagged);
  ASSERT_EQ(seqs.size(), before.history_frames);
  EXPECT_EQ(seqs.back(), 259u);
  for (size_t i = 1; i < seqs.size(); ++i) EXPECT_EQ(seqs[i], seqs[i - 1] + 1);
  EXPECT_TRUE(exact);
}

TEST(BlackBox, StopWritesAPendingDumpAndBadConfigsAreRefused) {
  TempDir d;
  BlackBoxConfig c;
  c.post_frames = 100;  // never reached
  c.prefix_frames = 2;
  BlackBox bb(c);
  fw::ErrorText e;
  ASSERT_EQ(bb.start(d.dir().c_str(), testInfo(), oddParams(), &e), Status::Ok);
  auto f = testutil::reservedFrame();
  for (uint32_t i = 0; i < 6; ++i) pushBb(bb, i, *f);
  ASSERT_TRUE(bb.trigger(MarkReason::Manual, 5, 5 * 45'000'000LL));
  ASSERT_EQ(bb.stop(&e), Status::Ok);
  EXPECT_EQ(bb.counters().dumps, 1u);
  Mark m;
  bool exact = false, flagged = false;
  EXPECT_EQ(dumpFrames(d.path("blackbox-000.brec").c_str(), &m, &exact, &flagged),
            (std::vector<uint32_t>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(m.post_frames, 0u);
  BlackBox bad(c);
  EXPECT_EQ(bad.start(d.path("missing").c_str(), testInfo(), oddParams(), &e), Status::InvalidArg);
  BlackBoxConfig zero = c;
  zero.seconds = 0;
  BlackBox bz(zero);
  EXPECT_EQ(bz.start(d.dir().c_str(), testInfo(), oddParams(), &e), Status::InvalidArg);
}

// ---- replay -------------------------------------------------------------------------------------
struct LiveRun {
  std::vector<rt::FrameResult> results;
  std::vector<uint64_t> hash_after;  // ResultHash after each frame
  uint32_t hands = 0;
};

rt::PipelineParams simParams(const drv::sim::SimTofCamera& cam) {
  rt::PipelineParams p;
  p.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  p.camera_to_display = cam.cameraToDisplay();
  p.background_frames = 8;
  return p;
}

//! The pipeline live on the simulated camera while the recorder records (and optionally the black box
//! keeps) every frame, as the I/O side would hand them over.
LiveRun liveRun(const std::string& path, uint32_t frames, BlackBox* bb = nullptr, uint32_t trigger_at = 0) {
  LiveRun run;
  drv::ManualClock clock;
  auto cam = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
  auto f = testutil::reservedFrame();
  const rt::PipelineParams p = simParams(*cam);
  drv::PosixClock timing;
  auto pl = std::make_unique<rt::Pipeline>(p, timing);
  EXPECT_EQ(pl->reserveFor(cfg::kTofWidth, cfg::kTofHeight), fw::Status::Ok);
  RecorderConfig rc;
  Recorder rec(rc);
  fw::ErrorText e;
  EXPECT_EQ(rec.start(path.c_str(), cam->info(), p, &e), Status::Ok) << e.text;
  if (bb) {
    EXPECT_EQ(bb->start(std::string(path + ".d").c_str(), cam->info(), p, &e), Status::Ok) << e.text;
  }
  EXPECT_EQ(cam->startStream(), Status::Ok);
  rt::ResultHash h;
  int64_t t0 = clock.nowNs();
  for (uint32_t i = 0; i < frames; ++i) {
    clock.sleepUntilNs(t0 + int64_t{simFrameIndex(i, p.background_frames)} * cfg::kFramePeriodNs);
    EXPECT_EQ(cam->poll(*f), Status::Ok);
    pushWaiting(rec, *f, clock.nowNs());
    if (bb) {
      Status s;
      while ((s = bb->push(f->view(), clock.nowNs())) == Status::NoSpace) std::this_thread::yield();
      EXPECT_EQ(s, Status::Ok);
    }
    rt::FrameResult r;
    EXPECT_EQ(pl->processFrame(f->view(), r), Status::Ok);
    if (bb && i == trigger_at) {
      EXPECT_TRUE(bb->trigger(MarkReason::DeadlineMiss, r.seq, r.t_capture_ns));
    }
    run.hands += r.hand;
    h.add(r);
    run.results.push_back(r);
    run.hash_after.push_back(h.value());
  }
  EXPECT_EQ(rec.stop(&e), Status::Ok) << e.text;
  if (bb) {
    EXPECT_EQ(bb->stop(&e), Status::Ok) << e.text;
  }
  EXPECT_EQ(rec.counters().frames_written, frames);
  return run;
}

struct ReplayRun {
  std::vector<rt::FrameResult> results;
  uint64_t hash = 0;
  Status last = Status::Ok;
  std::string error;
};

ReplayRun replay(const std::string& path) {
  ReplayRun out;
  Replayer rp;
  fw::ErrorText e;
  out.last = rp.open(path.c_str(), &e);
  if (out.last != Status::Ok) {
    out.error = e.text;
    return out;
  }
  ReadItem it;
  rt::FrameResult r;
  bool is_frame = false;
  while ((out.last = rp.step(it, r, is_frame, &e)) == Status::Ok)
    if (is_frame) out.results.push_back(r);
  out.hash = rp.hash().value();
  if (out.last != Status::NotReady) out.error = e.text;
  return out;
}

bool sameBox(const rt::HandBox& a, const rt::HandBox& b) {
  auto f = [](float x, float y) { return std::memcmp(&x, &y, 4) == 0; };
  auto v = [&](hal::Vec3 x, hal::Vec3 y) { return f(x.x, y.x) && f(x.y, y.y) && f(x.z, y.z); };
  bool ok = v(a.centre, b.centre) && f(a.sphere_radius, b.sphere_radius) && a.points == b.points;
  for (int i = 0; i < 3; ++i)
    ok = ok && v(a.axes[i], b.axes[i]) && f(a.extents[i], b.extents[i]) && f(a.eigenvalues[i], b.eigenvalues[i]);
  for (int i = 0; i < 2; ++i) ok = ok && v(a.sphere_centres[i], b.sphere_centres[i]);
  return ok;
}

constexpr uint32_t kLiveFrames = 30;  // 8 background frames, then frames 130-151 of the hand script

TEST(Replay, ReproducesTheLiveRunBitForBitAndIsDeterministic) {
  TempDir d;
  const std::string p = d.path("live.brec");
  const LiveRun live = liveRun(p, kLiveFrames);
  ASSERT_GT(live.hands, 15u) << "the compared frames must contain a tracked hand";
  const ReplayRun a = replay(p);
  ASSERT_EQ(a.last, Status::NotReady) << a.error;
  ASSERT_EQ(a.results.size(), live.results.size());
  for (size_t i = 0; i < a.results.size(); ++i) {
    const rt::FrameResult &x = live.results[i], &y = a.results[i];
    EXPECT_EQ(x.seq, y.seq);
    EXPECT_EQ(x.hand, y.hand) << "frame " << i;
    EXPECT_EQ(x.state, y.state) << "frame " << i;
    EXPECT_TRUE(sameBox(x.raw, y.raw)) << "frame " << i;
    EXPECT_TRUE(sameBox(x.box, y.box)) << "frame " << i;
    EXPECT_TRUE(sameBox(x.box_display, y.box_display)) << "frame " << i;
  }
  EXPECT_EQ(a.hash, live.hash_after.back());
  const ReplayRun b = replay(p);
  EXPECT_EQ(b.hash, a.hash) << "the same recording, the same hash";
  std::printf("live and replayed hash: %016llx over %zu frames\n", (unsigned long long)a.hash, a.results.size());
}

TEST(Replay, ATruncatedRecordingReplaysItsPrefixExactly) {
  TempDir d;
  const std::string p = d.path("live.brec"), cut = d.path("cut.brec");
  const LiveRun live = liveRun(p, 14);
  const std::vector<uint8_t> bytes = readAll(p);
  // Chunk offsets from a clean read.
  std::vector<uint64_t> frame_end;  // byte offset just past each frame chunk
  {
    RecordingReader rd;
    fw::ErrorText e;
    ASSERT_EQ(rd.open(p.c_str(), &e), Status::Ok);
    ReadItem it;
    while (rd.next(it, &e) == Status::Ok)
      if (it.type == kChunkFrame) frame_end.push_back(rd.offset());
  }
  ASSERT_EQ(frame_end.size(), 14u);
  for (uint32_t k : {0u, 7u, 8u, 13u}) {
    // Cut inside frame k's chunk (k frames whole), and flip a byte inside it in a second copy.
    const uint64_t start = k == 0 ? frame_end[0] - 1000 : frame_end[k - 1];
    writeAll(cut, bytes.data(), start + (frame_end[k] - start) / 2);
    ReplayRun r = replay(cut);
    EXPECT_EQ(r.last, Status::BadData);
    EXPECT_NE(r.error.find("truncated"), std::string::npos) << r.error;
    ASSERT_EQ(r.results.size(), k);
    if (k > 0) {
      EXPECT_EQ(r.hash, live.hash_after[k - 1]);
    }
    std::vector<uint8_t> flipped = bytes;
    flipped[start + (frame_end[k] - start) / 3] ^= 0x10;
    writeAll(cut, flipped.data(), flipped.size());
    r = replay(cut);
    EXPECT_EQ(r.last, Status::BadData);
    EXPECT_NE(r.error.find("CRC mismatch"), std::string::npos) << r.error;
    ASSERT_EQ(r.results.size(), k);
    if (k > 0) {
      EXPECT_EQ(r.hash, live.hash_after[k - 1]);
    }
  }
}

TEST(Replay, ABlackBoxDumpLearnsTheSameBackgroundAndReplaysTheSameDetections) {
  TempDir d;
  const std::string p = d.path("live.brec");
  ASSERT_EQ(std::system(("mkdir -p '" + p + ".d'").c_str()), 0);
  BlackBoxConfig c;
  c.seconds = 0.3f;
  c.post_frames = 3;
  c.prefix_frames = 8;  // = simParams().background_frames
  BlackBox bb(c);
  const LiveRun live = liveRun(p, 30, &bb, 22);
  ASSERT_EQ(bb.counters().dumps, 1u);
  const ReplayRun r = replay(p + ".d/blackbox-000.brec");
  ASSERT_EQ(r.last, Status::NotReady) << r.error;
  // 8 prefix frames, then the 7 frames within 0.3 s before the trigger frame, and 3 after it.
  ASSERT_EQ(r.results.size(), 8u + 7u + 3u);
  uint32_t compared = 0, detected = 0;
  for (const rt::FrameResult& x : r.results) {
    const rt::FrameResult* y = nullptr;
    for (const auto& l : live.results)
      if (l.seq == x.seq) y = &l;
    ASSERT_NE(y, nullptr) << "frame " << x.seq << " was not in the live run";
    EXPECT_EQ(x.detected, y->detected) << "frame " << x.seq;
    EXPECT_EQ(x.counts.background, y->counts.background) << "same background: frame " << x.seq;
    EXPECT_TRUE(sameBox(x.raw, y->raw)) << "frame " << x.seq;
    ++compared;
    detected += x.detected;
  }
  EXPECT_GT(detected, 5u);
  std::printf("black-box dump: %u frames replayed, %u with a detection, raw boxes identical to the live run\n",
              compared, detected);
}

TEST(Replay, RefusesARecordedConfigurationThatDoesNotValidate) {
  TempDir d;
  const std::string p = d.path("a.brec");
  RecordingWriter w;
  fw::ErrorText e;
  ASSERT_EQ(w.create(p.c_str(), 0, &e), Status::Ok);
  rt::PipelineParams bad;
  bad.k = 0;
  ASSERT_EQ(w.writeStart(testInfo(), bad, &e), Status::Ok);
  ASSERT_EQ(w.close(&e), Status::Ok);
  Replayer rp;
  EXPECT_EQ(rp.open(p.c_str(), &e), Status::BadData);
  EXPECT_NE(std::strstr(e.text, "recorded configuration is invalid"), nullptr) << e.text;
}

}  // namespace
