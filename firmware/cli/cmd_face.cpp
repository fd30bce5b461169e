// backreach face: the face detector / tracker on 8-bit grey images (PGM or PNG) or a folder of frames;
// face boxes, head position and eye positions (display coordinates), and timings.
#include <dirent.h>
#include <sys/stat.h>

#include <strings.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/cli/report.hpp"
#include "firmware/io/file_bytes.hpp"
#include "firmware/io/pgm.hpp"
#include "firmware/io/png.hpp"
#include "rt_pipeline/face/face_tracker.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach face IMAGE|DIR [options]\n"
    "  IMAGE is an 8-bit grey PGM or PNG; DIR holds frames (*.pgm, *.png, in name order) that are tracked\n"
    "  as a 30 fps sequence (full-frame acquisition, then tracking around the last face).\n"
    "  Images larger than 640x640 are halved until they fit (the scale is reported; boxes are in the\n"
    "  original image's pixels).\n"
    "  --json                   one JSON object per image (and a summary line for a folder)\n"
    "  --cascade NAME           alt (default), default or lbp: OpenCV's frontal-face cascades\n"
    "  --min-size PX            smallest face side searched on a full frame (default 24 for an image,\n"
    "                           40 for a folder, as on the kiosk's webcam)\n"
    "  --min-neighbors N        grouping threshold (default 3)\n"
    "  --hfov DEG               the camera's horizontal field of view, for the head position (default 60)\n"
    "  --face-width M           nominal face width in metres (default 0.18)\n"
    "  --repeat N               run each image N times, report the median time (default 1)\n";

const rt::face::Cascade* cascadeByName(const char* n) {
  if (!std::strcmp(n, "alt")) return &rt::face::kHaarFrontalFaceAlt;
  if (!std::strcmp(n, "default")) return &rt::face::kHaarFrontalFaceDefault;
  if (!std::strcmp(n, "lbp")) return &rt::face::kLbpFrontalFace;
  return nullptr;
}

bool endsWith(const std::string& s, const char* suf) {
  const size_t n = std::strlen(suf);
  return s.size() >= n && !strcasecmp(s.c_str() + s.size() - n, suf);
}

// Reads an 8-bit grey PGM or PNG. Unsupported for 16-bit images.
fw::Status readGrey(const std::string& path, fw::io::Image8* out, fw::ErrorText* err) {
  if (endsWith(path, ".png")) {
    fw::io::Image16 img;
    FW_TRY(fw::io::readPng(path.c_str(), &img, err));
    if (img.maxval > 255) {
      return fw::fail(err, fw::Status::Unsupported, "%s: a 16-bit PNG; the face detector takes 8-bit grey",
                      path.c_str());
    }
    out->width = img.width;
    out->height = img.height;
    out->pixels.assign(img.pixels.begin(), img.pixels.end());
    return fw::Status::Ok;
  }
  return fw::io::readPgm(path.c_str(), out, err);
}

// Halves (2x2 mean) until the image fits the detector; returns the scale factor applied.
int fitToDetector(fw::io::Image8* img) {
  int scale = 1;
  while (img->width > rt::face::kMaxFrameWidth || img->height > rt::face::kMaxFrameHeight) {
    const uint32_t w = img->width / 2, h = img->height / 2;
    std::vector<uint8_t> p(size_t{w} * h);
    for (uint32_t y = 0; y < h; ++y)
      for (uint32_t x = 0; x < w; ++x) {
        const uint8_t* r0 = img->pixels.data() + size_t{2 * y} * img->width + 2 * x;
        const uint8_t* r1 = r0 + img->width;
        p[size_t{y} * w + x] = static_cast<uint8_t>((r0[0] + r0[1] + r1[0] + r1[1] + 2) / 4);
      }
    img->width = w;
    img->height = h;
    img->pixels.swap(p);
    scale *= 2;
  }
  return scale;
}

void writeFaceBox(Json& j, const char* key, const rt::face::FaceBox& b, int s) {
  j.beginArray(key).value(double(b.x * s)).value(double(b.y * s)).value(double(b.w * s)).value(double(b.h * s));
  j.endArray();
}

// The command's options: the input, the cascade and its search, the camera's field of view, the head model.
struct FaceOptions {
  const char* input = nullptr;
  const rt::face::Cascade* cascade = &rt::face::kHaarFrontalFaceAlt;
  uint32_t min_size = 0, min_neighbors = 3, repeat = 1;
  float hfov = 60.0f, face_width = rt::face::HeadModel{}.face_width_m;
  CommonOptions opt;
};

// Returns -1 to go on, else the exit status (help, or a usage error already reported).
int parseFaceOptions(Args& a, FaceOptions& f) {
  f.opt.accepts = CommonOptions::kJson;
  const int prc = parseOptions(a, f.opt, nullptr, kUsage, [&](const char* o) {
    bool ok = true;
    if (!std::strcmp(o, "--cascade")) {
      const char* n = nullptr;
      ok = a.str(o, n);
      if (ok && !(f.cascade = cascadeByName(n))) return a.fail("--cascade: '%s' is not alt, default or lbp", n), -1;
    } else if (!std::strcmp(o, "--min-size")) {
      ok = a.u32(o, f.min_size, 20, 640);
    } else if (!std::strcmp(o, "--min-neighbors")) {
      ok = a.u32(o, f.min_neighbors, 0, 100);
    } else if (!std::strcmp(o, "--hfov")) {
      ok = a.f32(o, f.hfov, 10.0f, 170.0f);
    } else if (!std::strcmp(o, "--face-width")) {
      ok = a.f32(o, f.face_width, 0.05f, 0.5f);
    } else if (!std::strcmp(o, "--repeat")) {
      ok = a.u32(o, f.repeat, 1, 10000);
    } else if (o[0] == '-') {
      return a.fail("unknown option '%s'\n%s", o, kUsage), -1;
    } else if (!f.input) {
      f.input = o;
    } else {
      return a.fail("one IMAGE or DIR only ('%s')", o), -1;
    }
    return ok ? 1 : -1;
  });
  if (prc >= 0) return prc;
  if (!f.input) return a.fail("no IMAGE or DIR\n%s", kUsage), 2;
  return -1;
}

// The frames: the image, or a folder's .pgm and .png files in name order (`folder`). Returns -1 to go on,
// else the exit status (the reason reported).
int listFrames(Args& a, const char* input, std::vector<std::string>& files, bool& folder) {
  struct stat st {};
  if (stat(input, &st) != 0) return a.fail("%s: %s", input, std::strerror(errno)), 1;
  folder = S_ISDIR(st.st_mode);
  if (!folder) {
    files.push_back(input);
    return -1;
  }
  DIR* d = opendir(input);
  if (!d) return a.fail("%s: %s", input, std::strerror(errno)), 1;
  while (dirent* e = readdir(d)) {
    const std::string n = e->d_name;
    if (endsWith(n, ".pgm") || endsWith(n, ".png")) files.push_back(std::string(input) + "/" + n);
  }
  closedir(d);
  std::sort(files.begin(), files.end());
  if (files.empty()) return a.fail("%s: no .pgm or .png frames", input), 1;
  return -1;
}

// The trackers and what the frames counted.
struct FaceRun {
  std::unique_ptr<rt::face::FaceTracker> tracker;
  rt::face::HeadTracker head;
  rt::face::HeadCalibration cal;
  bool folder = false;
  std::vector<double> all_ms;
  uint32_t found = 0, full_frames = 0;
  int failures = 0;
};

// One frame's result, as the JSON line and the text line write it.
struct FaceFrame {
  const char* path;
  uint32_t width, height;  // as read, before fitting to the detector
  int scale;
  rt::face::FaceObservation obs;
  fw::Result<hal::Vec3> head_camera, head_display;
  rt::EyePositions eyes;
  double median_ms;
  uint32_t runs;
};

void writeFaceJson(const FaceOptions& f, const FaceFrame& r) {
  const rt::face::FaceObservation& obs = r.obs;
  Json j(stdout);
  j.beginObject();
  j.kv("file", r.path).kv("width", r.width).kv("height", r.height).kv("scale", int64_t{r.scale});
  j.kv("cascade", f.cascade->name).kv("mode", obs.full_frame ? "full" : "track");
  j.kv("found", obs.found != 0);
  if (obs.found) {
    writeFaceBox(j, "box", obs.box, r.scale);
    j.kv("neighbors", obs.box.neighbors);
    if (r.head_camera.ok()) j.kv("head_camera_m", r.head_camera.value());
    if (r.head_display.ok()) j.kv("head_display_m", r.head_display.value());
  }
  j.beginObject("eyes").kv("left", r.eyes.left).kv("right", r.eyes.right).kv("tracked", r.eyes.tracked != 0);
  j.endObject();
  j.kv("candidates", obs.candidates).kv("windows", obs.stats.windows).kv("levels", obs.stats.levels);
  j.kv("window_cap", obs.stats.window_cap != 0);
  j.beginObject("time_ms").kv("detect_median", r.median_ms).kv("runs", r.runs).endObject();
  j.endObject();
  j.line();
}

void writeFaceText(const FaceOptions& f, const FaceFrame& r) {
  const rt::face::FaceObservation& obs = r.obs;
  const int scale = r.scale;
  std::printf("%s: %ux%u%s, %s, %s: ", r.path, r.width, r.height, scale > 1 ? " (halved)" : "", f.cascade->name,
              obs.full_frame ? "full frame" : "tracking");
  if (obs.found) {
    std::printf("face %d,%d %dx%d", obs.box.x * scale, obs.box.y * scale, obs.box.w * scale, obs.box.h * scale);
    if (r.head_display.ok()) {
      const hal::Vec3 hd = r.head_display.value();
      const rt::EyePositions& eyes = r.eyes;
      std::printf("; head %.3f %.3f %.3f m; eyes L %.3f %.3f %.3f R %.3f %.3f %.3f", hd.x, hd.y, hd.z, eyes.left.x,
                  eyes.left.y, eyes.left.z, eyes.right.x, eyes.right.y, eyes.right.z);
    }
  } else {
    std::printf("no face");
  }
  std::printf("; %u windows, %.2f ms\n", obs.stats.windows, r.median_ms);
}

// Frame `fi` of the input: detected (a photo `repeat` times from scratch, a sequence once, tracking), the
// head and eyes placed, its line written.
void faceFrame(const FaceOptions& f, FaceRun& run, const std::string& path, size_t fi) {
  constexpr int64_t kFrameNs = 33'333'333;
  fw::io::Image8 img;
  fw::ErrorText err;
  if (readGrey(path, &img, &err) != fw::Status::Ok) {
    std::fprintf(stderr, "backreach face: %s\n", err.text);
    ++run.failures;
    return;
  }
  const uint32_t orig_w = img.width, orig_h = img.height;
  const int scale = fitToDetector(&img);
  const rt::face::GrayView v{img.pixels.data(), img.width, img.height, img.width};
  // Intrinsics of a pinhole camera with the given field of view at this image size.
  rt::face::HeadCalibration& cal = run.cal;
  cal.intrinsics.width = img.width;
  cal.intrinsics.height = img.height;
  cal.intrinsics.fx = cal.intrinsics.fy =
      0.5f * static_cast<float>(img.width) / std::tan(0.5f * f.hfov * 3.14159265f / 180.0f);
  cal.intrinsics.cx = 0.5f * static_cast<float>(img.width) - 0.5f;
  cal.intrinsics.cy = 0.5f * static_cast<float>(img.height) - 0.5f;

  rt::face::FaceObservation obs;
  std::vector<double> ms;
  fw::Status s = fw::Status::Ok;
  for (uint32_t r = 0; r < f.repeat; ++r) {
    // A photo (or a repeat): always the same search, from scratch or from the same state.
    if (!run.folder) run.tracker->reset();
    const auto t0 = std::chrono::steady_clock::now();
    s = run.tracker->update(v, &obs);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (run.folder) break;  // a sequence advances once per frame
  }
  if (s != fw::Status::Ok) {
    std::fprintf(stderr, "backreach face: %s: %s\n", path.c_str(), fw::statusName(s));
    ++run.failures;
    return;
  }
  const double med = percentile(ms, 0.5);
  run.all_ms.push_back(med);
  if (obs.found) ++run.found;
  if (obs.full_frame) ++run.full_frames;
  const int64_t t = static_cast<int64_t>(fi) * kFrameNs;
  const auto hc = obs.found ? rt::face::headInCamera(obs.box, cal) : fw::Result<hal::Vec3>(fw::Status::NotReady);
  const auto hd = obs.found ? rt::face::headInDisplay(obs.box, cal) : fw::Result<hal::Vec3>(fw::Status::NotReady);
  const rt::EyePositions eyes =
      run.folder ? run.head.update(hd.ok(), hd.ok() ? hd.value() : hal::Vec3{}, t, t, cal.model.ipd_m)
                 : (hd.ok() ? rt::face::eyesAround(hd.value(), cal.model.ipd_m, 0, 1)
                            : rt::face::eyesAround(rt::face::HeadTrackerParams{}.default_head, cal.model.ipd_m, 0, 0));
  const FaceFrame r{path.c_str(), orig_w, orig_h, scale, obs, hc, hd, eyes, med, static_cast<uint32_t>(ms.size())};
  if (f.opt.json) writeFaceJson(f, r);
  else writeFaceText(f, r);
}

// A folder's summary: the frames, how many had a face, the full-frame searches, the detection times.
void writeFaceSummary(const FaceOptions& f, const FaceRun& run) {
  if (f.opt.json) {
    Json j(stdout);
    j.beginObject().beginObject("summary");
    j.kv("frames", static_cast<uint32_t>(run.all_ms.size())).kv("found", run.found).kv("full_frame", run.full_frames);
    j.kv("failures", int64_t{run.failures});
    if (!run.all_ms.empty())
      j.kv("detect_ms_median", percentile(run.all_ms, 0.5)).kv("detect_ms_max", percentile(run.all_ms, 1.0));
    j.endObject().endObject();
    j.line();
  } else {
    std::printf("%zu frames, face in %u, full-frame searches %u, median %.2f ms\n", run.all_ms.size(), run.found,
                run.full_frames, run.all_ms.empty() ? 0.0 : percentile(run.all_ms, 0.5));
  }
}

}  // namespace

int cmdFace(int argc, char** argv) {
  Args a("face", argc, argv);
  FaceOptions f;
  if (const int prc = parseFaceOptions(a, f); prc >= 0) return prc;
  std::vector<std::string> files;
  auto run = std::make_unique<FaceRun>();
  if (const int lrc = listFrames(a, f.input, files, run->folder); lrc >= 0) return lrc;
  rt::face::FaceTrackerParams tp;
  tp.acquire.min_size = f.min_size ? f.min_size : (run->folder ? 40 : 24);
  tp.acquire.min_neighbors = f.min_neighbors;
  if (!run->folder) tp.acquire.max_windows = 4'000'000;  // a photo: every scale, no cap
  run->tracker = std::make_unique<rt::face::FaceTracker>();
  if (run->tracker->init(*f.cascade, tp) != fw::Status::Ok) return a.fail("cascade %s refused", f.cascade->name), 1;
  run->cal.model.face_width_m = f.face_width;
  for (size_t fi = 0; fi < files.size(); ++fi) faceFrame(f, *run, files[fi], fi);
  if (run->folder) writeFaceSummary(f, *run);
  return run->failures ? 1 : 0;
}

}  // namespace cli
