// Exact k-nearest-neighbour search over a fixed-size voxel grid (step 5 of the method).
//
// The paper used a k-d tree; here the cloud is binned into a dense grid of cubic cells (counting sort,
// O(n + cells), no allocation), and each point's k nearest are found by scanning cells in rings of
// growing Chebyshev radius around its own cell. A ring is skipped cell by cell when the cell's box is
// farther than the current k-th candidate, and the search stops once the k-th candidate is closer than
// the nearest face of the block already scanned: the result is exact (the same sets as brute force,
// ties aside), not an approximation.
//
// The cell size is chosen from the data so that a cell holds a few points (the cloud is a surface,
// so points per cell grow with the square of the cell size): most queries finish within ring 1.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "firmware/base/status.hpp"
#include "firmware/config/capacities.hpp"
#include "rt_pipeline/types.hpp"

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
  static constexpr uint32_t kMaxPoints = cfg::kMaxPoints;
  static constexpr uint32_t kMaxCells = cfg::kMaxVoxelCells;

  struct Stats {
    float cell_m = 0;
    uint32_t cells = 0;           //!< cells spanned by the bounding box
    uint32_t occupied = 0;        //!< cells holding at least one point
    uint64_t candidates = 0;      //!< distances computed
    uint32_t max_ring = 0;        //!< largest ring any per-point query needed
    uint32_t batched = 0;         //!< queries answered from their cell's 3x3x3 block
  };

  //! Finds, for every point, its min(k, n - 1) nearest other points (unordered).
  //! InvalidArg: k is 0 or above cfg::kMaxK, or a coordinate is not finite. NoSpace: n * k exceeds the
  //! neighbour storage or n exceeds kMaxPoints.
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
  uint32_t binPoints(std::span<const Point> points, float cell);
  struct Best;
  void query(uint32_t s, Best* seeded);
  void queryCell(uint32_t c, uint32_t first, uint32_t last);
  static constexpr uint32_t kMaxCandidates = 2048;
  static constexpr int32_t kMaxRings = 4;  //!< rings grown for a sparse query before the occupied-cell list  //!< a denser 3x3x3 block falls back to per-point search

  uint32_t n_ = 0;
  uint32_t k_ = 0;
  float points_per_cell_ = 40.0f;  // tuned with bench_detect on the hand and whole-frame clouds
  Stats stats_{};
  // Grid geometry of the current frame.
  Point origin_{};
  float cell_ = 0;
  float inv_cell_ = 0;
  int32_t nx_ = 0, ny_ = 0, nz_ = 0;

  std::array<uint32_t, kMaxPoints> cell_of_{};   //!< per input point
  std::array<uint32_t, kMaxPoints> order_{};     //!< sorted slot -> input index
  std::array<float, kMaxPoints> sx_{}, sy_{}, sz_{};  //!< coordinates in sorted (cell) order
  std::array<uint32_t, kMaxCells + 1> start_{};  //!< first sorted slot of each cell
  // One cell's candidate block (coordinates, sorted slot, distances, selection scratch).
  std::array<float, kMaxCandidates> cx_{}, cy_{}, cz_{}, cd_{}, sel_{};
  std::array<uint32_t, kMaxCandidates> cslot_{}, sel_idx_{};
  float thresh_ = 0;
  float seen_per_cell_ = 0;  //!< point-weighted mean cell occupancy of the last binning
  std::array<uint32_t, kMaxPoints> occ_{};  //!< ids of the occupied cells, ascending
  uint32_t occupied_ = 0;  //!< selection threshold carried from query to query
  std::array<uint32_t, cfg::kMaxNeighbourEntries> nbr_{};
  std::array<float, cfg::kMaxNeighbourEntries> d2_{};
};

}  // namespace rt
