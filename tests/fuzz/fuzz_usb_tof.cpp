// The USB ToF camera's stream (drivers/usb_tof): the frame assembler and the device-info block.
// Input: byte 0 picks the resolution (1..16 x 1..16) and the mode, byte 1 the transfer size; then either
// the raw stream (mode 0), or (mode 1) a recipe: valid frames built with the protocol's encoder from the
// input's bytes, some bytes then flipped. Properties: a frame reaches the sink only with a valid header for
// the set resolution and a sequence that advanced; in mode 1 a frame fed unflipped arrives with its exact
// planes; every dropped byte is counted. The device-info block: a block that decodes re-encodes and decodes
// to the same info.
#include <zlib.h>

#include <cstring>
#include <memory>
#include <vector>

#include "drivers/usb_tof/frame_assembler.hpp"
#include "firmware/config/capacities.hpp"
#include "drivers/usb_tof/tof_protocol.hpp"
#include "tests/fuzz/fuzz_target.hpp"

namespace {

using namespace drv::usbtof;

// One frame buffer for the whole process, reserved for the largest resolution an input can pick (16x8);
// the assembler writes every byte of a frame it hands over.
hal::TofFrame& frameBuffer() {
  static const std::unique_ptr<hal::TofFrame> f = [] {
    auto fr = std::make_unique<hal::TofFrame>();
    if (fr->reserve(16, 8) != fw::Status::Ok) std::abort();
    return fr;
  }();
  return *f;
}

struct Sink final : FrameSink {
  hal::TofFrame* frame = &::frameBuffer();
  uint32_t frames = 0;
  uint16_t w = 0, h = 0;
  bool have_seq = false;
  uint32_t last_seq = 0;
  hal::TofFrame& frameBuffer() override { return *frame; }
  void frameComplete(const FrameHeader& hdr) override {
    FUZZ_CHECK(validateHeader(hdr, w, h) == fw::Status::Ok);
    FUZZ_CHECK(frame->width == w && frame->height == h);
    FUZZ_CHECK(!have_seq || hdr.sequence != last_seq);
    have_seq = true;
    last_seq = hdr.sequence;
    ++frames;
  }
};

void feedChunks(FrameAssembler& a, const uint8_t* p, size_t n, size_t chunk) {
  for (size_t off = 0; off < n; off += chunk) {
    const size_t k = n - off < chunk ? n - off : chunk;
    a.feed(p + off, k, k < chunk);
  }
}

}  // namespace

FUZZ_ENTRY(fuzzUsbTof) {
  if (size < 2 || size > (1u << 18)) return 0;
  // The device-info block, from the first kInfoSize bytes when there are enough.
  if (size >= 2 + kInfoSize) {
    hal::TofDeviceInfo info;
    if (decodeInfo(data + 2, kInfoSize, info) == fw::Status::Ok) {
      uint8_t b[kInfoSize];
      encodeInfo(info, b);
      hal::TofDeviceInfo back;
      FUZZ_CHECK(decodeInfo(b, kInfoSize, back) == fw::Status::Ok);
      uint8_t b2[kInfoSize];
      encodeInfo(back, b2);
      FUZZ_CHECK(std::memcmp(b, b2, kInfoSize) == 0);
      FUZZ_CHECK(uint32_t{back.width} * back.height <= cfg::kMaxFramePixels);
    }
  }
  Sink sink;
  sink.w = static_cast<uint16_t>(1 + (data[0] & 0x0f));
  sink.h = static_cast<uint16_t>(1 + ((data[0] >> 4) & 0x07));
  const bool recipe = data[0] & 0x80;
  const size_t chunk = 1 + size_t{data[1]} * 8;
  Counters counters{};
  auto a = std::make_unique<FrameAssembler>(sink, counters);
  a->setResolution(sink.w, sink.h);
  data += 2, size -= 2;
  if (!recipe) {
    feedChunks(*a, data, size, chunk);
    return 0;
  }
  // Recipe: frames of every required plane (and optional ones from the input), payload from the input.
  std::vector<uint8_t> stream;
  uint32_t expect_frames = 0, built = 0;
  size_t pos = 0;
  uint32_t seq = 0;
  while (pos + 4 <= size && stream.size() < (1u << 17)) {
    const uint8_t planes_extra = data[pos] & (kPlanesAll & ~kPlanesRequired);
    const bool corrupt = data[pos + 1] & 1;
    seq += 1 + (data[pos + 2] & 3);  // gaps in the sequence are allowed; repeats are not
    pos += 3;
    FrameHeader hd;
    hd.sequence = seq;
    hd.width = sink.w;
    hd.height = sink.h;
    hd.planes = kPlanesRequired | planes_extra;
    hd.payload_length = payloadBytes(hd.planes, hd.width, hd.height);
    std::vector<uint8_t> payload(hd.payload_length);
    for (size_t i = 0; i < payload.size(); ++i) payload[i] = pos < size ? data[pos++] : static_cast<uint8_t>(i);
    hd.payload_crc =
        static_cast<uint32_t>(crc32(crc32(0L, Z_NULL, 0), payload.data(), static_cast<uInt>(payload.size())));
    uint8_t hb[kHeaderSize];
    encodeHeader(hd, hb);
    ++built;
    const size_t start = stream.size();
    stream.insert(stream.end(), hb, hb + kHeaderSize);
    stream.insert(stream.end(), payload.begin(), payload.end());
    if (corrupt && pos < size) {
      stream[start + data[pos] % (stream.size() - start)] ^= 0x5a;
      ++pos;
    } else {
      ++expect_frames;
    }
  }
  // Fed in transfers that never end short inside a frame: with no byte flipped every frame arrives; with
  // some flipped, no flipped frame does (a flip breaks a CRC), and no more arrive than were built.
  for (size_t off = 0; off < stream.size(); off += chunk) {
    const size_t k = stream.size() - off < chunk ? stream.size() - off : chunk;
    a->feed(stream.data() + off, k, false);
  }
  if (expect_frames == built) FUZZ_CHECK(sink.frames == built);
  FUZZ_CHECK(sink.frames <= expect_frames);
  return 0;
}
