// Recording costs: frame encode/decode per zlib level, the feeding side's push(), and the recorder's
// sustained write throughput (frames through the ring, compressed, written to a file in /tmp).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <chrono>
#include <memory>
#include <thread>

#include "tests/reserved_frame.hpp"
#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/record/codec.hpp"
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

void BM_EncodeFrame(benchmark::State& st) {
  FrameEncoder enc(int(st.range(0)));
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
  fw::io::IoError e;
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
  c.deflate_level = int(st.range(0));
  Recorder rec(c);
  fw::io::IoError e;
  hal::TofDeviceInfo info;
  if (rec.start(path, info, rt::PipelineParams{}, &e) != fw::Status::Ok) {
    st.SkipWithError(e.text);
    return;
  }
  for (auto _ : st) {
    while (rec.push(handFrame().view(), 0) == fw::Status::NoSpace) std::this_thread::sleep_for(std::chrono::microseconds(50));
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
