// Recording costs: frame encode/decode per codec and level (simulated frames, and the real SR305 frames of
// ../shared/data/sr305-hands as native Z16 counts and as the float planes made from them), the feeding
// side's push(), and the recorder's sustained write throughput (frames through the ring, compressed, written
// to a file in /tmp). The README's recording table comes from BM_Codec.
#include <benchmark/benchmark.h>
#include <dirent.h>
#include <unistd.h>

#include <string>
#include <vector>

#include <chrono>
#include <memory>
#include <thread>

#include "tests/reserved_frame.hpp"
#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/record/codec.hpp"
#include "firmware/base/back_project.hpp"
#include "firmware/io/depth_image.hpp"
#include "firmware/record/recorder.hpp"

namespace {

using namespace fw::rec;

const hal::TofFrame& handFrame() {
  static std::unique_ptr<hal::TofFrame> f = [] {
    drv::ManualClock clock;
    auto cam = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
    auto fr = testutil::reservedFrame();
    cam->render(200, *fr, nullptr);  // the hand in view
    return fr;
  }();
  return *f;
}

using FrameSet = std::vector<std::unique_ptr<hal::TofFrame>>;

//! 30 simulated frames of the moving hand (its float planes are the sim's own).
const FrameSet& simFrames() {
  static FrameSet s = [] {
    FrameSet v;
    drv::ManualClock clock;
    auto cam = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
    for (uint32_t i = 0; i < 30; ++i) {
      v.push_back(testutil::reservedFrame());
      cam->render(150 + 5 * i, *v.back(), nullptr);
    }
    return v;
  }();
  return s;
}

//! The SR305 frames as the UVC driver hands them over: Z16 counts (1 mm), x/y/z/distance made from them, no
//! infrared (the data set has none), no grey.
const FrameSet& sr305Frames() {
  static FrameSet s = [] {
    FrameSet v;
    const std::string root = std::string(BACKREACH_DATA_DIR) + "/sr305-hands";
    DIR* top = opendir(root.c_str());
    if (!top) return v;
    std::vector<std::string> files;
    while (dirent* d = readdir(top)) {
      if (d->d_name[0] == '.') continue;
      const std::string sub = root + "/" + d->d_name;
      if (DIR* in = opendir(sub.c_str())) {
        while (dirent* e = readdir(in))
          if (std::strstr(e->d_name, ".pgm")) files.push_back(sub + "/" + e->d_name);
        closedir(in);
      }
    }
    closedir(top);
    const hal::TofIntrinsics k{476.007f, 476.007f, 313.683f, 242.755f};
    for (const std::string& p : files) {
      fw::io::Image16 img;
      fw::ErrorText e;
      if (fw::io::readDepthImage(p.c_str(), &img, &e) != fw::Status::Ok || img.width != 640 || img.height != 480)
        continue;
      auto f = std::make_unique<hal::TofFrame>();
      if (f->reserve(640, 480) != fw::Status::Ok) continue;
      std::memcpy(f->depth.data(), img.pixels.data(), 640 * 480 * 2);
      fw::backProjectImage(f->depth.data(), 640, 480, k.fx, k.fy, k.cx, k.cy, 1.0f, f->x.data(), f->y.data(),
                           f->z.data(), f->distance_m.data());
      f->intrinsics = k;
      f->has_depth = true;
      f->depth_unit_mm = 1.0f;
      f->has_amplitude = false;
      f->has_grey = false;
      v.push_back(std::move(f));
    }
    return v;
  }();
  return s;
}

//! Args: frame set (0 simulated, 1 SR305), planes (0 float, 1 native), codec (1 zlib, 2 zstd), level.
//! The float form of an SR305 frame is what recordings held before native planes: x, y, z, distance and
//! the driver's zero grey plane.
void BM_Codec(benchmark::State& st) {
  const FrameSet& set = st.range(0) == 0 ? simFrames() : sr305Frames();
  if (set.empty()) {
    st.SkipWithError("skipped: no SR305 frames under BACKREACH_DATA_DIR/sr305-hands");
    return;
  }
  const bool native = st.range(1) != 0;
  const uint32_t px = set[0]->pixels();
  FrameEncoder enc(int(st.range(3)), Codec(st.range(2)));
  (void)enc.reserve(px);
  auto buf = std::make_unique<uint8_t[]>(payloadBytesFor(px));
  std::vector<hal::TofFrameView> views;
  for (const auto& f : set) {
    hal::TofFrameView v = f->view();
    if (!native) {
      if (v.depth) v.grey = f->grey.data();  // zeros, as the driver filled them
      v.depth = nullptr;
    }
    views.push_back(v);
  }
  uint64_t bytes = 0, frames = 0;
  size_t i = 0;
  for (auto _ : st) {
    const uint32_t n = enc.encode(views[i], 0, buf.get(), payloadBytesFor(px));
    benchmark::DoNotOptimize(n);
    bytes += n;
    ++frames;
    i = (i + 1) % views.size();
  }
  st.counters["bytes_per_frame"] = frames ? double(bytes) / double(frames) : 0;
  st.counters["planes_bytes"] = planeBytes(planesOf(views[0]), px);
}
//! The cases: each frame set in each of its plane forms (the simulated frames have only the float one), zlib
//! at levels 1, 3 and 6 and zstd at 1, 2 and 3.
void codecCases(benchmark::internal::Benchmark* b) {
  const int64_t zlib_levels[] = {1, 3, 6};
  const int64_t zstd_levels[] = {1, 2, 3};
  for (int64_t set = 0; set <= 1; ++set) {
    for (int64_t native = 0; native <= set; ++native) {
      for (const int64_t level : zlib_levels) b->Args({set, native, 1, level});
      for (const int64_t level : zstd_levels) b->Args({set, native, 2, level});
    }
  }
}
BENCHMARK(BM_Codec)->Apply(codecCases)->Unit(benchmark::kMillisecond);

void BM_EncodeFrame(benchmark::State& st) {
  FrameEncoder enc(int(st.range(0)), kCodecDeflate);
  (void)enc.reserve(cfg::kTofPixels);
  auto buf = std::make_unique<uint8_t[]>(payloadBytesFor(cfg::kTofPixels));
  uint32_t n = 0;
  for (auto _ : st) {
    n = enc.encode(handFrame().view(), 0, buf.get(), payloadBytesFor(cfg::kTofPixels));
    benchmark::DoNotOptimize(n);
  }
  st.SetBytesProcessed(int64_t(st.iterations()) * rawFrameBytes(cfg::kTofPixels));
  st.counters["stored_bytes"] = n;
  st.counters["ratio"] = double(n) / rawFrameBytes(cfg::kTofPixels);
}
BENCHMARK(BM_EncodeFrame)->Arg(0)->Arg(1)->Arg(3)->Arg(6)->Unit(benchmark::kMillisecond);

void BM_DecodeFrame(benchmark::State& st) {
  FrameEncoder enc(int(st.range(0)));
  (void)enc.reserve(cfg::kTofPixels);
  FrameDecoder dec;
  (void)dec.reserve(cfg::kTofPixels);
  auto buf = std::make_unique<uint8_t[]>(payloadBytesFor(cfg::kTofPixels));
  auto out = testutil::reservedFrame();
  const uint32_t n = enc.encode(handFrame().view(), 0, buf.get(), payloadBytesFor(cfg::kTofPixels));
  FrameMeta m;
  for (auto _ : st) benchmark::DoNotOptimize(dec.decode(buf.get(), n, *out, m, nullptr));
  st.SetBytesProcessed(int64_t(st.iterations()) * rawFrameBytes(cfg::kTofPixels));
}
BENCHMARK(BM_DecodeFrame)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

//! The I/O side's cost per frame: the copy into a ring slot and the hand-off (the ring is drained between
//! iterations, outside the timing).
void BM_RecorderPush(benchmark::State& st) {
  char path[] = "/tmp/bench-record-XXXXXX";
  const int fd = mkstemp(path);
  if (fd >= 0) close(fd);
  RecorderConfig c;
  Recorder rec(c);
  fw::ErrorText e;
  hal::TofDeviceInfo info;
  if (rec.start(path, info, rt::PipelineParams{}, &e) != fw::Status::Ok) {
    st.SkipWithError(e.text);
    return;
  }
  for (auto _ : st) {
    benchmark::DoNotOptimize(rec.push(handFrame().view(), 0));
    st.PauseTiming();
    while (rec.queued() > 0) std::this_thread::sleep_for(std::chrono::microseconds(100));
    st.ResumeTiming();
  }
  (void)rec.stop(&e);
  unlink(path);
}
BENCHMARK(BM_RecorderPush)->Unit(benchmark::kMicrosecond)->UseRealTime();

//! Sustained: frames pushed as fast as the writer takes them, compressed at `level` and written.
void BM_RecorderThroughput(benchmark::State& st) {
  char path[] = "/tmp/bench-record-XXXXXX";
  const int fd = mkstemp(path);
  if (fd >= 0) close(fd);
  RecorderConfig c;
  c.level = int(st.range(0));
  Recorder rec(c);
  fw::ErrorText e;
  hal::TofDeviceInfo info;
  if (rec.start(path, info, rt::PipelineParams{}, &e) != fw::Status::Ok) {
    st.SkipWithError(e.text);
    return;
  }
  for (auto _ : st) {
    while (rec.push(handFrame().view(), 0) == fw::Status::NoSpace)
      std::this_thread::sleep_for(std::chrono::microseconds(50));
  }
  (void)rec.stop(&e);
  const RecorderCounters k = rec.counters();
  st.SetBytesProcessed(int64_t(k.raw_bytes));
  st.counters["file_MB_per_s"] = benchmark::Counter(double(k.bytes_written) / 1e6, benchmark::Counter::kIsRate);
  st.counters["bytes_per_frame"] = k.frames_written ? double(k.bytes_written) / double(k.frames_written) : 0;
  unlink(path);
}
BENCHMARK(BM_RecorderThroughput)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
