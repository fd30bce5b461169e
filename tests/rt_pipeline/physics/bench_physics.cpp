// Step time of the physics stage (one 45 ms frame: substeps x Box2D steps over every slab), with the
// default wall (7 x 12 dice): standing (resting dice asleep), standing with sleep off (every die solved),
// the hand sweeping back and forth inside the wall, and a rebuild.
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>

#include "rt_pipeline/physics/physics_stage.hpp"
#include "tests/rt_pipeline/physics/physics_test_util.hpp"

namespace {

using rt::phys::PhysicsConfig;
using rt::phys::PhysicsStage;

std::unique_ptr<PhysicsStage> stage(const PhysicsConfig& c) {
  auto s = std::make_unique<PhysicsStage>();
  if (s->init(c) != fw::Status::Ok) return nullptr;
  return s;
}

void BM_StepStandingWall(benchmark::State& st) {
  PhysicsConfig c;
  c.allow_sleep = st.range(0) != 0;
  auto s = stage(c);
  if (!s) return st.SkipWithError("init failed");
  for (int i = 0; i < 100; ++i) (void)s->step(phys_test::noHand());  // settle (and fall asleep)
  for (auto _ : st) benchmark::DoNotOptimize(s->step(phys_test::noHand()));
  st.counters["contacts"] = double(s->contactCount());
}
BENCHMARK(BM_StepStandingWall)->ArgName("sleep")->Arg(1)->Arg(0)->Unit(benchmark::kMicrosecond);

void BM_StepHandInsideWall(benchmark::State& st) {
  const PhysicsConfig c;
  auto s = stage(c);
  if (!s) return st.SkipWithError("init failed");
  const float z = c.slabs[0].z, half = 0.5f * c.slabs[0].columns * (c.die_size_m + c.die_gap_m);
  uint32_t f = 0;
  for (auto _ : st) {
    // The fingertip sphere moves back and forth through the wall's middle rows, 1.6 s per pass; the wall is
    // rebuilt (untimed) every 3 passes so that there is always a wall to push.
    if (f % 108 == 107) {
      st.PauseTiming();
      s->requestRebuild();
      (void)s->step(phys_test::noHand());
      st.ResumeTiming();
    }
    const float u = float(f % 72) / 72.0f;
    const float x = -half + 2.0f * half * (u < 0.5f ? 2 * u : 2 - 2 * u);
    const float y = c.table_y + 0.5f * c.slabs[0].rows * c.die_size_m;
    benchmark::DoNotOptimize(s->step(phys_test::handAt({x, y, z}, 0.05f)));
    ++f;
  }
  st.counters["max_contacts"] = double(s->counters().max_contacts);
}
BENCHMARK(BM_StepHandInsideWall)->Unit(benchmark::kMicrosecond);

void BM_Rebuild(benchmark::State& st) {
  const PhysicsConfig c;
  auto s = stage(c);
  if (!s) return st.SkipWithError("init failed");
  for (auto _ : st) {
    s->requestRebuild();
    benchmark::DoNotOptimize(s->step(phys_test::noHand()));  // the rebuild and one frame
  }
}
BENCHMARK(BM_Rebuild)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
