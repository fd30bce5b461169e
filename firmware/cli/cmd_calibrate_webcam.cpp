// backreach calibrate --webcam: the webcam's pose in display coordinates from the face tracker's head
// positions at marked stations (fw::calib::solveWebcamPose). The viewer stands at each station in turn (by
// default on the display's axis at 0.5 m and 1.2 m from the glass, the point between the eyes level with the
// display's centre) and looks at the display; the face tracker runs on the webcam (`--device`, default the
// configuration's webcam.device) or on a recorded stream (`--frames DIR`: DIR/station_1, DIR/station_2, ...
// each a folder of 8-bit grey PGM/PNG frames, tracked as a 30 fps sequence) and its head positions there are
// the readings. The pose is printed and written, with the rest of the configuration, to a NEW file
// (atomically; never the configuration itself; an existing file only after a yes or with --yes), which
// `config check` accepts. A refusal (too few readings, stations too close, the readings scattered, a scale or
// rotation far off) exits 1 with the message that says what to do.
#include <dirent.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/v4l2/v4l2_camera.hpp"
#include "drivers/v4l2/v4l2_io.hpp"
#include "firmware/calib/webcam_pose.hpp"
#include "firmware/cli/calibration_output.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/config/config_file.hpp"
#include "firmware/config/last_good.hpp"
#include "firmware/io/pgm.hpp"
#include "firmware/io/png.hpp"
#include "rt_pipeline/face/face_tracker.hpp"
#include "rt_pipeline/face/head_pose.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach calibrate --webcam [options]\n"
    "Finds the webcam's pose on the display from the viewer's head at marked stations: stand at each station\n"
    "(on the display's axis, the point between the eyes level with the display's centre) and look at the display.\n"
    "  --config FILE       the configuration to start from (its webcam.pose and intrinsics; default: the defaults)\n"
    "  --out FILE          write the configuration with the new webcam.pose here (default FILE.calibrated with\n"
    "                      --config, else backreach-calibrated.toml); never the configuration itself; an\n"
    "                      existing file is replaced only after a yes on stdin or with --yes\n"
    "  --yes               replace an existing --out file without asking\n"
    "  --stations D1,D2..  the stations' distances in front of the glass, metres (default 0.5,1.2; 2 to 8)\n"
    "  --readings N        head readings per station (default 30)\n"
    "  --device DEV        the V4L2 webcam (default: the configuration's webcam.device, else /dev/video0)\n"
    "  --frames DIR        a recorded stream instead: DIR/station_1, DIR/station_2, ... of 8-bit grey frames\n"
    "  --timeout S         seconds per station on the webcam before it gives up (default 20)\n"
    "  --no-rotation       keep the configured rotation; fit the position only\n"
    "  --quiet             no prompts or progress lines\n";

bool endsWith(const std::string& s, const char* suffix) {
  const size_t n = std::strlen(suffix);
  return s.size() >= n && s.compare(s.size() - n, n, suffix) == 0;
}

fw::Status readGrey(const std::string& path, fw::io::Image8* out, fw::ErrorText* err) {
  if (endsWith(path, ".png")) {
    fw::io::Image16 img;
    FW_TRY(fw::io::readPng(path.c_str(), &img, err));
    if (img.maxval > 255) return fw::fail(err, fw::Status::Unsupported, "%s: a 16-bit PNG", path.c_str());
    out->width = img.width;
    out->height = img.height;
    out->pixels.assign(img.pixels.begin(), img.pixels.end());
    return fw::Status::Ok;
  }
  return fw::io::readPgm(path.c_str(), out, err);
}

// The command's options: the output, the source (a live webcam or recorded frames), the stations.
struct WebcamCalOptions {
  const char* out_path = nullptr;
  const char* device = nullptr;
  const char* frames_dir = nullptr;
  const char* stations_arg = nullptr;
  bool yes = false;
  uint32_t per_station = 30;
  float timeout_s = 20.0f;
  fw::calib::WebcamPoseParams wp;
  CommonOptions opt;
};

// Returns -1 to go on, else the exit status (help, or a usage error already reported).
int parseWebcamCalOptions(Args& a, WebcamCalOptions& w) {
  w.opt.accepts = CommonOptions::kConfig | CommonOptions::kQuiet;
  const int prc = parseOptions(a, w.opt, nullptr, kUsage, [&](const char* o) {
    bool ok = true;
    if (!std::strcmp(o, "--webcam")) return 1;
    if (!std::strcmp(o, "--out")) ok = a.str(o, w.out_path);
    else if (!std::strcmp(o, "--yes")) w.yes = true;
    else if (!std::strcmp(o, "--stations")) ok = a.str(o, w.stations_arg);
    else if (!std::strcmp(o, "--readings")) ok = a.u32(o, w.per_station, 1, 10'000);
    else if (!std::strcmp(o, "--device")) ok = a.str(o, w.device);
    else if (!std::strcmp(o, "--frames")) ok = a.str(o, w.frames_dir);
    else if (!std::strcmp(o, "--timeout")) ok = a.f32(o, w.timeout_s, 1.0f, 600.0f);
    else if (!std::strcmp(o, "--no-rotation")) w.wp.fit_rotation = false;
    else return 0;
    return ok ? 1 : -1;
  });
  if (prc >= 0) return prc;
  if (w.device && w.frames_dir) return a.fail("--device and --frames: one source only"), 2;
  return -1;
}

// The stations' distances from the glass (--stations, default 0.5 and 1.2 m). Returns -1 to go on, else 2
// (the reason reported).
int parseStations(Args& a, const char* stations_arg, float (&dist)[fw::calib::kMaxWebcamStations], uint32_t& n_st) {
  n_st = 0;
  if (stations_arg == nullptr) {
    dist[0] = 0.5f, dist[1] = 1.2f, n_st = 2;
    return -1;
  }
  const char* p = stations_arg;
  while (*p) {
    char* end = nullptr;
    const float d = std::strtof(p, &end);
    if (end == p || !(d > 0.1f && d < 5.0f) || n_st >= fw::calib::kMaxWebcamStations)
      return a.fail("--stations: 2 to %u distances in (0.1, 5) m, comma-separated", fw::calib::kMaxWebcamStations), 2;
    dist[n_st++] = d;
    p = *end == ',' ? end + 1 : end;
    if (*end != ',' && *end != 0) return a.fail("--stations: '%s' is not a list of distances", stations_arg), 2;
  }
  if (n_st < 2) return a.fail("--stations: at least 2 distances"), 2;
  return -1;
}

// The face tracker as the kiosk runs it on the webcam, the configuration's webcam, and the webcam itself
// when it is the source.
struct WebcamRig {
  std::unique_ptr<rt::face::FaceTracker> tracker;
  rt::face::HeadCalibration cal;  // the configuration's webcam, as the kiosk's face service takes it
  drv::PosixClock clock;
  std::unique_ptr<drv::v4l2::SystemIo> io;
  std::unique_ptr<drv::v4l2::V4l2Camera> cam;
  std::unique_ptr<hal::VideoFrame> vf;
};

// Returns -1 to go on, else the exit status (the reason reported).
int startWebcamRig(Args& a, const WebcamCalOptions& w, const fw::config::LoadedConfig& conf, WebcamRig& rig) {
  rt::face::FaceTrackerParams tp;
  tp.acquire.min_size = 40;
  rig.tracker = std::make_unique<rt::face::FaceTracker>();
  if (rig.tracker->init(rt::face::kHaarFrontalFaceAlt, tp) != fw::Status::Ok)
    return a.fail("the face cascade was refused"), 1;
  const fw::config::WebcamSettings& ws = conf.board.webcam;
  rig.cal.intrinsics.width = ws.intrinsics.width;
  rig.cal.intrinsics.height = ws.intrinsics.height;
  rig.cal.intrinsics.fx = ws.intrinsics.fx;
  rig.cal.intrinsics.fy = ws.intrinsics.fy;
  rig.cal.intrinsics.cx = ws.intrinsics.cx;
  rig.cal.intrinsics.cy = ws.intrinsics.cy;
  rig.cal.cam_to_display = ws.cam_to_display;
  if (w.frames_dir != nullptr) return -1;
  drv::v4l2::V4l2Config vc;
  const char* dev = w.device ? w.device : (conf.webcam_device[0] ? conf.webcam_device : "/dev/video0");
  if (std::strlen(dev) >= sizeof vc.device) return a.fail("--device: path too long"), 2;
  std::snprintf(vc.device, sizeof vc.device, "%s", dev);
  rig.io = std::make_unique<drv::v4l2::SystemIo>();
  rig.cam = std::make_unique<drv::v4l2::V4l2Camera>(*rig.io, rig.clock, vc);
  rig.vf = std::make_unique<hal::VideoFrame>();
  if (rig.cam->open() != fw::Status::Ok || rig.cam->startStream() != fw::Status::Ok)
    return a.fail("the webcam %s did not start (--device, or --frames DIR for a recorded stream)", dev), 1;
  return -1;
}

// One frame's head reading (if the tracker finds a face) added to `r`.
void takeReading(WebcamRig& rig, const rt::face::GrayView& v, std::vector<hal::Vec3>& r) {
  rt::face::FaceObservation obs;
  if (rig.tracker->update(v, &obs) != fw::Status::Ok || !obs.found) return;
  const fw::Result<hal::Vec3> h = rt::face::headInCamera(obs.box, rig.cal);
  if (h.ok()) r.push_back(h.value());
}

// Station `s`'s recorded frames (FRAMES/station_S, name order) up to --readings. Returns -1 to go on, else 1
// (the reason reported).
int readStationFrames(Args& a, const WebcamCalOptions& w, WebcamRig& rig, uint32_t s, std::vector<hal::Vec3>& r) {
  char sub[700];
  std::snprintf(sub, sizeof sub, "%s/station_%u", w.frames_dir, s + 1);
  DIR* d = opendir(sub);
  if (!d) return a.fail("%s: %s (one folder of frames per station)", sub, std::strerror(errno)), 1;
  std::vector<std::string> files;
  while (dirent* e = readdir(d)) {
    const std::string n = e->d_name;
    if (endsWith(n, ".pgm") || endsWith(n, ".png")) files.push_back(std::string(sub) + "/" + n);
  }
  closedir(d);
  std::sort(files.begin(), files.end());
  fw::io::Image8 img;
  for (const std::string& f : files) {
    if (r.size() >= w.per_station) break;
    fw::ErrorText err;
    if (readGrey(f, &img, &err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
    if (img.width > rt::face::kMaxFrameWidth || img.height > rt::face::kMaxFrameHeight)
      return a.fail("%s: %ux%u is larger than the tracker's %ux%u", f.c_str(), img.width, img.height,
                    rt::face::kMaxFrameWidth, rt::face::kMaxFrameHeight),
             1;
    takeReading(rig, rt::face::GrayView{img.pixels.data(), img.width, img.height, img.width}, r);
  }
  return -1;
}

// The head readings at each station: the maintainer told where to stand (and, at a terminal with a live
// webcam, asked to press Enter there), then the frames read. Returns -1 to go on, else the exit status.
int collectReadings(Args& a, const WebcamCalOptions& w, WebcamRig& rig, const float* dist, uint32_t n_st,
                    std::vector<std::vector<hal::Vec3>>& readings) {
  const bool quiet = w.opt.quiet;
  for (uint32_t s = 0; s < n_st; ++s) {
    if (!quiet) {
      std::fprintf(stderr,
                   "calibrate: station %u/%u: stand on the display's axis %.2f m in front of the glass, the "
                   "point between the eyes level with its centre, and look at the display%s\n",
                   s + 1, n_st, double(dist[s]),
                   w.frames_dir || !isatty(STDIN_FILENO) ? "" : "; press Enter when there");
    }
    if (!w.frames_dir && isatty(STDIN_FILENO)) {
      char line[16];
      (void)std::fgets(line, sizeof line, stdin);
    }
    rig.tracker->reset();
    std::vector<hal::Vec3>& r = readings[s];
    if (w.frames_dir) {
      if (const int rc = readStationFrames(a, w, rig, s, r); rc >= 0) return rc;
    } else {
      const int64_t until = rig.clock.nowNs() + static_cast<int64_t>(double(w.timeout_s) * 1e9);
      while (r.size() < w.per_station && rig.clock.nowNs() < until) {
        if (rig.cam->waitFrame(*rig.vf, 200'000'000) != fw::Status::Ok) continue;
        takeReading(rig, rt::face::GrayView{rig.vf->luma.data(), rig.vf->width, rig.vf->height, rig.vf->width}, r);
      }
    }
    if (!quiet) std::fprintf(stderr, "calibrate: station %u: %zu head readings\n", s + 1, r.size());
  }
  if (rig.cam) {
    rig.cam->stopStream();
    rig.cam->close();
  }
  return -1;
}

// The fit's lines on stderr: its quality, the new pose and the configured one.
void printWebcamFit(const fw::calib::WebcamPoseFit& fit, const fw::config::PoseSpec& spec,
                    const fw::config::PoseSpec& was, const fw::calib::PoseDelta& change) {
  std::fprintf(stderr, "calibrate: %u readings at %u stations, RMS %.1f mm, worst %.1f mm, face scale %.3f%s\n",
               fit.readings, fit.stations, double(fit.rms_m) * 1e3, double(fit.worst_m) * 1e3, double(fit.scale),
               fit.full_rotation ? "" : " (roll about the stations' line kept from the configured pose)");
  printPoseChange("webcam.pose", "was        ", spec, was, change);
}

// The pose fitted from the stations' readings, written into a copy of the configuration at --out, and the
// result as one JSON line. Returns the exit status (1 refused or not written).
int solveAndWrite(const WebcamCalOptions& w, fw::config::LoadedConfig& conf, const hal::Pose& configured,
                  const hal::Vec3* points, const std::vector<std::vector<hal::Vec3>>& readings, uint32_t n_st) {
  fw::calib::WebcamStation st[fw::calib::kMaxWebcamStations];
  for (uint32_t s = 0; s < n_st; ++s) st[s] = {points[s], std::span<const hal::Vec3>(readings[s])};
  fw::calib::WebcamPoseFit fit;
  fw::calib::WebcamRefusal refusal = fw::calib::WebcamRefusal::None;
  char message[fw::calib::kMessageChars] = {};
  Json j(stdout);
  if (fw::calib::solveWebcamPose(std::span<const fw::calib::WebcamStation>(st, n_st), configured, w.wp, fit, refusal,
                                 message) != fw::Status::Ok) {
    std::fprintf(stderr, "backreach calibrate: refused: %s\n", message);
    j.beginObject().kv("ok", false).kv("refusal", fw::calib::webcamRefusalName(refusal)).kv("message", message);
    j.endObject();
    std::fputc('\n', stdout);
    return 1;
  }
  const fw::config::PoseSpec spec = fw::config::specFromPose(fit.cam_to_display);
  const fw::config::PoseSpec was = fw::config::specFromPose(configured);
  const fw::calib::PoseDelta change = fw::calib::poseDelta(fit.cam_to_display, configured);
  if (!w.opt.quiet) printWebcamFit(fit, spec, was, change);
  conf.board.webcam.cam_to_display = fit.cam_to_display;
  char werr[800] = {};
  const bool written = fw::config::writeConfigAtomically(
      conf, w.out_path, "Written by backreach calibrate --webcam (the webcam's pose from head readings at stations).",
      werr, sizeof werr);
  if (!written) std::fprintf(stderr, "backreach calibrate: %s\n", werr);
  else if (!w.opt.quiet) std::fprintf(stderr, "calibrate: wrote %s\n", w.out_path);
  j.beginObject().kv("ok", written).kv("stations", fit.stations).kv("readings", fit.readings);
  j.kv("rms_mm", double(fit.rms_m) * 1e3).kv("worst_mm", double(fit.worst_m) * 1e3).kv("scale", fit.scale);
  j.kv("full_rotation", fit.full_rotation);
  j.beginArray("position_m");
  for (float v : spec.position_m) j.value(double(v));
  j.endArray().beginArray("rotation_deg");
  for (float v : spec.rotation_deg) j.value(double(v));
  j.endArray();
  j.kv("change_mm", change.distance_mm).kv("change_deg", change.angle_deg).kv("out", written ? w.out_path : "");
  j.endObject();
  std::fputc('\n', stdout);
  return written ? 0 : 1;
}

}  // namespace

int cmdCalibrateWebcam(int argc, char** argv) {
  Args a("calibrate", argc, argv);
  WebcamCalOptions w;
  if (const int prc = parseWebcamCalOptions(a, w); prc >= 0) return prc;
  float dist[fw::calib::kMaxWebcamStations];
  uint32_t n_st = 0;
  if (const int src = parseStations(a, w.stations_arg, dist, n_st); src >= 0) return src;
  hal::Vec3 points[fw::calib::kMaxWebcamStations];
  fw::calib::webcamStationsOnAxis(std::span<const float>(dist, n_st), std::span<hal::Vec3>(points, n_st));

  auto conf = std::make_unique<fw::config::LoadedConfig>();
  char default_out[600];
  if (const int rc = loadCalibrationConfig(a, w.opt.config, *conf, w.out_path, default_out, sizeof default_out);
      rc >= 0)
    return rc;
  if (fw::config::sameFile(w.out_path, w.opt.config))
    return a.fail("--out %s is the configuration itself: it is never overwritten; name another file", w.out_path), 1;
  if (!confirmReplace(w.out_path, w.yes)) return 1;

  auto rig = std::make_unique<WebcamRig>();
  if (const int rc = startWebcamRig(a, w, *conf, *rig); rc >= 0) return rc;
  std::vector<std::vector<hal::Vec3>> readings(n_st);
  if (const int rc = collectReadings(a, w, *rig, dist, n_st, readings); rc >= 0) return rc;
  return solveAndWrite(w, *conf, rig->cal.cam_to_display, points, readings, n_st);
}

}  // namespace cli
