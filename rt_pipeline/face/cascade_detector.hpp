// CascadeDetector: a fixed-memory evaluator of OpenCV's trained frontal-face cascades (Viola-Jones boosted
// stumps over Haar or LBP features) on an 8-bit grey image, with OpenCV's multi-scale search and
// rectangle grouping.
//
// Why hand-written: OpenCV (cv::CascadeClassifier) is 684 MB with its -dev packages, throws exceptions and
// allocates on every call (cv::Mat pyramids, std::vector hits); dlib throws too. The firmware's rules
// (no exceptions, no heap after start-up, bounded work per frame) leave a small evaluator over data
// converted at build time (cascade_to_cpp.py). It follows OpenCV 4's CascadeClassifier::detectMultiScale
// as documented and as its data format implies:
//   * an image pyramid (factor = scale_step^k; bilinear resize, pixel-centre aligned) scanned with the
//     cascade's own window size; window step 2 px while factor <= 2, else 1 px (a parameter here,
//     fine_step_factor, counted from the smallest level searched: OpenCV's rule for a full search);
//   * Haar: integral image and squared integral image; each window's normaliser is
//     sqrt(area * sum(I^2) - sum(I)^2) over the window shrunk by one pixel on each side, and a stump goes
//     left when feature / normaliser < threshold;
//   * LBP: the 8-bit code of a 3x3 cell grid (each cell's sum >= the centre cell's sum), clockwise from
//     the top-left cell as the most significant bit; a stump goes left when the code's bit is set in
//     its 256-bit subset;
//   * a stage rejects when its sum < stage threshold - 1e-5 (OpenCV's THRESHOLD_EPS);
//   * groupRectangles(min_neighbors, eps = 0.2): partition by OpenCV's similarity predicate, average
//     each cluster, drop clusters of <= min_neighbors members and clusters inside a stronger one.
// What differs: OpenCV's resize uses 11-bit fixed-point weights, here 8-bit (a level's pixels can differ
// by one grey level); OpenCV rounds each level's size to whole pixels, here too, and maps hits back with
// the nominal factor as OpenCV does. Tests check recall/precision on human-labelled photos
// (tests/face) and stage-by-stage properties; OpenCV itself is not installed to compare hit for hit.
//
// Bounded work: at most max_windows windows are evaluated per call (the count is checked before each
// window; a call that reaches it says so in DetectStats) and at most kMaxLevels pyramid levels. A search
// region (tracking) restricts both the pixels resized and the windows to a box around the last face and
// the levels to a factor range.
#pragma once

#include <cstdint>

#include "firmware/base/fixed_vector.hpp"
#include "firmware/base/status.hpp"
#include "firmware/config/capacities.hpp"
#include "rt_pipeline/face/cascade_data.hpp"

namespace rt::face {

// The detector's capacities (firmware/config/capacities.hpp).
inline constexpr uint32_t kMaxFrameWidth = cfg::kMaxFaceImageWidth;
inline constexpr uint32_t kMaxFrameHeight = cfg::kMaxFaceImageHeight;
inline constexpr uint32_t kMaxRawHits = cfg::kMaxFaceRawHits;
inline constexpr uint32_t kMaxFaces = cfg::kMaxFaces;
inline constexpr uint32_t kMaxLevels = cfg::kMaxFacePyramidLevels;
inline constexpr uint32_t kMaxHaarFeatures = cfg::kMaxHaarFeatures;
inline constexpr uint32_t kMaxLbpFeatures = cfg::kMaxLbpFeatures;

//! A view of 8-bit grey pixels (not owned).
struct GrayView {
  const uint8_t* data = nullptr;
  uint32_t width = 0, height = 0;
  uint32_t stride = 0;  //!< bytes between rows
};

//! A face box in image pixels; `neighbors` is the number of raw windows grouped into it.
struct FaceBox {
  int32_t x = 0, y = 0, w = 0, h = 0;
  uint32_t neighbors = 0;
};

struct DetectParams {
  float scale_step = 1.1f;     //!< pyramid factor between levels (1.01..2)
  uint32_t min_size = 0;       //!< smallest face side in pixels (0: the cascade window)
  uint32_t max_size = 0;       //!< largest face side (0: the image)
  uint32_t min_neighbors = 3;  //!< groupRectangles threshold (0: raw windows, ungrouped)
  uint32_t max_windows = 400000;
  float group_eps = 0.2f;
  //! Windows step 2 px on levels up to this factor, 1 px above (OpenCV: 2). Measured from the smallest
  //! level searched, so a search that starts at a large face size keeps its coarse step as long.
  float fine_step_factor = 2.0f;
};

//! Restricts a call to a box (image pixels) and to levels whose factor lies in [min_factor, max_factor].
struct SearchRegion {
  int32_t x = 0, y = 0, w = 0, h = 0;
  float min_factor = 1.0f, max_factor = 1e9f;
};

struct DetectStats {
  uint32_t levels = 0;     //!< pyramid levels scanned
  uint32_t windows = 0;    //!< windows evaluated
  uint32_t raw_hits = 0;   //!< windows that passed every stage (kept up to kMaxRawHits)
  uint32_t pixels = 0;     //!< pyramid pixels resized and integrated
  uint8_t window_cap = 0;  //!< 1: stopped at max_windows
  uint8_t hit_cap = 0;     //!< 1: more than kMaxRawHits raw hits (extra ones dropped)
};

using FaceList = fw::FixedVector<FaceBox, kMaxFaces>;

class CascadeDetector {
 public:
  CascadeDetector() = default;
  CascadeDetector(const CascadeDetector&) = delete;
  CascadeDetector& operator=(const CascadeDetector&) = delete;

  //! Selects the cascade. InvalidArg when it exceeds the fixed capacities or is malformed.
  fw::Status init(const Cascade& cascade);
  const Cascade* cascade() const { return cascade_; }

  //! Detects faces in `image` (whole image, or `region` when not null). Faces are sorted by
  //! neighbours, then size, descending. InvalidArg for an image larger than kMaxFrameWidth x
  //! kMaxFrameHeight, a null/short view, or parameters out of range; NotReady before init().
  fw::Status detect(const GrayView& image, const DetectParams& params, const SearchRegion* region, FaceList* out,
                    DetectStats* stats);

  //! Runs the cascade on one window of the last level scanned (tests): the number of stages passed
  //! (stage_count means accepted).
  uint32_t stagesPassed(uint32_t x, uint32_t y) const;

 private:
  struct HaarOpt {
    int32_t ofs[3][4];
    float weight[3];
    uint8_t count;
  };
  struct LbpOpt {
    int32_t ofs[16];
  };
  struct RawHit {
    int32_t x, y, w, h;
  };
  struct ClusterAcc {
    int64_t x, y, w, h;
    uint32_t count;
  };
  static constexpr uint32_t kMaxClusters = cfg::kMaxFaceClusters;

  void prepareOffsets(uint32_t stride);
  void resizeAndIntegrate(const GrayView& image, float sx, float sy, int32_t px0, int32_t py0, uint32_t pw,
                          uint32_t ph);
  int32_t evalWindow(uint32_t base) const;  // stages passed; stage_count = accept
  void group(const DetectParams& params, FaceList* out);

  const Cascade* cascade_ = nullptr;
  uint32_t stride_ = 0;  // integral image row stride (patch width + 1)
  uint32_t patch_w_ = 0, patch_h_ = 0;
  int32_t norm_ofs_[4] = {};
  float norm_area_ = 0;
  HaarOpt haar_[kMaxHaarFeatures];
  LbpOpt lbp_[kMaxLbpFeatures];
  int32_t col_x0_[kMaxFrameWidth];
  uint8_t col_wx_[kMaxFrameWidth];
  fw::FixedVector<RawHit, kMaxRawHits> hits_;
  uint16_t labels_[kMaxRawHits];
  uint16_t slot_of_root_[kMaxRawHits];
  ClusterAcc acc_[kMaxClusters];
  FaceBox boxes_[kMaxClusters];
  uint32_t sum_[(kMaxFrameWidth + 1) * (kMaxFrameHeight + 1)];
  uint32_t sqsum_[(kMaxFrameWidth + 1) * (kMaxFrameHeight + 1)];
};

//! Intersection over union of two boxes (0 when either is empty).
float iou(const FaceBox& a, const FaceBox& b);

}  // namespace rt::face
