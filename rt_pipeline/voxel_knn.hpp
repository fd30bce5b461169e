// Exact k-nearest-neighbour search over a fixed-size voxel grid (step 5 of the method).
//
// The paper used a k-d tree; here the cloud is binned into a grid of cubic cells and sorted along a
// Morton (Z-order) curve of the cell indices (radix sort, O(n), no allocation), with the coordinates
// copied in that order into float x/y/z arrays. In Z-order every cell of the grid, and every cell of
// each coarser level (2x, 4x, ... the cell size), is one contiguous run of points, so one sort serves
// a hierarchy of grids. Each level keeps a table from cell to run, stamped per build so that no pass
// over empty cells is ever needed (cost O(points), not O(cells)).
//
// The points of one cell are answered together: the 3x3x3 block of cells around it is looked up once
// (27 runs of points, each contiguous in the sorted arrays). Each query keeps a threshold on the squared
// distance, carried from the previous query (neighbouring queries have similar k-th distances): a run
// whose cell lies beyond it is skipped whole, the others get their distances in one vectorised loop and
// pass the few under the threshold to a selection of the k nearest. A query's answer is accepted only
// when its k-th distance is no larger than its distance to the nearest face of the block (nothing
// outside can be closer): the result is exact (the same sets as brute force, ties aside), not an
// approximation. Queries that fail (an edge of the cloud, a sparse region, an isolated speck) retry on
// the 3x3x3 block of the next coarser level, grouped again by cell, with their k-th distance so far as a
// guaranteed threshold. At the coarsest level a block covers the whole grid, so every query ends there
// at the latest: work per query is bounded by the cloud size.
//
// The queries of a level can be split over a WorkerPool (setPool()): the open queries are cut into
// chunks of kChunk consecutive queries, the threshold carried from query to query starts afresh at each
// chunk, and a worker's range is a whole number of chunks. So every query sees the same threshold, the
// same candidates and the same selection whatever the worker count: the neighbour lists (their order
// too), the queries left for the next level and the statistics are bit-identical to one thread's.
//
// The cell size is chosen from the data so that a cell holds a few points (the cloud is a surface,
// so points per cell grow with the square of the cell size): most queries finish at the finest level.
//
// Memory: the cell tables of all levels (18 MB) are members, reserved when the object is made; the
// per-point buffers (70 bytes a point) and the neighbour lists (8 bytes an entry) are reserved once at
// start-up by reserve() for the largest cloud and k the owner will search (about 14 MB for 10,000 points
// at k 32 besides the tables). The 32-bit build stamp advances up to
// four times per build; when it wraps (after 2^32 stamps, over a year at one build per 45 ms frame) the
// tables are cleared once, in that one build.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "firmware/base/reserved_array.hpp"
#include "firmware/base/status.hpp"
#include "firmware/config/capacities.hpp"
#include "rt_pipeline/types.hpp"
#include "rt_pipeline/worker_pool.hpp"

namespace rt {

//! Read-only neighbour lists: for each of n points, k neighbour indices and squared distances
//! (unordered). What the outlier filter and the clusterer consume, whichever search produced them.
struct NeighbourView {
  uint32_t n = 0;
  uint32_t k = 0;
  const uint32_t* idx = nullptr;
  const float* d2 = nullptr;
  uint32_t size() const { return n; }
  std::span<const uint32_t> neighbours(uint32_t i) const { return {idx + size_t{i} * k, k}; }
  std::span<const float> sqDistances(uint32_t i) const { return {d2 + size_t{i} * k, k}; }
};

class VoxelKnn {
 public:
  static constexpr uint32_t kMaxCells = cfg::kMaxVoxelCells;

  static constexpr float kMaxSpan = 1e6f;     //!< along any axis (clouds in millimetres too)
  static constexpr uint32_t kMaxLevels = 11;  //!< finest grid up to 1024 cells a side, then halvings
  static constexpr uint32_t kChunk = 64;      //!< queries per chunk (the carried threshold restarts)

  struct Stats {
    float cell_m = 0;                             //!< cell size of the finest level
    uint32_t cells = 0;                           //!< finest-level cells spanned by the bounding box
    uint32_t occupied = 0;                        //!< finest-level cells holding at least one point
    uint32_t levels = 0;                          //!< grid levels built (coarser ones only when a query needed them)
    uint64_t candidates = 0;                      //!< distances computed
    std::array<uint32_t, kMaxLevels> answered{};  //!< queries answered from a block of each level
    uint32_t retries = 0;                         //!< queries whose threshold let fewer than k through (widened)
  };

  //! Start-up only: buffers for clouds of up to `max_points` points (cfg::kMaxFramePixels at most) and
  //! neighbour lists of `max_points * max_k` entries (max_k <= cfg::kMaxK), with query scratch for
  //! `workers` threads (1..WorkerPool::kMaxWorkers). InvalidArg out of range, NoSpace when memory ran out.
  fw::Status reserve(uint32_t max_points, uint32_t max_k, uint32_t workers = 1);
  //! Start-up only: the queries split over `pool` (null: this thread only; the pool's size at most the
  //! `workers` reserved), each level waiting at most `timeout_ns` for the workers. build() then returns
  //! Timeout (the stage fault) when a worker did not finish, and while the pool is still faulted.
  //! The results are bit-identical whatever the pool's size.
  void setPool(WorkerPool* pool, int64_t timeout_ns) {
    pool_ = pool;
    pool_timeout_ns_ = timeout_ns;
  }
  uint32_t maxPoints() const { return max_points_; }
  //! Finds, for every point, its min(k, n - 1) nearest other points (unordered).
  //! InvalidArg: k is 0 or above cfg::kMaxK, a coordinate is not finite, or the cloud spans more than
  //! kMaxSpan along an axis. NoSpace: n * k exceeds the neighbour storage or n exceeds maxPoints().
  //! Timeout: the pool's workers did not finish (or the pool is faulted; nothing was touched then).
  fw::Status build(std::span<const Point> points, uint32_t k);

  uint32_t size() const { return n_; }
  //! Neighbours per point (min(k, n - 1)).
  uint32_t k() const { return k_; }
  std::span<const uint32_t> neighbours(uint32_t i) const { return {nbr_.data() + size_t{i} * k_, k_}; }
  //! Squared distances matching neighbours(i). Lists are in no particular order.
  std::span<const float> sqDistances(uint32_t i) const { return {d2_.data() + size_t{i} * k_, k_}; }
  const Stats& stats() const { return stats_; }
  NeighbourView view() const { return {n_, k_, nbr_.data(), d2_.data()}; }
  //! Target number of points per occupied cell (tuning; see the benchmark).
  void setPointsPerCell(float m) { points_per_cell_ = m; }

 private:
  struct Range {
    uint32_t stamp, begin, end;  //!< valid for this build iff stamp == gen_
  };
  struct Level {
    float cell;
    int32_t nx, ny, nz;
    uint32_t offset;  //!< first entry of this level in table_
  };
  static constexpr uint32_t kMaxAxisCells = 1024;                     //!< 10 bits per axis in the Morton key
  static constexpr uint32_t kTableCells = kMaxCells + kMaxCells / 2;  //!< all levels

  bool setGrid(Point lo, Point hi, float cell);
  float occupancy(std::span<const Point> points);
  void sortPoints(std::span<const Point> points);
  void buildLevel(uint32_t level);
  //! One thread's query scratch, carried threshold and counters.
  struct Worker {
    fw::ReservedArray<float> sel;
    fw::ReservedArray<uint32_t> sel_idx;
    fw::ReservedArray<uint64_t> packed;
    float thresh = 0;
    uint32_t open = 0;  //!< queries of its range left for the next level (at next_[begin...])
    uint64_t candidates = 0;
    uint32_t retries = 0;
    std::array<uint32_t, kMaxLevels> answered{};
  };
  struct LevelJob {
    VoxelKnn* self;
    uint32_t level, count, workers;
  };
  static void levelJob(void* ctx, uint32_t begin, uint32_t end);
  //! Solves open queries [begin, end) of the level; those left open go to next_[begin...] (w.open).
  void solveRange(uint32_t level, uint32_t begin, uint32_t end, Worker& w);
  fw::Status solveLevel(uint32_t level, uint32_t count, uint32_t* open);
  //! The occupied cells of one 3x3x3 block: their runs of slots and boxes (arrays, padded to a multiple
  //! of four, so that a query tests all boxes four at a time).
  struct Block {
    static constexpr uint32_t kCap = 28;
    uint32_t n;
    uint32_t begin[27], end[27];
    float lox[kCap], loy[kCap], loz[kCap], hix[kCap], hiy[kCap], hiz[kCap];
  };
  bool solveInBlock(uint32_t s, const Block& blk, const float (&face)[6], float bound, uint32_t level, Worker& w,
                    float* kth_out);
  uint32_t newStamp();

  uint32_t n_ = 0;
  uint32_t k_ = 0;
  uint32_t max_points_ = 0;
  uint64_t max_entries_ = 0;
  float points_per_cell_ = 50.0f;  // tuned with bench_detect on the hand and whole-frame clouds
  Stats stats_{};
  // Grid geometry of the current frame.
  Point origin_{};
  float inv_cell_ = 0;
  float face_eps_ = 0;      //!< slack for float rounding of cell indices against face coordinates
  uint32_t levels_ = 0;     //!< levels with a table for this build
  uint32_t top_level_ = 0;  //!< the coarsest level (every 3x3x3 block there covers the whole grid)
  std::array<Level, kMaxLevels> level_{};
  uint32_t gen_ = 0;
  std::array<Range, kTableCells> table_{};

  fw::ReservedArray<uint32_t> key_, key_tmp_, idx_tmp_;  //!< Morton keys and radix scratch
  fw::ReservedArray<uint32_t> order_;                    //!< sorted slot -> input index
  fw::ReservedArray<uint32_t> skey_;                     //!< Morton key per sorted slot
  fw::ReservedArray<float> sx_, sy_, sz_;                //!< coordinates in sorted order
  fw::ReservedArray<uint16_t> cix_, ciy_, ciz_;          //!< finest-level cell per sorted slot
  // Open queries of the level being solved and of the next (sorted slots, k-th distance bounds).
  fw::ReservedArray<uint32_t> queue_, next_;
  fw::ReservedArray<float> qbound_, nbound_;
  // Per thread: one query's candidates under its threshold (squared distance, sorted slot), selection
  // scratch, the threshold carried from query to query within a chunk.
  std::array<Worker, WorkerPool::kMaxWorkers> workers_{};
  uint32_t reserved_workers_ = 1;
  WorkerPool* pool_ = nullptr;
  int64_t pool_timeout_ns_ = 0;
  fw::ReservedArray<uint32_t> nbr_;
  fw::ReservedArray<float> d2_{};
};

}  // namespace rt
