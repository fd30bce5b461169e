// Time per webcam frame of the face tracker: full-frame acquisition and tracking around the last face,
// at 640x480 and 320x240, for each compiled-in cascade. The frame is a labelled group photo
// (shared/data/faces, 500x375) centred on a mid-grey 640x480 canvas; 320x240 is that frame halved.
#include <benchmark/benchmark.h>

#include <memory>
#include <string>
#include <vector>

#include "firmware/io/pgm.hpp"
#include "rt_pipeline/face/face_tracker.hpp"

namespace {

const rt::face::Cascade* const kCascades[] = {&rt::face::kHaarFrontalFaceAlt, &rt::face::kLbpFrontalFace,
                                              &rt::face::kHaarFrontalFaceDefault};

// The 640x480 frame (index 0) and the 320x240 one (index 1); empty when the data is missing.
const std::vector<uint8_t>& frame(int half) {
  static std::vector<uint8_t> f[2];
  static bool loaded = false;
  if (!loaded) {
    loaded = true;
    fw::io::Image8 img;
    fw::ErrorText err;
    const std::string path = std::string(BACKREACH_DATA_DIR) + "/faces/pgm/2008_001322.pgm";
    if (fw::io::readPgm(path.c_str(), &img, &err) == fw::Status::Ok && img.width <= 640 && img.height <= 480) {
      f[0].assign(640 * 480, 110);
      const uint32_t ox = (640 - img.width) / 2, oy = (480 - img.height) / 2;
      for (uint32_t y = 0; y < img.height; ++y)
        for (uint32_t x = 0; x < img.width; ++x) f[0][(oy + y) * 640 + ox + x] = img.pixels[y * img.width + x];
      f[1].resize(320 * 240);
      for (uint32_t y = 0; y < 240; ++y)
        for (uint32_t x = 0; x < 320; ++x) {
          const uint8_t* p = &f[0][(2 * y) * 640 + 2 * x];
          f[1][y * 320 + x] = static_cast<uint8_t>((p[0] + p[1] + p[640] + p[641] + 2) / 4);
        }
    }
  }
  return f[half];
}

// args: cascade index, half (0: 640x480, 1: 320x240), tracking (0: full frame, 1: tracking)
void BM_FaceFrame(benchmark::State& state) {
  const rt::face::Cascade& c = *kCascades[state.range(0)];
  const int half = static_cast<int>(state.range(1));
  const bool tracking = state.range(2) != 0;
  const auto& px = frame(half);
  if (px.empty()) {
    state.SkipWithError("no shared/data/faces/pgm/2008_001322.pgm");
    return;
  }
  const uint32_t w = half ? 320 : 640, h = half ? 240 : 480;
  const rt::face::GrayView v{px.data(), w, h, w};
  rt::face::FaceTrackerParams p;
  p.acquire.min_size = half ? 20 : 40;  // the kiosk's nearest-viewer range: a face of 0.15 m up to 2 m away
  auto tracker = std::make_unique<rt::face::FaceTracker>();
  if (tracker->init(c, p) != fw::Status::Ok) {
    state.SkipWithError("cascade refused");
    return;
  }
  rt::face::FaceObservation obs;
  if (tracking) {
    (void)tracker->update(v, &obs);
    if (!obs.found) {
      state.SkipWithError("no face acquired to track");
      return;
    }
  }
  uint64_t windows = 0, found = 0;
  for (auto _ : state) {
    if (!tracking) tracker->reset();
    (void)tracker->update(v, &obs);
    windows += obs.stats.windows;
    found += obs.found;
    benchmark::DoNotOptimize(obs);
  }
  state.counters["windows"] = benchmark::Counter(static_cast<double>(windows), benchmark::Counter::kAvgIterations);
  state.counters["found"] = benchmark::Counter(static_cast<double>(found), benchmark::Counter::kAvgIterations);
  state.SetLabel(std::string(c.name) + (half ? " 320x240" : " 640x480") + (tracking ? " tracking" : " full-frame"));
}

BENCHMARK(BM_FaceFrame)
    ->ArgsProduct({
        {0, 1, 2},
        {0, 1 },
        {0, 1}
})
    ->ArgNames({"cascade", "half", "track"})
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
