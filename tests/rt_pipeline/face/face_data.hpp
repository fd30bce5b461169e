// The shared labelled face photos (BACKREACH_DATA_DIR/faces): boxes.csv rows and image loading for tests.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "firmware/base/error_text.hpp"
#include "firmware/io/pgm.hpp"
#include "rt_pipeline/face/cascade_detector.hpp"

namespace facetest {

struct Label {
  std::string pgm;
  rt::face::FaceBox box;
  float eye_r_x = 0, eye_r_y = 0, eye_l_x = 0, eye_l_y = 0;
};

inline std::string facesDir() { return std::string(BACKREACH_DATA_DIR) + "/faces"; }

//! Reads boxes.csv; empty when the file is absent.
inline std::vector<Label> readLabels() {
  std::vector<Label> out;
  FILE* f = std::fopen((facesDir() + "/boxes.csv").c_str(), "r");
  if (!f) return out;
  char line[512];
  bool header = true;
  while (std::fgets(line, sizeof line, f)) {
    if (header) {
      header = false;
      continue;
    }
    char split[32], image[64], pgm[64];
    int w, h, l, t, bw, bh, ign;
    float erx, ery, elx, ely, liou;
    if (std::sscanf(line, "%31[^,],%63[^,],%63[^,],%d,%d,%d,%d,%d,%d,%d,%f,%f,%f,%f,%f", split, image, pgm, &w, &h, &l,
                    &t, &bw, &bh, &ign, &erx, &ery, &elx, &ely, &liou) == 15) {
      Label lab;
      lab.pgm = pgm;
      lab.box = rt::face::FaceBox{l, t, bw, bh, 0};
      lab.eye_r_x = erx, lab.eye_r_y = ery, lab.eye_l_x = elx, lab.eye_l_y = ely;
      out.push_back(lab);
    }
  }
  std::fclose(f);
  return out;
}

inline bool loadPgm(const std::string& name, fw::io::Image8* img) {
  fw::ErrorText err;
  return fw::io::readPgm((facesDir() + "/pgm/" + name).c_str(), img, &err) == fw::Status::Ok;
}

inline rt::face::GrayView view(const fw::io::Image8& img) {
  return rt::face::GrayView{img.pixels.data(), img.width, img.height, img.width};
}

//! Matching at IoU >= 0.5, greedy by IoU. Labels smaller than `min_side` are "don't care": a detection on
//! one counts neither as a hit nor as a false alarm.
struct Score {
  int labels = 0, hits = 0, detections = 0, false_alarms = 0;
  double recall() const { return labels ? static_cast<double>(hits) / labels : 0.0; }
  double precision() const {
    const int counted = hits + false_alarms;
    return counted ? static_cast<double>(hits) / counted : 0.0;
  }
};

inline void score(const std::vector<rt::face::FaceBox>& truth, const rt::face::FaceList& dets, int min_side, Score* s) {
  std::vector<bool> used(truth.size(), false);
  for (const auto& t : truth)
    if (t.w >= min_side) ++s->labels;
  for (size_t d = 0; d < dets.size(); ++d) {
    ++s->detections;
    int best = -1;
    float best_iou = 0.5f;
    for (size_t i = 0; i < truth.size(); ++i) {
      const float v = rt::face::iou(truth[i], dets[d]);
      if (!used[i] && v >= best_iou) best = static_cast<int>(i), best_iou = v;
    }
    if (best < 0) {
      ++s->false_alarms;
      continue;
    }
    used[best] = true;
    if (truth[best].w >= min_side) ++s->hits;
  }
}

}  // namespace facetest
