// The Kinect v2 depth stream (drivers/kinect2): the isochronous frame assembler.
// Input: byte 0 picks the packet size; then a recipe of 3-byte steps (op, a, b), each one sub-packet or
// stream event: a whole sub-packet (sequence advanced by a % 3, image b % 10), one with a footer byte
// changed, one with a packet reported failed, one with a packet cut short, an empty packet, a run of filler
// bytes, a restart. Every image carries a tag of the sequence and image number its footer claims.
// Properties: a frame is handed on only whole, every image in it tagged with the frame's sequence and its
// own place (never a mix of sequences, never a stale or partial image), at most one frame per ten accepted
// sub-packets, the byte and packet counters exact.
#include <cstring>
#include <memory>
#include <vector>

#include "drivers/kinect2/iso_assembler.hpp"
#include "tests/fuzz/fuzz_target.hpp"

namespace {

using namespace kinect2;

IsoFrameAssembler& assembler() {
  static const std::unique_ptr<IsoFrameAssembler> a = [] {
    auto p = std::make_unique<IsoFrameAssembler>();
    if (p->reserve() != fw::Status::Ok) std::abort();
    return p;
  }();
  return *a;
}

std::vector<uint8_t>& scratch() {
  static std::vector<uint8_t> s(kSubPacketBytes);
  return s;
}

void put32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
uint32_t get32(const uint8_t* p) {
  return p[0] | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) | (uint32_t{p[3]} << 24);
}

// Fills the scratch sub-packet: footer (seq, sub), optionally one footer byte xor-ed, then the image tagged
// with what the footer now says.
void build(uint32_t seq, uint32_t sub, int flip_at, uint8_t flip) {
  uint8_t* sp = scratch().data();
  SubPacketFooter f;
  f.magic1 = 9;
  f.timestamp = seq * 33;
  f.sequence = seq;
  f.subsequence = sub;
  f.length = kImageBytes;
  encodeFooter(f, sp + kImageBytes);
  if (flip_at >= 0) sp[kImageBytes + flip_at] ^= flip;
  const SubPacketFooter g = decodeFooter(sp + kImageBytes);
  std::memset(sp, static_cast<int>((g.sequence * 10 + g.subsequence) & 0x7f), kImageBytes);
  put32(sp, g.sequence);
  put32(sp + 4, g.subsequence);
  put32(sp + kImageBytes - 4, g.sequence);
}

struct Totals {
  uint64_t packets = 0, bytes = 0, frames = 0;
};

void checkFrame(const IsoFrameAssembler& a) {
  const uint8_t* fr = a.frame();
  FUZZ_CHECK(fr != nullptr);
  for (uint32_t k = 0; k < kImagesPerFrame; ++k) {
    const uint8_t* img = fr + std::size_t{k} * kImageBytes;
    FUZZ_CHECK(get32(img) == a.frameSequence());
    FUZZ_CHECK(get32(img + 4) == k);
    FUZZ_CHECK(get32(img + kImageBytes - 4) == a.frameSequence());
    FUZZ_CHECK(img[kImageBytes / 2] == ((a.frameSequence() * 10 + k) & 0x7f));
  }
}

bool feed(IsoFrameAssembler& a, const uint8_t* p, size_t n, Totals& t) {
  ++t.packets;
  t.bytes += n;
  const bool done = a.feed(p, n);
  if (done) {
    ++t.frames;
    checkFrame(a);
  }
  return done;
}

// Feeds the scratch sub-packet cut into `packet`-byte packets; packet `fail` reported failed instead,
// packet `cut` shortened by `cut_by` bytes.
void send(IsoFrameAssembler& a, size_t packet, int fail, int cut, size_t cut_by, Totals& t) {
  const std::vector<uint8_t>& sp = scratch();
  int k = 0;
  for (size_t off = 0; off < sp.size(); off += packet, ++k) {
    size_t n = sp.size() - off < packet ? sp.size() - off : packet;
    if (k == fail) {
      a.packetLost();
      continue;
    }
    if (k == cut) n = n > cut_by ? n - cut_by : 0;
    feed(a, sp.data() + off, n, t);
  }
}

}  // namespace

FUZZ_ENTRY(fuzzKinect2) {
  if (size < 1) return 0;
  IsoFrameAssembler& a = assembler();
  a.restart();
  const AssemblerCounters before = a.counters();
  static const size_t kSizes[4] = {0x8400, 1001, 65536, 30000};
  const size_t packet = kSizes[data[0] & 3];
  Totals t;
  uint32_t seq = 1000;
  static const uint8_t kFiller[1024] = {};
  size_t steps = 0;
  for (size_t i = 1; i + 3 <= size && steps < 48; i += 3, ++steps) {
    const uint8_t op = data[i], x = data[i + 1], y = data[i + 2];
    switch (op % 8) {
      case 0:
      case 1:
        seq += x % 3;
        build(seq, y % 10, -1, 0);
        send(a, packet, -1, -1, 0, t);
        break;
      case 2:
        build(seq, y % 10, x % 24, static_cast<uint8_t>(y | 1));
        send(a, packet, -1, -1, 0, t);
        break;
      case 3:
        build(seq, y % 10, -1, 0);
        send(a, packet, x % 10, -1, 0, t);
        break;
      case 4:
        build(seq, y % 10, -1, 0);
        send(a, packet, -1, x % 10, size_t{y} + 1, t);
        break;
      case 5: feed(a, nullptr, 0, t); break;
      case 6: feed(a, kFiller, size_t{x} * 4, t); break;
      case 7: a.restart(); break;
    }
  }
  const AssemblerCounters& c = a.counters();
  FUZZ_CHECK(c.packets - before.packets == t.packets);
  FUZZ_CHECK(c.bytes - before.bytes == t.bytes);
  FUZZ_CHECK(c.frames - before.frames == t.frames);
  FUZZ_CHECK((c.frames - before.frames) * kImagesPerFrame <= c.subpackets - before.subpackets);
  return 0;
}
