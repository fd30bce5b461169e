// Cascade detector: accuracy on the human-labelled photos, cascade mechanics, bounds and bad input.
#include <gtest/gtest.h>

#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <cmath>

#include "rt_pipeline/face/head_pose.hpp"
#include "tests/rt_pipeline/face/face_data.hpp"

namespace {

using rt::face::CascadeDetector;
using rt::face::DetectParams;
using rt::face::DetectStats;
using rt::face::FaceBox;
using rt::face::FaceList;

struct Group {
  std::string pgm;
  std::vector<FaceBox> truth;
};

std::vector<Group> groups() {
  std::map<std::string, Group> m;
  for (const auto& l : facetest::readLabels()) {
    m[l.pgm].pgm = l.pgm;
    m[l.pgm].truth.push_back(l.box);
  }
  std::vector<Group> out;
  for (auto& [k, g] : m) out.push_back(g);
  return out;
}

facetest::Score evaluate(const rt::face::Cascade& cascade, const DetectParams& params, double* ms_per_image) {
  auto det = std::make_unique<CascadeDetector>();
  EXPECT_EQ(det->init(cascade), fw::Status::Ok);
  facetest::Score s;
  const auto t0 = std::chrono::steady_clock::now();
  int images = 0;
  for (const auto& g : groups()) {
    fw::io::Image8 img;
    EXPECT_TRUE(facetest::loadPgm(g.pgm, &img)) << g.pgm;
    FaceList faces;
    DetectStats st;
    EXPECT_EQ(det->detect(facetest::view(img), params, nullptr, &faces, &st), fw::Status::Ok) << g.pgm;
    EXPECT_EQ(st.window_cap, 0) << g.pgm;
    EXPECT_EQ(st.hit_cap, 0) << g.pgm;
    facetest::score(g.truth, faces, 40, &s);
    ++images;
  }
  *ms_per_image = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / images;
  std::printf(
      "[ figures  ] %s: faces>=40px %d, hits %d, detections %d, false alarms %d: recall %.3f precision %.3f"
      " (%.1f ms/image, informative only)\n",
      cascade.name, s.labels, s.hits, s.detections, s.false_alarms, s.recall(), s.precision(), *ms_per_image);
  return s;
}

bool haveData() { return !facetest::readLabels().empty(); }

// Recall and precision at IoU >= 0.5 on the labelled faces of 40 px and more (21 of the 43; smaller
// labelled faces are "don't care"), OpenCV's default search (scale 1.1, min_neighbors 3, every size).
// Measured on x86-64 (rt_pipeline/face/README.md):
//   haarcascade_frontalface_alt      recall 20/21 = 0.952  precision 20/22 = 0.909
//   haarcascade_frontalface_default  recall 19/21 = 0.905  precision 19/29 = 0.655
//   lbpcascade_frontalface           recall 14/21 = 0.667  precision 14/20 = 0.700
// The floors sit one face below (arm64 fuses multiply-adds, so a borderline window may flip).
// The quick search (faces of 32 px and more only: a third of the windows) runs on the host and, for the
// alt and LBP cascades, under qemu, where the full search is skipped (too slow there). On x86-64:
//   haarcascade_frontalface_alt      recall 18/21 = 0.857  precision 18/18 = 1.000
//   haarcascade_frontalface_default  recall 17/21 = 0.810  precision 17/20 = 0.850
//   lbpcascade_frontalface           recall 14/21 = 0.667  precision 14/18 = 0.778
struct Floor {
  const rt::face::Cascade* cascade;
  double recall, precision;              // full search
  double quick_recall, quick_precision;  // min_size 32
};
const Floor kFloors[] = {
    {&rt::face::kHaarFrontalFaceAlt,     0.90, 0.86, 0.80, 0.94},
    {&rt::face::kHaarFrontalFaceDefault, 0.85, 0.62, 0.76, 0.80},
    {&rt::face::kLbpFrontalFace,         0.61, 0.66, 0.61, 0.73},
};

class FaceAccuracy : public ::testing::TestWithParam<Floor> {};

TEST_P(FaceAccuracy, RecallAndPrecisionAboveMeasuredFloors) {
  if (!haveData()) GTEST_SKIP() << "no labelled faces at " << facetest::facesDir();
#ifdef BACKREACH_EMULATED
  GTEST_SKIP() << GetParam().cascade->name
               << ": the full search is host only (too slow under qemu); "
                  "QuickSearch runs here";
#endif
  DetectParams p;
  p.max_windows = 4'000'000;  // photos up to 500x500 at every scale: no cap here (the cap is tested below)
  double ms = 0;
  const facetest::Score s = evaluate(*GetParam().cascade, p, &ms);
  EXPECT_EQ(s.labels, 21);
  EXPECT_GE(s.recall(), GetParam().recall);
  EXPECT_GE(s.precision(), GetParam().precision);
}

TEST_P(FaceAccuracy, QuickSearchAboveMeasuredFloors) {
  if (!haveData()) GTEST_SKIP() << "no labelled faces at " << facetest::facesDir();
#ifdef BACKREACH_EMULATED
  if (GetParam().cascade == &rt::face::kHaarFrontalFaceDefault)
    GTEST_SKIP() << "the default cascade is the slowest: host only (the alt and LBP cascades run under qemu)";
#endif
  DetectParams p;
  p.min_size = 32;
  p.max_windows = 4'000'000;
  double ms = 0;
  const facetest::Score s = evaluate(*GetParam().cascade, p, &ms);
  EXPECT_EQ(s.labels, 21);
  EXPECT_GE(s.recall(), GetParam().quick_recall);
  EXPECT_GE(s.precision(), GetParam().quick_precision);
}

INSTANTIATE_TEST_SUITE_P(Cascades, FaceAccuracy, ::testing::ValuesIn(kFloors),
                         [](const ::testing::TestParamInfo<Floor>& p) {
                           const std::string n = p.param.cascade->name;
                           return n.substr(0, 3) == "lbp" ? std::string("lbp") : n.substr(24);
                         });

// A face cropped from a labelled photo: the detector finds it in a search region around it with far
// fewer windows than the full frame.
TEST(FaceDetector, SearchRegionFindsTheFaceWithLessWork) {
  if (!haveData()) GTEST_SKIP() << "no labelled faces at " << facetest::facesDir();
  const auto labels = facetest::readLabels();
  auto det = std::make_unique<CascadeDetector>();
  ASSERT_EQ(det->init(rt::face::kHaarFrontalFaceAlt), fw::Status::Ok);
  int found = 0, tried = 0;
  for (const auto& l : labels) {
    if (l.box.w < 60) continue;
    fw::io::Image8 img;
    ASSERT_TRUE(facetest::loadPgm(l.pgm, &img));
    FaceList full, roi;
    DetectStats sf, sr;
    DetectParams p;
    p.min_size = 48;
    ASSERT_EQ(det->detect(facetest::view(img), p, nullptr, &full, &sf), fw::Status::Ok);
    rt::face::SearchRegion r{l.box.x - l.box.w / 2, l.box.y - l.box.h / 2,  l.box.w * 2,
                             l.box.h * 2,           l.box.w / 20.0f / 1.4f, l.box.w / 20.0f * 1.4f};
    p.min_neighbors = 1;
    ASSERT_EQ(det->detect(facetest::view(img), p, &r, &roi, &sr), fw::Status::Ok);
    ++tried;
    for (size_t i = 0; i < roi.size(); ++i)
      if (rt::face::iou(roi[i], l.box) >= 0.5f) {
        ++found;
        break;
      }
    EXPECT_LT(sr.windows * 10, sf.windows) << l.pgm;
  }
  ASSERT_GE(tried, 5);
  EXPECT_GE(found, tried - 1);
}

TEST(FaceDetector, WindowCapBoundsTheWork) {
  std::vector<uint8_t> px(640 * 480);
  for (size_t i = 0; i < px.size(); ++i) px[i] = static_cast<uint8_t>((i * 2654435761u) >> 24);  // texture
  auto det = std::make_unique<CascadeDetector>();
  ASSERT_EQ(det->init(rt::face::kHaarFrontalFaceDefault), fw::Status::Ok);
  DetectParams p;
  p.max_windows = 5000;
  FaceList out;
  DetectStats st;
  ASSERT_EQ(det->detect({px.data(), 640, 480, 640}, p, nullptr, &out, &st), fw::Status::Ok);
  EXPECT_EQ(st.windows, 5000u);
  EXPECT_EQ(st.window_cap, 1);
  p.max_windows = 10'000'000;
  ASSERT_EQ(det->detect({px.data(), 640, 480, 640}, p, nullptr, &out, &st), fw::Status::Ok);
  EXPECT_GT(st.windows, 5000u);
  EXPECT_EQ(st.window_cap, 0);
  EXPECT_LE(st.levels, rt::face::kMaxLevels);
}

TEST(FaceDetector, FlatImageHasNoFace) {
  std::vector<uint8_t> px(320 * 240, 128);
  auto det = std::make_unique<CascadeDetector>();
  for (const auto* c : {&rt::face::kHaarFrontalFaceAlt, &rt::face::kLbpFrontalFace}) {
    ASSERT_EQ(det->init(*c), fw::Status::Ok);
    FaceList out;
    DetectStats st;
    ASSERT_EQ(det->detect({px.data(), 320, 240, 320}, DetectParams{}, nullptr, &out, &st), fw::Status::Ok);
    EXPECT_EQ(out.size(), 0u) << c->name;
    EXPECT_EQ(st.raw_hits, 0u) << c->name;
    EXPECT_GT(st.windows, 1000u);
  }
}

TEST(FaceDetector, BadInputIsRefused) {
  std::vector<uint8_t> px(700 * 700, 0);
  auto det = std::make_unique<CascadeDetector>();
  FaceList out;
  DetectStats st;
  EXPECT_EQ(det->detect({px.data(), 64, 64, 64}, DetectParams{}, nullptr, &out, &st), fw::Status::NotReady);
  ASSERT_EQ(det->init(rt::face::kLbpFrontalFace), fw::Status::Ok);
  EXPECT_EQ(det->detect({nullptr, 64, 64, 64}, DetectParams{}, nullptr, &out, &st), fw::Status::InvalidArg);
  EXPECT_EQ(det->detect({px.data(), 700, 480, 700}, DetectParams{}, nullptr, &out, &st), fw::Status::InvalidArg);
  EXPECT_EQ(det->detect({px.data(), 64, 64, 32}, DetectParams{}, nullptr, &out, &st), fw::Status::InvalidArg);
  EXPECT_EQ(det->detect({px.data(), 0, 64, 64}, DetectParams{}, nullptr, &out, &st), fw::Status::InvalidArg);
  DetectParams bad;
  bad.scale_step = 1.0f;
  EXPECT_EQ(det->detect({px.data(), 64, 64, 64}, bad, nullptr, &out, &st), fw::Status::InvalidArg);
  rt::face::SearchRegion r{0, 0, 64, 64, 2.0f, 1.0f};
  EXPECT_EQ(det->detect({px.data(), 64, 64, 64}, DetectParams{}, &r, &out, &st), fw::Status::InvalidArg);
  // Smaller than the window, or a region outside the image: nothing to scan, no error.
  EXPECT_EQ(det->detect({px.data(), 10, 10, 10}, DetectParams{}, nullptr, &out, &st), fw::Status::Ok);
  rt::face::SearchRegion away{1000, 1000, 50, 50, 1.0f, 2.0f};
  EXPECT_EQ(det->detect({px.data(), 64, 64, 64}, DetectParams{}, &away, &out, &st), fw::Status::Ok);
  EXPECT_EQ(st.windows, 0u);
  EXPECT_EQ(det->detect({px.data(), 64, 64, 64}, DetectParams{}, nullptr, nullptr, &st), fw::Status::InvalidArg);
}

TEST(FaceDetector, MalformedCascadeIsRefused) {
  rt::face::Cascade c = rt::face::kLbpFrontalFace;
  c.feature_count = 10;  // the stumps refer to features beyond
  CascadeDetector* det = new CascadeDetector;
  EXPECT_EQ(det->init(c), fw::Status::InvalidArg);
  c = rt::face::kHaarFrontalFaceAlt;
  c.stage_count = 0;
  EXPECT_EQ(det->init(c), fw::Status::InvalidArg);
  c = rt::face::kHaarFrontalFaceAlt;
  c.haar_features = nullptr;
  EXPECT_EQ(det->init(c), fw::Status::InvalidArg);
  delete det;
}

TEST(FaceDetector, ConvertedCascadesMatchTheirXml) {
  // The build-time conversion kept every stage and weak classifier (counts from the XML files).
  EXPECT_EQ(rt::face::kHaarFrontalFaceAlt.stage_count, 22);
  EXPECT_EQ(rt::face::kHaarFrontalFaceAlt.weak_count, 2135);
  EXPECT_EQ(rt::face::kHaarFrontalFaceAlt.width, 20);
  EXPECT_EQ(rt::face::kHaarFrontalFaceDefault.stage_count, 25);
  EXPECT_EQ(rt::face::kHaarFrontalFaceDefault.weak_count, 2913);
  EXPECT_EQ(rt::face::kLbpFrontalFace.stage_count, 20);
  EXPECT_EQ(rt::face::kLbpFrontalFace.weak_count, 139);
  EXPECT_EQ(rt::face::kLbpFrontalFace.feature_count, 136);
  // First stage of the alt cascade as in the XML: 3 stumps, threshold 0.822689414024353.
  EXPECT_EQ(rt::face::kHaarFrontalFaceAlt.stages[0].count, 3);
  EXPECT_FLOAT_EQ(rt::face::kHaarFrontalFaceAlt.stages[0].threshold, 0.822689414024353f);
}

TEST(FaceDetector, SameInputSameFaces) {
  if (!haveData()) GTEST_SKIP() << "no labelled faces at " << facetest::facesDir();
  fw::io::Image8 img;
  ASSERT_TRUE(facetest::loadPgm("2008_001322.pgm", &img));
  auto det = std::make_unique<CascadeDetector>();
  ASSERT_EQ(det->init(rt::face::kLbpFrontalFace), fw::Status::Ok);
  FaceList a, b;
  DetectStats sa, sb;
  ASSERT_EQ(det->detect(facetest::view(img), DetectParams{}, nullptr, &a, &sa), fw::Status::Ok);
  ASSERT_EQ(det->detect(facetest::view(img), DetectParams{}, nullptr, &b, &sb), fw::Status::Ok);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_GT(a.size(), 0u);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].x, b[i].x);
    EXPECT_EQ(a[i].w, b[i].w);
    EXPECT_EQ(a[i].neighbors, b[i].neighbors);
  }
  EXPECT_EQ(sa.windows, sb.windows);
}

TEST(FaceDetector, IoU) {
  EXPECT_FLOAT_EQ(rt::face::iou({0, 0, 10, 10, 0}, {0, 0, 10, 10, 0}), 1.0f);
  EXPECT_FLOAT_EQ(rt::face::iou({0, 0, 10, 10, 0}, {5, 0, 10, 10, 0}), 50.0f / 150.0f);
  EXPECT_FLOAT_EQ(rt::face::iou({0, 0, 10, 10, 0}, {20, 0, 10, 10, 0}), 0.0f);
  EXPECT_FLOAT_EQ(rt::face::iou({0, 0, 0, 10, 0}, {0, 0, 10, 10, 0}), 0.0f);
}

// The head model (rt_pipeline/face/head_pose.hpp) against the labelled eye centres, on the boxes this
// detector gives (the alt cascade's boxes matched to labels at IoU >= 0.5): the eye line below the box
// top, as a fraction of the box height, and the box width in interpupillary distances, which with a
// 63 mm IPD gives the nominal face width.
TEST(FaceData, HeadModelMatchesTheLabelledEyes) {
  if (!haveData()) GTEST_SKIP() << "no labelled faces at " << facetest::facesDir();
  auto det = std::make_unique<CascadeDetector>();
  ASSERT_EQ(det->init(rt::face::kHaarFrontalFaceAlt), fw::Status::Ok);
  const auto labels = facetest::readLabels();
  double line = 0, width = 0;
  int n = 0;
  std::string loaded;
  fw::io::Image8 img;
  FaceList faces;
  DetectParams p;
  p.min_size = 30;  // the labelled faces are 37 px and more
  p.max_windows = 4'000'000;
  for (const auto& l : labels) {
    if (l.pgm != loaded) {
      ASSERT_TRUE(facetest::loadPgm(l.pgm, &img));
      DetectStats st;
      ASSERT_EQ(det->detect(facetest::view(img), p, nullptr, &faces, &st), fw::Status::Ok);
      loaded = l.pgm;
    }
    for (size_t i = 0; i < faces.size(); ++i) {
      if (rt::face::iou(faces[i], l.box) < 0.5f) continue;
      const double eye_y = 0.5 * (l.eye_r_y + l.eye_l_y);
      const double ipd_px = std::hypot(l.eye_l_x - l.eye_r_x, l.eye_l_y - l.eye_r_y);
      line += (eye_y + 0.5 - faces[i].y) / faces[i].h;
      width += faces[i].w / ipd_px;
      ++n;
      break;
    }
  }
  ASSERT_GE(n, 20);
  line /= n;
  width /= n;
  const rt::face::HeadModel model;
  std::printf("[ figures  ] %d faces: eye line %.3f of the box height; box width %.2f IPDs (model: %.3f, %.2f)\n", n,
              line, width, model.eye_line, model.face_width_m / model.ipd_m);
  EXPECT_NEAR(line, model.eye_line, 0.04);
  EXPECT_NEAR(width, model.face_width_m / model.ipd_m, 0.3);
}

}  // namespace
