// Detection benchmarks: per stage and whole, on a full-resolution simulated hand frame (~7,000 points
// after filtering, no down-sampling) and on the worst case (every valid pixel of a frame in the
// foreground, ~38,000 points), side by side in the same run with a nanoflann k-d tree doing the same
// exact k = 30 search, feeding the same outlier, cluster and PCA stages.
//   build/bin/bench_detect --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// On a shared (loaded) machine compare the CPU column: wall time then includes other processes' slices.
// BM_KnnVoxelCell sweeps the grid's points-per-cell target (second argument / 10) that VoxelKnn's default
// was tuned with; the counters show how many queries the finest level answers.
// Instruction counts (a steadier figure than time on a loaded machine): run one iteration under callgrind
// with instrumentation off until the timed loop, e.g.
//   valgrind --tool=callgrind --instr-atstart=no build/bin/bench_detect --benchmark_filter='BM_KnnVoxel/0'
//     --benchmark_min_time=0
// (the timed loops switch it on and off; without valgrind the requests do nothing).
// GCC 12 reports a false null dereference inside std::vector::resize at -O3 here.
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <nanoflann.hpp>
#include <vector>
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#define BENCH_COUNT_ON() CALLGRIND_START_INSTRUMENTATION
#define BENCH_COUNT_OFF() CALLGRIND_STOP_INSTRUMENTATION
#else
#define BENCH_COUNT_ON() ((void)0)
#define BENCH_COUNT_OFF() ((void)0)
#endif

#include "tests/reserved_frame.hpp"
#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "rt_pipeline/hand_box.hpp"
#include "rt_pipeline/pipeline.hpp"

namespace {

constexpr uint32_t kK = 30;

struct Clouds {
  std::vector<rt::Point> hand;   // one full-resolution frame of the loop: hand and forearm near the camera
  std::vector<rt::Point> whole;  // the same frame with no amplitude or background test: every valid pixel
  std::unique_ptr<hal::TofFrame> frame;
  hal::Pose pose;
};

const Clouds& clouds() {
  static Clouds* c = [] {
    auto* out = new Clouds;
    drv::ManualClock clock;
    auto cam = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
    out->frame = testutil::reservedFrame();
    out->pose = cam->cameraToDisplay();
    rt::PipelineParams p;
    p.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
    p.downsample = rt::DownsampleMode::None;
    auto pl = std::make_unique<rt::Pipeline>(p, clock);
    (void)pl->reserveFor(cfg::kTofWidth, cfg::kTofHeight);
    rt::FrameResult r;
    constexpr uint32_t kFrame = 250;  // the sweep, palm about 0.3 m from the camera
    for (uint32_t i = 0; i <= kFrame; ++i) {
      cam->render(i, *out->frame, nullptr);
      (void)pl->processFrame(out->frame->view(), r);
    }
    out->hand.assign(pl->cloud().begin(), pl->cloud().end());
    const hal::TofFrameView v = out->frame->view();
    for (uint32_t i = 0; i < uint32_t{v.width} * v.height; ++i)
      if (v.z[i] > 0.05f && v.z[i] < 3.0f) out->whole.push_back({v.x[i], v.y[i], v.z[i]});
    return out;
  }();
  return *c;
}

const std::vector<rt::Point>& pick(int which) { return which == 0 ? clouds().hand : clouds().whole; }

// ---- nanoflann, the reference ---------------------------------------------------------------------------
struct Adaptor {
  const std::vector<rt::Point>* p;
  size_t kdtree_get_point_count() const { return p->size(); }
  float kdtree_get_pt(size_t i, size_t d) const { return d == 0 ? (*p)[i].x : d == 1 ? (*p)[i].y : (*p)[i].z; }
  template <class B>
  bool kdtree_get_bbox(B&) const {
    return false;
  }
};
using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor>, Adaptor, 3, uint32_t>;

struct NanoLists {
  std::vector<uint32_t> idx;
  std::vector<float> d2;
  std::vector<uint32_t> qi;
  std::vector<float> qd;
  rt::NeighbourView view;
  void build(const std::vector<rt::Point>& pts) {
    const uint32_t n = uint32_t(pts.size());
    idx.resize(size_t{n} * kK);
    d2.resize(size_t{n} * kK);
    qi.resize(kK + 1);
    qd.resize(kK + 1);
    Adaptor a{&pts};
    Tree tree(3, a, nanoflann::KDTreeSingleIndexAdaptorParams(10));
    tree.buildIndex();
    for (uint32_t i = 0; i < n; ++i) {
      const float q[3] = {pts[i].x, pts[i].y, pts[i].z};
      tree.knnSearch(q, kK + 1, qi.data(), qd.data());
      // Drop the query point itself (distance 0, normally first).
      uint32_t o = 0;
      for (uint32_t j = 0; j <= kK && o < kK; ++j)
        if (qi[j] != i) {
          idx[size_t{i} * kK + o] = qi[j];
          d2[size_t{i} * kK + o++] = qd[j];
        }
    }
    view = {n, kK, idx.data(), d2.data()};
  }
};

// ---- the same downstream stages for both searches ---------------------------------------------------------
struct Downstream {
  rt::OutlierFilter sor;
  rt::Clusterer clusterer;
  rt::PipelineParams p;
  Downstream() {
    (void)sor.reserve(cfg::kTofPixels);
    (void)clusterer.reserve(cfg::kTofPixels);
  }
  bool run(const std::vector<rt::Point>& pts, const rt::NeighbourView& nb, rt::HandBox& box) {
    (void)sor.run(nb, p.k0, p.alpha);
    clusterer.run(pts, nb, sor.mask(), p.cluster_tolerance_m, p.min_cluster_points, p.volume, clouds().pose);
    uint32_t best = 0, best_n = 0;
    for (uint32_t c = 0; c < clusterer.clusters().size(); ++c)
      if (clusterer.clusters()[c].points > best_n) best_n = clusterer.clusters()[c].points, best = c;
    return best_n > 0 && rt::fitHandBox(pts, clusterer.labels(), best, box);
  }
};

void setCounters(benchmark::State& st, size_t n) {
  st.counters["points"] = double(n);
  st.SetLabel(st.range(0) == 0 ? "hand frame" : "whole frame");
}

void BM_KnnVoxel(benchmark::State& st) {
  const auto& pts = pick(int(st.range(0)));
  auto knn = std::make_unique<rt::VoxelKnn>();
  (void)knn->reserve(cfg::kTofPixels, cfg::kMaxK);
  BENCH_COUNT_ON();
  for (auto _ : st) benchmark::DoNotOptimize(knn->build(pts, kK));
  BENCH_COUNT_OFF();
  setCounters(st, pts.size());
  const auto& ks = knn->stats();
  st.counters["candidates_per_point"] = double(ks.candidates) / double(pts.size());
  st.counters["level0_pct"] = 100.0 * double(ks.answered[0]) / double(pts.size());
  st.counters["L1"] = double(ks.answered[1]);
  st.counters["L2"] = double(ks.answered[2]);
  st.counters["L3"] = double(ks.answered[3]);
  st.counters["L4"] = double(ks.answered[4]);
  st.counters["cells"] = double(ks.cells);
  st.counters["retries_pct"] = 100.0 * double(ks.retries) / double(pts.size());
  st.counters["levels"] = double(ks.levels);
}
// The cell-size tuning: points per cell (argument / 10) against time, same clouds.
void BM_KnnVoxelCell(benchmark::State& st) {
  const auto& pts = pick(int(st.range(0)));
  auto knn = std::make_unique<rt::VoxelKnn>();
  (void)knn->reserve(cfg::kTofPixels, cfg::kMaxK);
  knn->setPointsPerCell(float(st.range(1)) / 10.0f);
  for (auto _ : st) benchmark::DoNotOptimize(knn->build(pts, kK));
  const auto& ks = knn->stats();
  st.counters["candidates_per_point"] = double(ks.candidates) / double(pts.size());
  st.counters["level0_pct"] = 100.0 * double(ks.answered[0]) / double(pts.size());
}
void BM_KnnNanoflann(benchmark::State& st) {
  const auto& pts = pick(int(st.range(0)));
  NanoLists nl;
  BENCH_COUNT_ON();
  for (auto _ : st) {
    nl.build(pts);
    benchmark::DoNotOptimize(nl.idx.data());
  }
  BENCH_COUNT_OFF();
  setCounters(st, pts.size());
}
void BM_DetectVoxel(benchmark::State& st) {
  const auto& pts = pick(int(st.range(0)));
  auto knn = std::make_unique<rt::VoxelKnn>();
  (void)knn->reserve(cfg::kTofPixels, cfg::kMaxK);
  auto ds = std::make_unique<Downstream>();
  rt::HandBox box;
  BENCH_COUNT_ON();
  for (auto _ : st) {
    (void)knn->build(pts, kK);
    benchmark::DoNotOptimize(ds->run(pts, knn->view(), box));
  }
  BENCH_COUNT_OFF();
  setCounters(st, pts.size());
}
void BM_DetectNanoflann(benchmark::State& st) {
  const auto& pts = pick(int(st.range(0)));
  NanoLists nl;
  auto ds = std::make_unique<Downstream>();
  rt::HandBox box;
  BENCH_COUNT_ON();
  for (auto _ : st) {
    nl.build(pts);
    benchmark::DoNotOptimize(ds->run(pts, nl.view, box));
  }
  BENCH_COUNT_OFF();
  setCounters(st, pts.size());
}
// Per-stage times of the product's own pipeline (Pipeline::processCloud) and the whole frame path
// (pixel stages included) with the default adaptive down-sampling.
void BM_PipelineStages(benchmark::State& st) {
  const auto& pts = pick(int(st.range(0)));
  drv::PosixClock clock;
  rt::PipelineParams p;
  p.tracking = false;
  auto pl = std::make_unique<rt::Pipeline>(p, clock);
  (void)pl->reserve(0, uint32_t(pts.size()));  // a cloud, whole
  rt::FrameResult r;
  double ns[rt::kStageCount] = {};
  for (auto _ : st) {
    (void)pl->processCloud(pts, r);
    for (int s = 0; s < rt::kStageCount; ++s) ns[s] += double(r.stage_ns[s]);
  }
  for (int s = 1; s < rt::kStageCount; ++s)
    st.counters[std::string(rt::stageName(uint8_t(s))) + "_us"] = ns[s] / double(st.iterations()) / 1e3;
  setCounters(st, pts.size());
}
// The detection on a cloud (processCloud, no down-sampling) with the per-point statistics on 1 or 2
// workers (second argument); the outliers_us counter is the stage the pool splits.
void BM_PipelineWorkers(benchmark::State& st) {
  const auto& pts = pick(int(st.range(0)));
  drv::PosixClock clock;
  rt::PipelineParams p;
  p.tracking = false;
  p.downsample = rt::DownsampleMode::None;
  p.workers = uint32_t(st.range(1));
  p.worker_timeout_ns = 1'000'000'000;
  auto pl = std::make_unique<rt::Pipeline>(p, clock);
  (void)pl->reserve(0, uint32_t(pts.size()));
  rt::FrameResult r;
  double out_ns = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(pl->processCloud(pts, r));
    out_ns += double(r.stage_ns[rt::kStageOutliers]);
  }
  st.counters["outliers_us"] = out_ns / double(st.iterations()) / 1e3;
  st.counters["workers"] = double(pl->workers().workers());
  setCounters(st, pts.size());
}
void BM_FrameAdaptive(benchmark::State& st) {
  // The worst case through the real frame path: no amplitude or background test, so the whole frame is
  // foreground; adaptive down-sampling holds it to the point budget.
  drv::PosixClock clock;
  rt::PipelineParams p;
  p.tracking = false;
  p.background = false;
  if (st.range(0) == 0) p.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  else p.amplitude_min = 0;
  auto pl = std::make_unique<rt::Pipeline>(p, clock);
  (void)pl->reserveFor(cfg::kTofWidth, cfg::kTofHeight);
  rt::FrameResult r;
  for (auto _ : st) benchmark::DoNotOptimize(pl->processFrame(clouds().frame->view(), r));
  st.counters["points"] = double(r.counts.cloud);
  st.counters["stride"] = double(r.counts.downsample_stride);
  st.SetLabel(st.range(0) == 0 ? "amplitude-gated frame" : "whole frame foreground");
}

// ---- A 640x480 camera (a UVC depth camera's VGA mode), the whole frame in the foreground ------------------
// A tilted surface filling the view with a hand-sized bump, no amplitude plane and no background test, so
// that every one of the 307,200 pixels is foreground: the worst frame such a camera can send. The
// adaptive down-sampling brings it to the point budget before the neighbour search; the counters give
// each stage's mean time and its share of the stage budget (cfg::kBudget*Us), which must stay below 1.
struct Vga {
  std::unique_ptr<hal::TofFrame> frame;
  Vga() : frame(testutil::reservedFrame(640, 480)) {
    hal::TofFrame& f = *frame;
    f.has_amplitude = false;
    f.intrinsics = {476.0f, 476.0f, 320.0f, 240.0f};
    for (uint32_t v = 0; v < 480; ++v)
      for (uint32_t u = 0; u < 640; ++u) {
        const uint32_t i = v * 640 + u;
        const float du = (float(u) - 300.0f) / 90.0f, dv = (float(v) - 220.0f) / 120.0f;
        const float bump = du * du + dv * dv < 1 ? 0.15f * (1 - du * du - dv * dv) : 0.0f;
        const float z = 0.55f + 0.35f * float(v) / 480.0f - bump + 0.002f * float((i * 2654435761u) >> 28) / 16.0f;
        f.z[i] = z;
        f.x[i] = (float(u) - 320.0f) * z / 476.0f;
        f.y[i] = (float(v) - 240.0f) * z / 476.0f;
        f.distance_m[i] = std::sqrt(f.x[i] * f.x[i] + f.y[i] * f.y[i] + z * z);
      }
  }
};
const Vga& vga() {
  static Vga* v = new Vga;
  return *v;
}
rt::PipelineParams vgaParams() {
  rt::PipelineParams p;
  p.tracking = false;
  p.background = false;  // every valid pixel is foreground
  p.amplitude_min = 0;
  return p;
}
void BM_PixelStage640x480(benchmark::State& st) {
  const rt::PipelineParams p = vgaParams();
  auto ps = std::make_unique<rt::PixelStage>();
  auto bg = std::make_unique<rt::BackgroundModel>();
  (void)ps->reserve(640 * 480, rt::Pipeline::pointsFor(640, 480, p));
  (void)bg->reserve(640 * 480);
  rt::StageCounts c;
  const hal::TofFrameView v = vga().frame->view();
  for (auto _ : st) benchmark::DoNotOptimize(ps->run(v, p, *bg, c));
  st.counters["foreground"] = double(c.background);
  st.counters["points"] = double(c.cloud);
  st.counters["stride"] = double(c.downsample_stride);
  st.counters["budget_us"] = double(cfg::kBudgetPixelUs);
  st.SetLabel("640x480, whole frame foreground");
}
void BM_Frame640x480(benchmark::State& st) {
  drv::PosixClock clock;
  auto pl = std::make_unique<rt::Pipeline>(vgaParams(), clock);
  (void)pl->reserveFor(640, 480);
  rt::FrameResult r;
  double ns[rt::kStageCount] = {};
  for (auto _ : st) {
    benchmark::DoNotOptimize(pl->processFrame(vga().frame->view(), r));
    for (int s = 0; s < rt::kStageCount; ++s) ns[s] += double(r.stage_ns[s]);
  }
  const uint32_t budget[rt::kStageCount] = {cfg::kBudgetPixelUs, cfg::kBudgetKnnUs, cfg::kBudgetOutlierUs,
                                            cfg::kBudgetClusterUs, cfg::kBudgetHandBoxUs};
  for (int s = 0; s < rt::kStageCount; ++s) {
    const double us = ns[s] / double(st.iterations()) / 1e3;
    st.counters[std::string(rt::stageName(uint8_t(s))) + "_us"] = us;
    st.counters[std::string(rt::stageName(uint8_t(s))) + "_of_budget"] = us / double(budget[s]);
  }
  st.counters["points"] = double(r.counts.cloud);
  st.counters["stride"] = double(r.counts.downsample_stride);
  st.counters["hand"] = double(r.detected);
  st.SetLabel("640x480, whole frame foreground, adaptive");
}

BENCHMARK(BM_PixelStage640x480)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Frame640x480)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_KnnVoxel)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_KnnVoxelCell)
    ->ArgsProduct({
        {0,    1   },
        { 100, 200, 300, 500, 800, 1200}
})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_KnnNanoflann)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DetectVoxel)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DetectNanoflann)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineStages)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FrameAdaptive)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineWorkers)
    ->ArgsProduct({
        {0, 1},
        {1, 2}
})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
