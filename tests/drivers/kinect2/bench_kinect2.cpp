// Kinect v2 frame path: the depth decoder on the full and the decimated grid, and the whole path from the
// isochronous packets of one frame through the assembler and the decoder to the HAL frame.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <vector>

#include "drivers/kinect2/depth_decoder.hpp"
#include "drivers/kinect2/iso_assembler.hpp"
#include "tests/drivers/kinect2/kinect2_scene.hpp"
#include "tests/drivers/kinect2/kinect2_stream.hpp"

namespace {

struct World {
  kinect2::DepthParams cam = kinect2_test::typicalParams();
  kinect2_test::Rays rays = kinect2_test::makeRays(cam);
  std::vector<uint8_t> p0 = kinect2_test::makeP0Answer(7);
  kinect2_test::Scene scene = kinect2_test::makeTestScene(rays);
  std::vector<uint8_t> raw = kinect2_test::renderRaw(scene, rays, p0, kinect2_test::SensorModel{});
};
const World& world() {
  static const World w;
  return w;
}

void BM_Decode(benchmark::State& st) {
  const World& w = world();
  kinect2::DepthDecoder dec;
  hal::TofFrame frame;
  kinect2::DecoderOptions opt;
  opt.decimate = st.range(0) != 0;
  if (dec.start(w.cam, w.p0.data(), w.p0.size(), opt, frame) != fw::Status::Ok) std::abort();
  for (auto _ : st) {
    if (dec.decode(w.raw.data(), w.raw.size(), frame) != fw::Status::Ok) std::abort();
    benchmark::DoNotOptimize(frame.z.data());
  }
  st.counters["pixels"] = frame.pixels();
}
BENCHMARK(BM_Decode)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_PacketsToFrame(benchmark::State& st) {
  const World& w = world();
  std::vector<std::vector<uint8_t>> sps;
  for (uint32_t s = 0; s < kinect2::kImagesPerFrame; ++s) sps.push_back(kinect2_test::subPacket(w.raw.data(), 0, s, 0));
  kinect2::IsoFrameAssembler a;
  if (a.reserve() != fw::Status::Ok) std::abort();
  kinect2::DepthDecoder dec;
  hal::TofFrame frame;
  kinect2::DecoderOptions opt;
  opt.decimate = st.range(0) != 0;
  if (dec.start(w.cam, w.p0.data(), w.p0.size(), opt, frame) != fw::Status::Ok) std::abort();
  uint32_t seq = 0;
  for (auto _ : st) {
    ++seq;
    bool done = false;
    for (uint32_t s = 0; s < kinect2::kImagesPerFrame; ++s) {
      // The footer's sequence advances per frame (bytes 12..15 of the footer).
      uint8_t* f = sps[s].data() + kinect2::kImageBytes + 12;
      for (int i = 0; i < 4; ++i) f[i] = static_cast<uint8_t>(seq >> (8 * i));
      done |= kinect2_test::feedSubPacket(a, sps[s], kinect2_test::kIsoPacketBytes, false);
    }
    if (!done || dec.decode(a.frame(), kinect2::kFrameBytes, frame) != fw::Status::Ok) std::abort();
    benchmark::DoNotOptimize(frame.z.data());
  }
}
BENCHMARK(BM_PacketsToFrame)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
