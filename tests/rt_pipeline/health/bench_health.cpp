// The cost of the health stage on the RT thread: Supervisor::check() with five threads and every output
// attached (fakes, so the figure is the supervisor's own work, not the syscalls), and one beat().
#include <benchmark/benchmark.h>

#include "rt_pipeline/health/supervisor.hpp"
#include "tests/rt_pipeline/health/fakes.hpp"

namespace {

using namespace rt::health;

void BM_CheckFiveThreads(benchmark::State& state) {
  health_test::FakeTime t;
  health_test::FakeWatchdog wd(t);
  health_test::FakeLine hb(t), led(t);
  health_test::FakeServiceManager sm(t, 10'000'000'000);
  Supervisor s;
  ThreadId ids[5];
  const ThreadThresholds all[5] = {kExecutiveThread, kTofIoThread, kCamIoThread, kRenderThread, kLoggerThread};
  for (int i = 0; i < 5; ++i) ids[i] = s.registerThread(all[i]).value();
  (void)s.addWatchdog(wd, 10);
  (void)s.setNotifier(sm);
  (void)s.setHeartbeatLine(hb);
  (void)s.setStatusLed(led);
  (void)s.start(0);
  for (auto _ : state) {
    for (ThreadId id : ids) s.beat(id, t.now_ns);
    benchmark::DoNotOptimize(s.check(t.now_ns));
    t.now_ns += cfg::kFramePeriodNs;
    if (hb.count >= health_test::FakeLine::kMaxWrites) hb.count = 0;
  }
}
BENCHMARK(BM_CheckFiveThreads);

void BM_Beat(benchmark::State& state) {
  Supervisor s;
  const ThreadId id = s.registerThread(kTofIoThread).value();
  (void)s.start(0);
  int64_t now = 0;
  for (auto _ : state) s.beat(id, ++now);
  benchmark::DoNotOptimize(s.thread(id).beats);
}
BENCHMARK(BM_Beat);

}  // namespace

BENCHMARK_MAIN();
