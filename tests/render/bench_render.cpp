// Renderer benchmarks at the kiosk's resolution (800x480): one anaglyph frame of the stand-in scene with
// the hand in the wall (24 dice, two spheres, box, 240 points, overlay), from render() to the GPU fence,
// in each mode; the same plus readback; and the Y4M conversion of one frame. Real time, because llvmpipe
// rasterises on its own threads.
//   build/bin/bench_render --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <cstdio>
#include <memory>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "render/egl_headless.hpp"
#include "render/renderer.hpp"
#include "render/standin.hpp"
#include "render/y4m_writer.hpp"

namespace {

constexpr uint32_t kW = 800, kH = 480;

struct Fixture {
  render::HeadlessSurface surface;
  drv::PosixClock clock;
  std::unique_ptr<render::Renderer> renderer;
  std::unique_ptr<rt::SceneSnapshot> scene = std::make_unique<rt::SceneSnapshot>();
  bool ok = false;
  Fixture() {
    render::HeadlessConfig hc;
    hc.width = kW;
    hc.height = kH;
    fw::ErrorText err;
    if (surface.open(hc, &err) != fw::Status::Ok) {
      std::fprintf(stderr, "bench_render: %s\n", err.text);
      return;
    }
    renderer = std::make_unique<render::Renderer>(clock);
    render::RenderConfig rc;
    rc.gpu_wait_ns = 1'000'000'000;  // measure the frame, not the kiosk's drop rule
    if (renderer->init(rc, surface, &err) != fw::Status::Ok) {
      std::fprintf(stderr, "bench_render: %s\n", err.text);
      return;
    }
    auto gen = std::make_unique<render::StandInScene>();
    for (int f = 0; f <= 250; ++f) gen->step(scene.get());
    ok = true;
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

void BM_Frame(benchmark::State& state, render::AnaglyphMode mode, bool readback) {
  Fixture& fx = fixture();
  if (!fx.ok) {
    state.SkipWithError("no headless EGL context");
    return;
  }
  fx.renderer->setMode(mode);
  const rt::EyePositions eyes = render::scriptedEyes(250);
  std::vector<uint8_t> rgb(std::size_t{kW} * kH * 3);
  render::FrameStats fs;
  for (int i = 0; i < 3; ++i) (void)fx.renderer->render(*fx.scene, eyes, &fs);  // shader variants
  double submit = 0;
  for (auto _ : state) {
    if (fx.renderer->render(*fx.scene, eyes, &fs) != fw::Status::Ok) state.SkipWithError("render failed");
    submit += static_cast<double>(fs.submit_ns);
    if (readback) {
      fw::ErrorText err;
      if (fx.surface.readRgb(rgb.data(), rgb.size(), &err) != fw::Status::Ok) state.SkipWithError(err.text);
      benchmark::DoNotOptimize(rgb.data());
    }
  }
  state.counters["submit_ms"] = benchmark::Counter(submit / 1e6 / static_cast<double>(state.iterations()));
  state.counters["draw_calls"] = fs.draw_calls;
}

void BM_Y4mFrame(benchmark::State& state, render::Chroma chroma) {
  std::vector<uint8_t> rgb(std::size_t{kW} * kH * 3);
  for (std::size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>(i * 31);
  render::Y4mWriter w;
  fw::ErrorText err;
  if (w.open("/dev/null", kW, kH, 200, 9, chroma, &err) != fw::Status::Ok) {
    state.SkipWithError(err.text);
    return;
  }
  for (auto _ : state) {
    if (w.writeFrame(rgb.data(), rgb.size(), &err) != fw::Status::Ok) state.SkipWithError(err.text);
  }
  (void)w.close(&err);
}

}  // namespace

BENCHMARK_CAPTURE(BM_Frame, colour_mask, render::AnaglyphMode::ColourMask, false)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Frame, dubois, render::AnaglyphMode::Dubois, false)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Frame, colour_mask_readback, render::AnaglyphMode::ColourMask, true)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Y4mFrame, c420, render::Chroma::C420)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Y4mFrame, c444, render::Chroma::C444)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
