// Throughput of the USB ToF frame assembler (header checks, payload copy into the frame, CRC-32) on whole
// 200x200 six-plane frames (800,064 bytes) in 64 KiB transfers: the I/O thread's cost per frame.
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "tests/reserved_frame.hpp"
#include "drivers/usb_tof/frame_assembler.hpp"

namespace {

namespace dp = drv::usbtof;

class Sink : public dp::FrameSink {
 public:
  hal::TofFrame& frameBuffer() override { return *f; }
  void frameComplete(const dp::FrameHeader&) override { ++done; }
  std::unique_ptr<hal::TofFrame> f = testutil::reservedFrame();
  uint64_t done = 0;
};

void BM_AssembleFrame(benchmark::State& state) {
  const size_t chunk = static_cast<size_t>(state.range(0));
  auto src = testutil::reservedFrame();
  for (uint32_t i = 0; i < cfg::kTofPixels; ++i) src->z[i] = 0.5f + float(i % 97) * 1e-3f;
  const uint32_t n = dp::payloadBytes(dp::kPlanesAll, 200, 200);
  std::vector<uint8_t> wire(dp::kHeaderSize + n);
  (void)dp::encodePayload(*src, dp::kPlanesAll, wire.data() + dp::kHeaderSize, n);
  dp::FrameHeader h;
  h.width = 200;
  h.height = 200;
  h.planes = dp::kPlanesAll;
  h.payload_length = n;
  h.payload_crc = dp::crc32Update(0, wire.data() + dp::kHeaderSize, n);
  dp::Counters counters;
  Sink sink;
  dp::FrameAssembler a(sink, counters);
  uint32_t seq = 0;
  for (auto _ : state) {
    h.sequence = seq++;
    dp::encodeHeader(h, wire.data());
    for (size_t pos = 0; pos < wire.size(); pos += chunk) {
      const size_t len = std::min(chunk, wire.size() - pos);
      a.feed(wire.data() + pos, len, len < chunk);
    }
  }
  if (sink.done != seq) state.SkipWithError("frames were dropped");
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(wire.size()));
}
BENCHMARK(BM_AssembleFrame)->Arg(16 * 1024)->Arg(64 * 1024)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
