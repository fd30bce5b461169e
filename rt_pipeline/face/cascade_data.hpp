// Compact, read-only form of OpenCV's trained face cascades, compiled into the firmware.
//
// The data is generated at build time by cascade_to_cpp.py from the XML that Debian's opencv-data
// installs (/usr/share/opencv4/{haarcascades,lbpcascades}); nothing of OpenCV is used at run time.
// Only what the evaluator implements is representable: BOOST stages of stumps (one split, two leaves),
// upright Haar features of 1..3 weighted rectangles, and LBP features (a 3x3 grid of equal cells) with
// 256-bit category subsets. Stage thresholds are stored as in the XML.
#pragma once

#include <cstdint>

namespace rt::face {

enum class CascadeType : uint8_t { Haar, Lbp };

//! A weighted rectangle in window pixels.
struct HaarRect {
  uint8_t x, y, w, h;
  float weight;
};

struct HaarFeature {
  HaarRect rects[3];
  uint8_t count;  //!< rectangles used (1..3)
};

//! The top-left cell of a 3x3 grid of w x h cells.
struct LbpFeature {
  uint8_t x, y, w, h;
};

//! Haar stump: left when feature value / window stddev-normaliser < threshold.
struct HaarStump {
  uint16_t feature;
  float threshold;
  float left, right;
};

//! LBP stump: left when bit `code` of `subset` is set.
struct LbpStump {
  uint16_t feature;
  uint32_t subset[8];
  float left, right;
};

struct CascadeStage {
  uint16_t first;  //!< index of the stage's first weak classifier
  uint16_t count;
  float threshold;
};

struct Cascade {
  const char* name;
  CascadeType type;
  uint8_t width, height;  //!< detection window in pixels
  uint16_t stage_count;
  const CascadeStage* stages;
  uint16_t weak_count;
  uint16_t feature_count;
  const HaarStump* haar_weak;        //!< Haar only
  const LbpStump* lbp_weak;          //!< LBP only
  const HaarFeature* haar_features;  //!< Haar only
  const LbpFeature* lbp_features;    //!< LBP only
};

// Compiled in (rt_pipeline/face/CMakeLists.txt): from lbpcascade_frontalface.xml,
// haarcascade_frontalface_alt.xml and haarcascade_frontalface_default.xml.
extern const Cascade kLbpFrontalFace;
extern const Cascade kHaarFrontalFaceAlt;
extern const Cascade kHaarFrontalFaceDefault;

}  // namespace rt::face
