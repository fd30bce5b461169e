// The worker pool of the neighbour search and the per-point statistics (rt_pipeline/worker_pool): fixed
// ranges, results bit-identical to one thread on the shared data clouds (PCL's bun0, an SR305 frame of a
// hand before a body) and on a simulated run with physics, no allocation per run, and a stalled worker is
// a stage fault (Timeout), not a hang.
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/io/depth_image.hpp"
#include "firmware/io/pcd.hpp"
#include "firmware/io/pgm.hpp"
#include "rt_pipeline/outlier_filter.hpp"
#include "rt_pipeline/physics/physics_stage.hpp"
#include "rt_pipeline/pipeline.hpp"
#include "rt_pipeline/voxel_knn.hpp"
#include "rt_pipeline/worker_pool.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"

namespace {

using rt::Point;
constexpr int64_t kGenerousNs = 10'000'000'000;  // the bit-identity runs: no timeout even under emulation

bool exists(const std::string& p) {
  struct stat st;
  return stat(p.c_str(), &st) == 0;
}

//! The shared clouds: bun0 (PCL's parity cloud) and every second pixel of an SR305 hand frame.
std::vector<std::vector<Point>> sharedClouds() {
  std::vector<std::vector<Point>> out;
  const std::string bun = std::string(BACKREACH_DATA_DIR) + "/pcl/bun0.pcd";
  if (exists(bun)) {
    fw::io::PointCloud pc;
    fw::ErrorText err;
    if (fw::io::readPcd(bun.c_str(), &pc, &err) == fw::Status::Ok) out.push_back(pc.points);
  }
  const std::string pgm = std::string(BACKREACH_DATA_DIR) + "/sr305-hands/20210326-230536/110.pgm";
  if (exists(pgm)) {
    fw::io::Image16 img;
    fw::ErrorText err;
    fw::io::DepthPlanes planes;
    if (fw::io::readPgm(pgm.c_str(), &img, &err) == fw::Status::Ok &&
        fw::io::backProjectDepth(img, {476.007f, 476.007f, 313.683f, 242.755f}, 1.0f, &planes, &err) ==
            fw::Status::Ok) {
      std::vector<Point> p;
      for (uint32_t v = 0; v < planes.height; v += 2)
        for (uint32_t u = 0; u < planes.width; u += 2) {
          const size_t i = size_t{v} * planes.width + u;
          if (planes.z[i] > 0 && p.size() < cfg::kTofPixels) p.push_back({planes.x[i], planes.y[i], planes.z[i]});
        }
      out.push_back(p);
    }
  }
  return out;
}

TEST(WorkerPool, RangesAreFixedContiguousAndAligned) {
  for (uint32_t workers = 1; workers <= rt::WorkerPool::kMaxWorkers; ++workers)
    for (uint32_t n : {0u, 1u, 7u, 8u, 9u, 1000u, 8220u, 40000u}) {
      uint32_t next = 0;
      for (uint32_t w = 0; w < workers; ++w) {
        uint32_t b = 0, e = 0;
        rt::WorkerPool::rangeOf(w, workers, n, 8, &b, &e);
        EXPECT_EQ(b, next) << "workers " << workers << " n " << n << " w " << w;
        EXPECT_LE(b, e);
        if (e < n) {
          EXPECT_EQ(e % 8, 0u);
        }
        next = e;
      }
      EXPECT_EQ(next, n);
    }
  EXPECT_EQ(rt::WorkerPool::defaultWorkers(4, 2), 2u);
  EXPECT_EQ(rt::WorkerPool::defaultWorkers(2, 2), 1u);
  EXPECT_EQ(rt::WorkerPool::defaultWorkers(64, 2), rt::WorkerPool::kMaxWorkers);
}

TEST(WorkerPool, OutlierStatisticsBitIdenticalForOneTwoAndThreeWorkers) {
  const auto clouds = sharedClouds();
  if (clouds.empty()) GTEST_SKIP() << "skipped: shared data missing under " << BACKREACH_DATA_DIR;
  for (const auto& cloud : clouds) {
    auto knn = std::make_unique<rt::VoxelKnn>();
    ASSERT_EQ(knn->reserve(cfg::kTofPixels, cfg::kMaxK), fw::Status::Ok);
    ASSERT_EQ(knn->build(cloud, 30), fw::Status::Ok);
    const uint32_t n = knn->size();
    for (uint32_t k0 : {0u, 10u}) {
      auto one = std::make_unique<rt::OutlierFilter>();
      ASSERT_EQ(one->reserve(cfg::kTofPixels), fw::Status::Ok);
      ASSERT_EQ(one->run(knn->view(), k0, 0.1f), fw::Status::Ok);
      for (uint32_t workers : {1u, 2u, 3u}) {
        rt::WorkerPool pool;
        ASSERT_EQ(pool.start(workers), fw::Status::Ok);
        auto par = std::make_unique<rt::OutlierFilter>();
        ASSERT_EQ(par->reserve(cfg::kTofPixels), fw::Status::Ok);
        par->setPool(&pool, kGenerousNs);
        ASSERT_EQ(par->run(knn->view(), k0, 0.1f), fw::Status::Ok);
        uint32_t differ = 0;
        for (uint32_t i = 0; i < n; ++i) {
          const float a = one->meanDistance(i), b = par->meanDistance(i);
          differ += std::memcmp(&a, &b, sizeof a) != 0 || one->inlier(i) != par->inlier(i);
        }
        EXPECT_EQ(differ, 0u) << n << " points, k0 " << k0 << ", " << workers << " workers";
        EXPECT_EQ(std::memcmp(&one->stats(), &par->stats(), sizeof(rt::OutlierFilter::Stats)), 0);
        EXPECT_GT(one->stats().kept, 0u);
        EXPECT_LT(one->stats().kept, n) << "some points are outliers";
        for (uint32_t w = 0; w < workers; ++w) EXPECT_EQ(pool.heartbeat(w).jobs, 1u) << "worker " << w;
      }
    }
  }
}

TEST(WorkerPool, NeighbourSearchBitIdenticalForOneTwoAndThreeWorkers) {
  const auto clouds = sharedClouds();
  if (clouds.empty()) GTEST_SKIP() << "skipped: shared data missing under " << BACKREACH_DATA_DIR;
  for (const auto& cloud : clouds) {
    const uint32_t n = uint32_t(cloud.size());
    std::vector<uint32_t> ref_idx;
    std::vector<float> ref_d2;
    rt::VoxelKnn::Stats ref_stats;
    for (uint32_t workers : {1u, 2u, 3u}) {
      auto knn = std::make_unique<rt::VoxelKnn>();
      ASSERT_EQ(knn->reserve(cfg::kTofPixels, cfg::kMaxK, 3), fw::Status::Ok);
      rt::WorkerPool pool;
      ASSERT_EQ(pool.start(workers), fw::Status::Ok);
      knn->setPool(&pool, kGenerousNs);
      ASSERT_EQ(knn->build(cloud, 30), fw::Status::Ok);
      ASSERT_EQ(knn->k(), 30u);
      const rt::NeighbourView v = knn->view();
      std::vector<uint32_t> idx(v.idx, v.idx + size_t{n} * v.k);
      std::vector<float> d2(v.d2, v.d2 + size_t{n} * v.k);
      if (workers == 1) {
        ref_idx = idx;
        ref_d2 = d2;
        ref_stats = knn->stats();
        // The split is real: more than one chunk of queries at the finest level.
        ASSERT_GT(n, 4 * rt::VoxelKnn::kChunk);
        continue;
      }
      EXPECT_TRUE(idx == ref_idx) << n << " points, " << workers << " workers: the same neighbours in the same order";
      EXPECT_EQ(std::memcmp(d2.data(), ref_d2.data(), d2.size() * sizeof(float)), 0) << workers << " workers";
      EXPECT_EQ(knn->stats().candidates, ref_stats.candidates) << workers << " workers";
      EXPECT_EQ(knn->stats().retries, ref_stats.retries) << workers << " workers";
      EXPECT_TRUE(knn->stats().answered == ref_stats.answered) << workers << " workers";
      for (uint32_t w = 0; w < workers; ++w) EXPECT_GE(pool.heartbeat(w).jobs, 1u) << "worker " << w;
    }
  }
}

TEST(WorkerPool, NeighbourSearchMatchesBruteForce) {
  // The split search is still exact: the neighbour sets of a sample of points against brute force.
  const auto clouds = sharedClouds();
  if (clouds.empty()) GTEST_SKIP() << "skipped: shared data missing under " << BACKREACH_DATA_DIR;
  const auto& cloud = clouds.front();
  auto knn = std::make_unique<rt::VoxelKnn>();
  ASSERT_EQ(knn->reserve(cfg::kTofPixels, cfg::kMaxK, 3), fw::Status::Ok);
  rt::WorkerPool pool;
  ASSERT_EQ(pool.start(3), fw::Status::Ok);
  knn->setPool(&pool, kGenerousNs);
  ASSERT_EQ(knn->build(cloud, 30), fw::Status::Ok);
  const uint32_t n = uint32_t(cloud.size());
  uint32_t wrong = 0;
  for (uint32_t i = 0; i < n; i += 37) {
    std::vector<float> all;
    for (uint32_t j = 0; j < n; ++j) {
      if (j == i) continue;
      const float dx = cloud[j].x - cloud[i].x, dy = cloud[j].y - cloud[i].y, dz = cloud[j].z - cloud[i].z;
      all.push_back(dx * dx + dy * dy + dz * dz);
    }
    std::nth_element(all.begin(), all.begin() + 29, all.end());
    const float kth = all[29];
    float got = 0;
    for (float d : knn->sqDistances(i)) got = std::max(got, d);
    wrong += got != kth;
  }
  EXPECT_EQ(wrong, 0u) << "points whose 30th neighbour distance differs from brute force";
}

TEST(WorkerPool, AStalledSearchWorkerIsAStageFault) {
  const auto clouds = sharedClouds();
  if (clouds.empty()) GTEST_SKIP() << "skipped: shared data missing under " << BACKREACH_DATA_DIR;
  auto knn = std::make_unique<rt::VoxelKnn>();
  ASSERT_EQ(knn->reserve(cfg::kTofPixels, cfg::kMaxK, 2), fw::Status::Ok);
  rt::WorkerPool pool;
  ASSERT_EQ(pool.start(2), fw::Status::Ok);
  knn->setPool(&pool, 50'000'000);
  // Worker 1 sleeps 3 s before its next range, far longer than the 50 ms wait even under emulation.
  pool.injectStall(1, 3'000'000'000, 1);
  EXPECT_EQ(knn->build(clouds.front(), 30), fw::Status::Timeout);
  EXPECT_EQ(knn->size(), 0u) << "no lists are offered after a fault";
  EXPECT_EQ(knn->build(clouds.front(), 30), fw::Status::Timeout) << "refused while the worker owns its range";
  for (int i = 0; i < 200 && pool.faulted(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_FALSE(pool.faulted());
  knn->setPool(&pool, kGenerousNs);
  EXPECT_EQ(knn->build(clouds.front(), 30), fw::Status::Ok);
}

//! A simulated run (camera, detection, physics) with `workers` threads: every frame's result bytes and
//! the physics state hash at the end.
struct SimRun {
  std::vector<rt::FrameResult> results;
  uint64_t state_hash = 0;
  uint32_t hand_frames = 0;
  uint32_t moved = 0;
};

SimRun simRun(uint32_t workers, uint32_t frames) {
  SimRun out;
  drv::ManualClock clock;
  drv::sim::SimConfig sc;
  auto cam = std::make_unique<drv::sim::SimTofCamera>(sc, clock);
  auto frame = std::make_unique<hal::TofFrame>();
  EXPECT_EQ(frame->reserve(cam->info().width, cam->info().height), fw::Status::Ok);
  rt::PipelineParams p;
  p.camera_to_display = cam->cameraToDisplay();
  p.workers = workers;
  p.worker_timeout_ns = kGenerousNs;
  EXPECT_EQ(rt::validate(p, nullptr), fw::Status::Ok);
  auto pl = std::make_unique<rt::Pipeline>(p, clock);
  EXPECT_EQ(pl->reserveFor(cam->info().width, cam->info().height), fw::Status::Ok);
  EXPECT_EQ(pl->workers().workers(), workers);
  EXPECT_EQ(cam->startStream(), fw::Status::Ok);
  auto phys = std::make_unique<rt::phys::PhysicsStage>();
  EXPECT_EQ(phys->init(rt::phys::PhysicsConfig{}), fw::Status::Ok);
  for (uint32_t i = 0; i < frames; ++i) {
    if (i > 0) clock.advanceNs(cfg::kFramePeriodNs);
    EXPECT_EQ(cam->poll(*frame), fw::Status::Ok);
    rt::FrameResult r;
    EXPECT_EQ(pl->processFrame(frame->view(), r), fw::Status::Ok);
    r.stage_ns = {};  // timings differ; everything else must not
    out.hand_frames += r.hand;
    out.results.push_back(r);
    EXPECT_EQ(phys->step(r), fw::Status::Ok);
  }
  out.state_hash = phys->stateHash();
  out.moved = phys->movedCount();
  return out;
}

TEST(WorkerPool, SimulatedRunWithPhysicsBitIdenticalForOneTwoAndThreeWorkers) {
  // Background learning (50 frames), then the scripted hand reaches into the wall of dice.
  constexpr uint32_t kFrames = 130;
  const SimRun ref = simRun(1, kFrames);
  ASSERT_GT(ref.hand_frames, 20u) << "the run must track a hand to compare anything";
  for (uint32_t workers : {2u, 3u}) {
    const SimRun r = simRun(workers, kFrames);
    ASSERT_EQ(r.results.size(), ref.results.size());
    uint32_t differ = 0;
    for (size_t i = 0; i < r.results.size(); ++i) {
      const rt::FrameResult &a = r.results[i], &b = ref.results[i];
      differ += std::memcmp(&a.counts, &b.counts, sizeof a.counts) != 0 ||
                std::memcmp(&a.raw, &b.raw, sizeof a.raw) != 0 || std::memcmp(&a.box, &b.box, sizeof a.box) != 0 ||
                std::memcmp(&a.box_display, &b.box_display, sizeof a.box_display) != 0 || a.state != b.state;
    }
    EXPECT_EQ(differ, 0u) << workers << " workers: frames whose result differs from one thread's";
    EXPECT_EQ(r.state_hash, ref.state_hash) << workers << " workers: the physics state";
  }
  std::printf("sim run: %u frames, %u with a tracked hand, %u dice moved, state hash %016llx\n", kFrames,
              ref.hand_frames, ref.moved, static_cast<unsigned long long>(ref.state_hash));
}

TEST(WorkerPool, PipelineBoxBitIdenticalForOneTwoAndThreeWorkers) {
  const auto clouds = sharedClouds();
  if (clouds.empty()) GTEST_SKIP() << "skipped: shared data missing under " << BACKREACH_DATA_DIR;
  drv::ManualClock clock;
  for (const auto& cloud : clouds) {
    rt::FrameResult ref;
    for (uint32_t workers : {1u, 2u, 3u}) {
      rt::PipelineParams p;
      p.downsample = rt::DownsampleMode::None;
      p.tracking = false;
      p.workers = workers;
      p.worker_timeout_ns = kGenerousNs;
      ASSERT_EQ(rt::validate(p, nullptr), fw::Status::Ok);
      auto pl = std::make_unique<rt::Pipeline>(p, clock);
      ASSERT_EQ(pl->reserve(0, cfg::kTofPixels), fw::Status::Ok);
      EXPECT_EQ(pl->workers().workers(), workers);
      rt::FrameResult r;
      ASSERT_EQ(pl->processCloud(cloud, r), fw::Status::Ok);
      ASSERT_TRUE(r.detected);
      if (workers == 1) {
        ref = r;
        continue;
      }
      EXPECT_EQ(std::memcmp(&r.counts, &ref.counts, sizeof r.counts), 0) << workers << " workers";
      EXPECT_EQ(std::memcmp(&r.raw, &ref.raw, sizeof r.raw), 0) << workers << " workers: the same box";
    }
  }
}

TEST(WorkerPool, RunsMakeNoHeapAllocation) {
  const auto clouds = sharedClouds();
  if (clouds.empty()) GTEST_SKIP() << "skipped: shared data missing under " << BACKREACH_DATA_DIR;
  auto knn = std::make_unique<rt::VoxelKnn>();
  ASSERT_EQ(knn->reserve(cfg::kTofPixels, cfg::kMaxK), fw::Status::Ok);
  ASSERT_EQ(knn->build(clouds.front(), 30), fw::Status::Ok);
  rt::WorkerPool pool;
  ASSERT_EQ(pool.start(3), fw::Status::Ok);
  auto sor = std::make_unique<rt::OutlierFilter>();
  ASSERT_EQ(sor->reserve(cfg::kTofPixels), fw::Status::Ok);
  sor->setPool(&pool, kGenerousNs);
  ASSERT_EQ(sor->run(knn->view(), 10, 0.1f), fw::Status::Ok);  // warm-up
  alloc_counter::arm();
  for (int i = 0; i < 10; ++i) ASSERT_EQ(sor->run(knn->view(), 10, 0.1f), fw::Status::Ok);
  alloc_counter::disarm();
  EXPECT_EQ(alloc_counter::count(), 0u) << "heap allocations in the pool's runs (all threads)";
  EXPECT_EQ(pool.heartbeat(2).jobs, 11u);
  // The neighbour search on the same pool.
  knn->setPool(&pool, kGenerousNs);
  ASSERT_EQ(knn->reserve(cfg::kTofPixels, cfg::kMaxK, 3), fw::Status::Ok);
  ASSERT_EQ(knn->build(clouds.front(), 30), fw::Status::Ok);  // warm-up
  const uint64_t jobs = pool.heartbeat(2).jobs;
  alloc_counter::arm();
  for (int i = 0; i < 5; ++i) ASSERT_EQ(knn->build(clouds.front(), 30), fw::Status::Ok);
  alloc_counter::disarm();
  EXPECT_EQ(alloc_counter::count(), 0u) << "heap allocations in the split neighbour search (all threads)";
  EXPECT_GT(pool.heartbeat(2).jobs, jobs) << "worker 2 took part";
}

void noop(void*, uint32_t, uint32_t) {}

TEST(WorkerPool, AStalledWorkerIsAStageFaultNotAHang) {
  rt::WorkerPool pool;
  ASSERT_EQ(pool.start(2), fw::Status::Ok);
  ASSERT_EQ(pool.run(&noop, nullptr, 100, 8, kGenerousNs), fw::Status::Ok);
  // Worker 1 sleeps 3 s before its next range; the caller waits 50 ms (the stall dominates even under
  // emulation) and reports the fault.
  pool.injectStall(1, 3'000'000'000, 1);
  EXPECT_EQ(pool.run(&noop, nullptr, 100, 8, 50'000'000), fw::Status::Timeout);
  EXPECT_TRUE(pool.faulted());
  EXPECT_NE(pool.heartbeat(1).busy_since_ns, 0) << "the supervisor sees the worker busy on its range";
  // While it still owns its range, further runs are refused at once.
  EXPECT_EQ(pool.run(&noop, nullptr, 100, 8, kGenerousNs), fw::Status::Timeout);
  EXPECT_EQ(pool.timeouts(), 2u);
  // Once it has finished, the pool is usable again.
  for (int i = 0; i < 200 && pool.faulted(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_FALSE(pool.faulted());
  EXPECT_EQ(pool.heartbeat(1).busy_since_ns, 0);
  EXPECT_EQ(pool.run(&noop, nullptr, 100, 8, kGenerousNs), fw::Status::Ok);
}

// What a stalled worker reads after the call that timed out has returned: the pool's copy of the context,
// not the caller's stack (which the next frame's stages reuse). The caller's context is overwritten after
// the timeout; the late worker must still see the values it was given.
struct Seen {
  std::atomic<uint32_t> value{0};
};
Seen g_seen;
struct TagJob {
  uint32_t tag;
  uint32_t pad[7];
};
void recordTag(void* ctx, uint32_t begin, uint32_t) {
  if (begin > 0) g_seen.value.store(static_cast<const TagJob*>(ctx)->tag);
}

fw::Status runTagged(rt::WorkerPool& pool, uint32_t tag, int64_t timeout_ns) {
  const TagJob job{tag, {}};  // on this call's stack, gone when it returns
  return pool.run(&recordTag, job, 100, 8, timeout_ns);
}

void scribbleOnTheStack() {
  volatile unsigned char junk[512];
  for (unsigned i = 0; i < sizeof junk; ++i) junk[i] = 0xA5;
}

TEST(WorkerPool, ALateWorkerReadsThePoolsCopyOfTheContext) {
  rt::WorkerPool pool;
  ASSERT_EQ(pool.start(2), fw::Status::Ok);
  pool.injectStall(1, 1'000'000'000, 1);
  EXPECT_EQ(runTagged(pool, 0x1234u, 50'000'000), fw::Status::Timeout);
  scribbleOnTheStack();
  for (int i = 0; i < 200 && pool.faulted(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_FALSE(pool.faulted());
  EXPECT_EQ(g_seen.value.load(), 0x1234u) << "the late worker read a context the caller no longer owned";
  // The next run gets its own context.
  EXPECT_EQ(runTagged(pool, 0x5678u, kGenerousNs), fw::Status::Ok);
  EXPECT_EQ(g_seen.value.load(), 0x5678u);
}

}  // namespace
