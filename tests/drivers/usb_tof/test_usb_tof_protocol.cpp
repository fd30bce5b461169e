// The USB ToF protocol codec and the frame assembler, without USB: byte streams built with the protocol's
// encoders, cut into transfers and damaged in every way the assembler must survive.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include "tests/reserved_frame.hpp"
#include "drivers/usb_tof/frame_assembler.hpp"
#include "drivers/usb_tof/tof_protocol.hpp"

namespace {

namespace dp = drv::usbtof;

// A frame whose every plane depends on `seed`: distinct frames have distinct content CRCs.
std::unique_ptr<hal::TofFrame> patternFrame(uint32_t seed) {
  auto f = testutil::reservedFrame();
  for (uint32_t i = 0; i < cfg::kTofPixels; ++i) {
    const uint32_t v = (i * 2654435761u) ^ (seed * 40503u);
    f->amplitude[i] = static_cast<uint16_t>(v);
    f->grey[i] = static_cast<uint16_t>(v >> 16);
    f->distance_m[i] = 0.2f + float(v % 1000) * 1e-3f;
    f->x[i] = float(int(v % 200) - 100) * 1e-3f;
    f->y[i] = float(int((v >> 8) % 200) - 100) * 1e-3f;
    f->z[i] = 0.3f + float((v >> 4) % 500) * 1e-3f;
  }
  return f;
}

// header + payload of frame `seq` with content from `f`.
std::vector<uint8_t> encodeFrame(const hal::TofFrame& f, uint32_t seq, uint32_t planes = dp::kPlanesAll) {
  const uint32_t n = dp::payloadBytes(planes, f.width, f.height);
  std::vector<uint8_t> out(dp::kHeaderSize + n);
  EXPECT_EQ(dp::encodePayload(f, planes, out.data() + dp::kHeaderSize, n), n);
  dp::FrameHeader h;
  h.sequence = seq;
  h.timestamp_us = uint64_t{seq} * 45'000;
  h.width = f.width;
  h.height = f.height;
  h.planes = planes;
  h.payload_length = n;
  h.payload_crc = dp::crc32Update(0, out.data() + dp::kHeaderSize, n);
  dp::encodeHeader(h, out.data());
  return out;
}

// Keeps what reached it: the CRC of every completed frame, in order.
class RecordingSink : public dp::FrameSink {
 public:
  RecordingSink() : frame_(testutil::reservedFrame()) {}
  hal::TofFrame& frameBuffer() override { return *frame_; }
  void frameComplete(const dp::FrameHeader& h) override {
    crcs.push_back(dp::frameContentCrc(*frame_));
    seqs.push_back(h.sequence);
    EXPECT_EQ(frame_->seq, h.sequence);
  }
  const hal::TofFrame& last() const { return *frame_; }
  std::vector<uint32_t> crcs;
  std::vector<uint32_t> seqs;

 private:
  std::unique_ptr<hal::TofFrame> frame_;
};

// Feeds `bytes` in transfers of `chunk` bytes; the last transfer of the unit is short (or a ZLP follows).
void feedUnit(dp::FrameAssembler& a, const std::vector<uint8_t>& bytes, size_t chunk) {
  size_t pos = 0;
  while (pos < bytes.size()) {
    const size_t n = std::min(chunk, bytes.size() - pos);
    a.feed(bytes.data() + pos, n, n < chunk);
    pos += n;
    if (pos == bytes.size() && n == chunk) a.feed(nullptr, 0, true);  // zero-length packet
  }
}

struct Fixture {
  dp::Counters counters;
  RecordingSink sink;
  dp::FrameAssembler asm_{sink, counters};
  std::unique_ptr<hal::TofFrame> f[4] = {patternFrame(1), patternFrame(2), patternFrame(3), patternFrame(4)};
  uint32_t crc(int i) const { return dp::frameContentCrc(*f[i]); }
};

// ---- Codec --------------------------------------------------------------------------------------------------

TEST(UsbTofProtocol, HeaderRoundTripsAndItsCrcCatchesEveryFlippedBit) {
  dp::FrameHeader h;
  h.sequence = 0x01020304;
  h.timestamp_us = 0x1122334455667788ull;
  h.width = 200;
  h.height = 200;
  h.planes = dp::kPlanesAll;
  h.payload_length = dp::payloadBytes(dp::kPlanesAll, 200, 200);
  h.payload_crc = 0xdeadbeef;
  uint8_t b[dp::kHeaderSize];
  dp::encodeHeader(h, b);
  // Little-endian on the wire, magic "BRTF".
  EXPECT_EQ(std::memcmp(b, "BRTF", 4), 0);
  EXPECT_EQ(b[8], 0x04);
  EXPECT_EQ(b[11], 0x01);
  dp::FrameHeader d;
  ASSERT_EQ(dp::decodeHeader(b, d), fw::Status::Ok);
  EXPECT_EQ(d.sequence, h.sequence);
  EXPECT_EQ(d.timestamp_us, h.timestamp_us);
  EXPECT_EQ(d.payload_length, 800000u);
  EXPECT_EQ(d.payload_crc, h.payload_crc);
  EXPECT_EQ(dp::validateHeader(d, 200, 200), fw::Status::Ok);
  for (uint32_t bit = 0; bit < dp::kHeaderSize * 8; ++bit) {
    uint8_t c[dp::kHeaderSize];
    std::memcpy(c, b, sizeof c);
    c[bit / 8] ^= static_cast<uint8_t>(1u << (bit % 8));
    EXPECT_EQ(dp::decodeHeader(c, d), fw::Status::BadData) << "bit " << bit;
  }
}

TEST(UsbTofProtocol, ValidateRejectsEveryOutOfLimitField) {
  dp::FrameHeader good;
  good.width = 200;
  good.height = 200;
  good.planes = dp::kPlanesAll;
  good.payload_length = dp::payloadBytes(good.planes, 200, 200);
  ASSERT_EQ(dp::validateHeader(good, 200, 200), fw::Status::Ok);
  auto bad = [&](auto mutate) {
    dp::FrameHeader h = good;
    mutate(h);
    return dp::validateHeader(h, 200, 200);
  };
  EXPECT_EQ(bad([](dp::FrameHeader& h) { h.version = 2; }), fw::Status::BadData);
  EXPECT_EQ(bad([](dp::FrameHeader& h) { h.header_size = 65; }), fw::Status::BadData);
  EXPECT_EQ(bad([](dp::FrameHeader& h) { h.width = 199; }), fw::Status::BadData);
  EXPECT_EQ(bad([](dp::FrameHeader& h) { h.height = 0; }), fw::Status::BadData);
  EXPECT_EQ(bad([](dp::FrameHeader& h) { h.planes = dp::kPlanesAll | 0x40; }), fw::Status::BadData);
  EXPECT_EQ(bad([](dp::FrameHeader& h) { h.planes = dp::kPlaneAmplitude | dp::kPlaneX | dp::kPlaneY; }),
            fw::Status::BadData);  // z missing
  EXPECT_EQ(bad([](dp::FrameHeader& h) { h.payload_length = 0xfffffff0u; }), fw::Status::BadData);
  EXPECT_EQ(bad([](dp::FrameHeader& h) { h.payload_length -= 1; }), fw::Status::BadData);
  // A larger resolution than the HAL's ceiling (cfg::kMaxFramePixels) is refused even when the device claims it.
  dp::FrameHeader big = good;
  big.width = 1400;
  big.height = 800;
  big.payload_length = dp::payloadBytes(big.planes, 1400, 800);
  static_assert(1400u * 800u > cfg::kMaxFramePixels);
  EXPECT_EQ(dp::validateHeader(big, 1400, 800), fw::Status::BadData);
  // Required planes only is valid.
  dp::FrameHeader xyz = good;
  xyz.planes = dp::kPlanesRequired;
  xyz.payload_length = dp::payloadBytes(xyz.planes, 200, 200);
  EXPECT_EQ(dp::validateHeader(xyz, 200, 200), fw::Status::Ok);
}

TEST(UsbTofProtocol, DeviceInfoRoundTripsAndBadBlocksAreRefused) {
  hal::TofDeviceInfo in;
  std::strcpy(in.serial, "CAM-42");
  std::strcpy(in.firmware, "3.1.4");
  in.width = 200;
  in.height = 200;
  in.intrinsics = {180.f, 181.f, 99.5f, 100.5f};
  uint8_t b[dp::kInfoSize];
  dp::encodeInfo(in, b);
  hal::TofDeviceInfo out;
  ASSERT_EQ(dp::decodeInfo(b, dp::kInfoSize, out), fw::Status::Ok);
  EXPECT_STREQ(out.serial, "CAM-42");
  EXPECT_STREQ(out.firmware, "3.1.4");
  EXPECT_EQ(out.width, 200);
  EXPECT_FLOAT_EQ(out.intrinsics.cy, 100.5f);
  EXPECT_EQ(dp::decodeInfo(b, dp::kInfoSize - 1, out), fw::Status::BadData);  // short read
  uint8_t c[dp::kInfoSize];
  std::memcpy(c, b, sizeof c);
  c[20] ^= 1;
  EXPECT_EQ(dp::decodeInfo(c, dp::kInfoSize, out), fw::Status::BadData);  // CRC
  hal::TofDeviceInfo nan = in;
  nan.intrinsics.fx = std::numeric_limits<float>::quiet_NaN();
  dp::encodeInfo(nan, c);
  EXPECT_EQ(dp::decodeInfo(c, dp::kInfoSize, out), fw::Status::BadData);
  hal::TofDeviceInfo huge = in;
  huge.width = 2000;
  huge.height = 1000;  // above cfg::kMaxFramePixels
  dp::encodeInfo(huge, c);
  EXPECT_EQ(dp::decodeInfo(c, dp::kInfoSize, out), fw::Status::BadData);
  EXPECT_STREQ(out.serial, "CAM-42");  // untouched by the refused blocks
}

// ---- Assembler ------------------------------------------------------------------------------------------------

TEST(UsbTofAssembler, CleanStreamInAnyTransferSizeDeliversEveryFrameIntact) {
  for (size_t chunk : {size_t{1} << 16, size_t{512}, size_t{4096 + 512}, size_t{800064}}) {
    Fixture x;
    for (uint32_t s = 0; s < 4; ++s) feedUnit(x.asm_, encodeFrame(*x.f[s], s), chunk);
    ASSERT_EQ(x.sink.crcs.size(), 4u) << "chunk " << chunk;
    for (int i = 0; i < 4; ++i) EXPECT_EQ(x.sink.crcs[i], x.crc(i));
    const dp::CounterSnapshot c = x.counters.snapshot();
    EXPECT_EQ(c.frames, 4u);
    EXPECT_EQ(c.drops + c.crc_errors + c.partial_frames + c.resyncs + c.garbage_bytes + c.bad_headers, 0u);
  }
}

TEST(UsbTofAssembler, BackToBackFramesWithoutShortPacketsAndByteSizedPieces) {
  Fixture x;
  std::vector<uint8_t> all;
  for (uint32_t s = 0; s < 3; ++s) {
    const auto b = encodeFrame(*x.f[s], s);
    all.insert(all.end(), b.begin(), b.end());
  }
  // Uneven pieces, never a short packet.
  size_t pos = 0, step = 1;
  while (pos < all.size()) {
    const size_t n = std::min(step, all.size() - pos);
    x.asm_.feed(all.data() + pos, n, false);
    pos += n;
    step = step * 3 % 70001 + 1;
  }
  ASSERT_EQ(x.sink.crcs.size(), 3u);
  EXPECT_EQ(x.sink.crcs[2], x.crc(2));
}

TEST(UsbTofAssembler, GarbageBeforeAFrameIsSkippedAndCountedAsOneResync) {
  Fixture x;
  feedUnit(x.asm_, encodeFrame(*x.f[0], 0), 65536);
  std::vector<uint8_t> unit(777, 0x5a);
  unit[100] = 'B';  // partial magics inside the garbage
  unit[101] = 'R';
  unit[300] = 'B';
  const auto fr = encodeFrame(*x.f[1], 1);
  unit.insert(unit.end(), fr.begin(), fr.end());
  feedUnit(x.asm_, unit, 65536);
  ASSERT_EQ(x.sink.crcs.size(), 2u);
  EXPECT_EQ(x.sink.crcs[1], x.crc(1));
  const dp::CounterSnapshot c = x.counters.snapshot();
  EXPECT_EQ(c.resyncs, 1u);
  EXPECT_EQ(c.garbage_bytes, 777u);
  EXPECT_EQ(c.drops, 0u);
}

TEST(UsbTofAssembler, AChanceMagicInGarbageDoesNotHideTheRealFrameBehindIt) {
  Fixture x;
  // "BRTF" then 20 junk bytes, then the real frame: the fake header swallows the real magic, and only the
  // re-hunt of the bad header's bytes finds it.
  std::vector<uint8_t> unit = {'B', 'R', 'T', 'F'};
  for (int i = 0; i < 20; ++i) unit.push_back(static_cast<uint8_t>(0x90 + i));
  const auto fr = encodeFrame(*x.f[2], 0);
  unit.insert(unit.end(), fr.begin(), fr.end());
  feedUnit(x.asm_, unit, 65536);
  ASSERT_EQ(x.sink.crcs.size(), 1u);
  EXPECT_EQ(x.sink.crcs[0], x.crc(2));
  const dp::CounterSnapshot c = x.counters.snapshot();
  EXPECT_EQ(c.crc_errors, 1u);  // the fake header
  EXPECT_EQ(c.resyncs, 1u);
  EXPECT_EQ(c.frames, 1u);
}

TEST(UsbTofAssembler, PayloadCrcErrorDropsTheFrameAndTheConsumerNeverSeesIt) {
  Fixture x;
  feedUnit(x.asm_, encodeFrame(*x.f[0], 0), 65536);
  auto bad = encodeFrame(*x.f[1], 1);
  bad[dp::kHeaderSize + 12345] ^= 0x80;
  feedUnit(x.asm_, bad, 65536);
  feedUnit(x.asm_, encodeFrame(*x.f[2], 2), 65536);
  ASSERT_EQ(x.sink.crcs.size(), 2u);
  EXPECT_EQ(x.sink.crcs[0], x.crc(0));
  EXPECT_EQ(x.sink.crcs[1], x.crc(2));
  const dp::CounterSnapshot c = x.counters.snapshot();
  EXPECT_EQ(c.crc_errors, 1u);
  EXPECT_EQ(c.drops, 1u);  // counted once: not again as a sequence gap
  EXPECT_EQ(c.seq_gaps, 0u);
}

TEST(UsbTofAssembler, ShortPacketMidFrameDropsItAsPartialAndTheNextFrameIsClean) {
  Fixture x;
  auto cut = encodeFrame(*x.f[0], 0);
  cut.resize(dp::kHeaderSize + 5000);
  feedUnit(x.asm_, cut, 4096);
  EXPECT_FALSE(x.asm_.inFrame());
  feedUnit(x.asm_, encodeFrame(*x.f[1], 1), 4096);
  // A header cut inside itself, too.
  auto cut_hdr = encodeFrame(*x.f[2], 2);
  cut_hdr.resize(30);
  feedUnit(x.asm_, cut_hdr, 4096);
  feedUnit(x.asm_, encodeFrame(*x.f[3], 3), 4096);
  ASSERT_EQ(x.sink.crcs.size(), 2u);
  EXPECT_EQ(x.sink.crcs[0], x.crc(1));
  EXPECT_EQ(x.sink.crcs[1], x.crc(3));
  const dp::CounterSnapshot c = x.counters.snapshot();
  EXPECT_EQ(c.partial_frames, 2u);
  EXPECT_EQ(c.drops, 2u);
  EXPECT_EQ(c.seq_gaps, 0u);
}

TEST(UsbTofAssembler, AbsurdLengthIsRefusedBeforeAnyByteIsTrusted) {
  Fixture x;
  dp::FrameHeader h;
  h.width = 200;
  h.height = 200;
  h.planes = dp::kPlanesAll;
  h.payload_length = 0xfffffff0u;
  std::vector<uint8_t> unit(dp::kHeaderSize);
  dp::encodeHeader(h, unit.data());  // CRC-valid: only the limits catch it
  const auto fr = encodeFrame(*x.f[0], 0);
  unit.insert(unit.end(), fr.begin(), fr.end());
  feedUnit(x.asm_, unit, 65536);
  ASSERT_EQ(x.sink.crcs.size(), 1u);
  EXPECT_EQ(x.sink.crcs[0], x.crc(0));
  const dp::CounterSnapshot c = x.counters.snapshot();
  EXPECT_EQ(c.bad_headers, 1u);
  EXPECT_EQ(c.crc_errors, 0u);
}

TEST(UsbTofAssembler, SequenceJumpsCountMissingFramesAndStaleFramesAreDropped) {
  Fixture x;
  feedUnit(x.asm_, encodeFrame(*x.f[0], 10), 65536);
  feedUnit(x.asm_, encodeFrame(*x.f[1], 11), 65536);
  feedUnit(x.asm_, encodeFrame(*x.f[2], 15), 65536);  // 12..14 lost upstream
  feedUnit(x.asm_, encodeFrame(*x.f[3], 15), 65536);  // repeated: stale
  feedUnit(x.asm_, encodeFrame(*x.f[3], 3), 65536);   // backwards: stale
  ASSERT_EQ(x.sink.seqs.size(), 3u);
  EXPECT_EQ(x.sink.seqs[2], 15u);
  EXPECT_EQ(x.sink.crcs[2], x.crc(2));
  const dp::CounterSnapshot c = x.counters.snapshot();
  EXPECT_EQ(c.seq_gaps, 1u);
  EXPECT_EQ(c.seq_stale, 2u);
  EXPECT_EQ(c.drops, 3u + 2u);
  // Wrap-around is a normal advance; after reset() numbering may restart anywhere.
  Fixture y;
  feedUnit(y.asm_, encodeFrame(*y.f[0], 0xffffffffu), 65536);
  feedUnit(y.asm_, encodeFrame(*y.f[1], 0), 65536);
  y.asm_.reset();
  feedUnit(y.asm_, encodeFrame(*y.f[2], 0), 65536);
  EXPECT_EQ(y.sink.seqs.size(), 3u);
  EXPECT_EQ(y.counters.snapshot().drops, 0u);
}

TEST(UsbTofAssembler, PlanesTheDeviceDoesNotSendAreZero) {
  Fixture x;
  feedUnit(x.asm_, encodeFrame(*x.f[0], 0), 65536);  // fills every plane first
  feedUnit(x.asm_, encodeFrame(*x.f[1], 1, dp::kPlanesRequired), 65536);
  ASSERT_EQ(x.sink.seqs.size(), 2u);
  const hal::TofFrame& got = x.sink.last();
  EXPECT_EQ(got.z[777], x.f[1]->z[777]);
  uint64_t nonzero = 0;
  for (uint32_t i = 0; i < cfg::kTofPixels; ++i) nonzero += (got.amplitude[i] != 0) + (got.grey[i] != 0);
  EXPECT_EQ(nonzero, 0u);
}

TEST(UsbTofAssembler, ResolutionOtherThanTheDevicesIsRefused) {
  Fixture x;
  x.asm_.setResolution(160, 120);
  feedUnit(x.asm_, encodeFrame(*x.f[0], 0), 65536);
  EXPECT_EQ(x.sink.crcs.size(), 0u);
  EXPECT_EQ(x.counters.snapshot().bad_headers, 1u);
}

// Random damage of every kind, many times: whatever gets through must be one of the frames sent, intact.
TEST(UsbTofAssembler, RandomDamageNeverLetsACorruptedFrameThrough) {
  Fixture x;
  const uint32_t good[4] = {x.crc(0), x.crc(1), x.crc(2), x.crc(3)};
  uint64_t rng = 12345;
  auto rnd = [&] {
    rng = rng * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<uint32_t>(rng >> 33);
  };
  uint32_t delivered_expected_max = 0;
  for (uint32_t s = 0; s < 60; ++s) {
    auto b = encodeFrame(*x.f[s % 4], s);
    const uint32_t kind = rnd() % 6;
    if (kind == 1) b[rnd() % b.size()] ^= static_cast<uint8_t>(1u << (rnd() % 8));  // bit flip anywhere
    if (kind == 2) b.resize(rnd() % b.size());                                      // truncated
    if (kind == 3) {                                                                // garbage in front
      std::vector<uint8_t> g(rnd() % 3000);
      for (auto& v : g) v = static_cast<uint8_t>(rnd());
      b.insert(b.begin(), g.begin(), g.end());
    }
    if (kind == 4) {  // random bytes overwrite a run
      const size_t at = rnd() % b.size();
      for (size_t i = at; i < b.size() && i < at + 200; ++i) b[i] = static_cast<uint8_t>(rnd());
    }
    if (kind == 0 || kind == 5) ++delivered_expected_max;
    feedUnit(x.asm_, b, 512 * (1 + rnd() % 128));
  }
  for (uint32_t crc : x.sink.crcs) EXPECT_TRUE(crc == good[0] || crc == good[1] || crc == good[2] || crc == good[3]);
  // Each delivered frame's content matches its own sequence number's frame.
  for (size_t i = 0; i < x.sink.seqs.size(); ++i) EXPECT_EQ(x.sink.crcs[i], good[x.sink.seqs[i] % 4]);
  EXPECT_GE(x.sink.crcs.size(), delivered_expected_max);  // every undamaged frame got through
  const dp::CounterSnapshot c = x.counters.snapshot();
  EXPECT_EQ(c.frames, x.sink.crcs.size());
  EXPECT_GT(c.drops, 0u);
}

}  // namespace
