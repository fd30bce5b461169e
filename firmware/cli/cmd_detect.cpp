// backreach detect: the pipeline on one PCD cloud or one depth image, with every parameter an option.
#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/cli/report.hpp"
#include "firmware/io/depth_image.hpp"
#include "firmware/io/file_bytes.hpp"
#include "firmware/io/pcd.hpp"
#include "rt_pipeline/pipeline.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach detect INPUT [options]\n"
    "  INPUT is a PCD cloud (ascii, binary, binary_compressed) or a 16-bit depth image (PGM or PNG).\n"
    "  --intrinsics FILE.json   fx, fy, cx, cy (and optional depth_unit_mm) for a depth image\n"
    "  --fx F --fy F --cx C --cy C   the same on the command line\n"
    "  --depth-unit-mm U        depth image value to millimetres (default 1)\n"
    "  --amplitude FILE         amplitude image of the same size (16-bit PGM/PNG)\n"
    "  --repeat N               run N times, report median stage times (default 1)\n"
    "  --dump DIR               write each stage's cloud as binary PCD into DIR\n";

// The intrinsics files are flat JSON objects; this finds `"key": number` (no JSON library needed here).
bool jsonNumber(const std::string& text, const char* key, double& out) {
  const std::string k = std::string("\"") + key + "\"";
  const size_t p = text.find(k);
  if (p == std::string::npos) return false;
  size_t c = text.find(':', p + k.size());
  if (c == std::string::npos) return false;
  const char* s = text.c_str() + c + 1;
  char* end = nullptr;
  out = std::strtod(s, &end);
  return end != s && std::isfinite(out);
}

bool dumpCloud(const std::string& dir, const char* name, const std::vector<hal::Vec3>& pts) {
  fw::io::PointCloud c;
  c.points = pts;
  fw::ErrorText err;
  const std::string path = dir + "/" + name;
  if (fw::io::writePcd(path.c_str(), c, fw::io::PcdEncoding::Binary, &err) != fw::Status::Ok) {
    std::fprintf(stderr, "backreach detect: --dump: %s\n", err.text);
    return false;
  }
  return true;
}

bool dumpStages(const std::string& dir, const rt::Pipeline& pl, const rt::FrameResult& r) {
  if (mkdir(dir.c_str(), 0755) != 0 && errno != EEXIST) {
    std::fprintf(stderr, "backreach detect: --dump: cannot create %s: %s\n", dir.c_str(), std::strerror(errno));
    return false;
  }
  const auto cloud = pl.cloud();
  std::vector<hal::Vec3> all(cloud.begin(), cloud.end()), in, hand;
  for (uint32_t i = 0; i < cloud.size(); ++i) {
    if (pl.outliers().inlier(i)) in.push_back(cloud[i]);
    if (r.cluster_index >= 0 && pl.clusters().label(i) == uint32_t(r.cluster_index)) hand.push_back(cloud[i]);
  }
  return dumpCloud(dir, "1_cloud.pcd", all) && dumpCloud(dir, "2_inliers.pcd", in) &&
         dumpCloud(dir, "3_hand_cluster.pcd", hand);
}

// The command's options: the input, its intrinsics, the pipeline's parameters.
struct DetectOptions {
  rt::PipelineParams p;
  const char* input = nullptr;
  const char* intr_path = nullptr;
  const char* amp_path = nullptr;
  const char* dump = nullptr;
  float fx = 0, fy = 0, cx = NAN, cy = NAN, unit_mm = 1.0f;
  uint32_t repeat = 1;
  bool explicit_amp_min = false;
  bool explicit_downsample = false;
};

// Returns -1 to go on, else the exit status (help, or a usage error already reported).
int parseDetectOptions(Args& a, DetectOptions& d) {
  d.p.background = false;  // one image: there is no background to learn
  CommonOptions common;    // detect takes none of the common options
  const int prc = parseOptions(a, common, &d.p, kUsage, [&](const char* o) {
    // A pipeline option the input's kind would otherwise set: noted, then read by the pipeline's parser.
    d.explicit_amp_min |= std::strcmp(o, "--amplitude-min") == 0;
    d.explicit_downsample |= std::strcmp(o, "--downsample") == 0;
    bool ok = true;
    if (!std::strcmp(o, "--intrinsics")) ok = a.str(o, d.intr_path);
    else if (!std::strcmp(o, "--fx")) ok = a.f32(o, d.fx, 1e-3f, 1e6f);
    else if (!std::strcmp(o, "--fy")) ok = a.f32(o, d.fy, 1e-3f, 1e6f);
    else if (!std::strcmp(o, "--cx")) ok = a.f32(o, d.cx, -1e6f, 1e6f);
    else if (!std::strcmp(o, "--cy")) ok = a.f32(o, d.cy, -1e6f, 1e6f);
    else if (!std::strcmp(o, "--depth-unit-mm")) ok = a.f32(o, d.unit_mm, 1e-6f, 1e6f);
    else if (!std::strcmp(o, "--amplitude")) ok = a.str(o, d.amp_path);
    else if (!std::strcmp(o, "--repeat")) ok = a.u32(o, d.repeat, 1, 100000);
    else if (!std::strcmp(o, "--dump")) ok = a.str(o, d.dump);
    else if (o[0] == '-' && o[1] != '\0') return 0;  // a pipeline option, else unknown
    else if (d.input) ok = a.fail("one input only ('%s' and '%s')", d.input, o);
    else d.input = o;
    return ok ? 1 : -1;
  });
  if (prc >= 0) return prc;
  if (!d.input) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  fw::ErrorText why;
  if (rt::validate(d.p, &why) != fw::Status::Ok) return a.fail("%s", why.text), 2;
  return -1;
}

// The input as the pipeline takes it: a point cloud, or a depth image's planes (and its amplitude).
struct DetectInput {
  bool is_image = false;
  fw::io::PointCloud pcd;
  fw::io::DepthPlanes planes;
  std::vector<uint16_t> amp_pixels;
};

// A PCD file's finite points. Returns -1 to go on, else the exit status (the reason reported).
int loadCloud(Args& a, const DetectOptions& d, const std::vector<uint8_t>& bytes, DetectInput& in) {
  fw::ErrorText err;
  fw::io::PcdReadOptions ro;
  ro.skip_non_finite = true;
  if (fw::io::decodePcd(bytes.data(), bytes.size(), d.input, ro, &in.pcd, &err) != fw::Status::Ok)
    return a.fail("%s", err.text), 1;
  if (in.pcd.points.empty()) return a.fail("%s has no finite points", d.input), 1;
  if (in.pcd.points.size() > cfg::kMaxFramePixels)
    return a.fail("%s has %zu finite points; the pipeline holds at most %u (decimate the cloud first)", d.input,
                  in.pcd.points.size(), cfg::kMaxFramePixels),
           1;
  // A cloud goes to the neighbour search whole: the pixel stages (and their down-sampling) are for
  // depth images. Say so when another mode was asked for, rather than report a mode not run.
  if (d.explicit_downsample && d.p.downsample != rt::DownsampleMode::None)
    std::fprintf(stderr,
                 "backreach detect: warning: --downsample %s applies to depth images; the cloud %s runs "
                 "at full resolution (%zu points)\n",
                 rt::downsampleName(d.p.downsample), d.input, in.pcd.points.size());
  return -1;
}

// --intrinsics FILE: fx, fy, cx, cy and (optionally) depth_unit_mm from its JSON. Returns -1 to go on, else
// the exit status (the reason reported).
int readIntrinsics(Args& a, DetectOptions& d) {
  fw::ErrorText err;
  std::vector<uint8_t> jb;
  if (fw::io::readFileBytes(d.intr_path, &jb, &err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
  const std::string text(jb.begin(), jb.end());
  double v = 0;
  if (!jsonNumber(text, "fx", v)) return a.fail("%s: no number \"fx\"", d.intr_path), 1;
  d.fx = float(v);
  if (!jsonNumber(text, "fy", v)) return a.fail("%s: no number \"fy\"", d.intr_path), 1;
  d.fy = float(v);
  if (!jsonNumber(text, "cx", v)) return a.fail("%s: no number \"cx\"", d.intr_path), 1;
  d.cx = float(v);
  if (!jsonNumber(text, "cy", v)) return a.fail("%s: no number \"cy\"", d.intr_path), 1;
  d.cy = float(v);
  if (jsonNumber(text, "depth_unit_mm", v)) d.unit_mm = float(v);
  if (!(d.fx > 0 && d.fy > 0 && d.unit_mm > 0))
    return a.fail("%s: fx, fy and depth_unit_mm must be > 0", d.intr_path), 1;
  return -1;
}

// A depth image back-projected with its intrinsics, and its amplitude image. Returns -1 to go on, else the
// exit status (the reason reported).
int loadDepthImage(Args& a, DetectOptions& d, const std::vector<uint8_t>& bytes, DetectInput& in) {
  fw::ErrorText err;
  fw::io::Image16 img;
  if (fw::io::decodeDepthImage(bytes.data(), bytes.size(), d.input, &img, &err) != fw::Status::Ok)
    return a.fail("%s", err.text), 1;
  if (d.intr_path)
    if (const int rc = readIntrinsics(a, d); rc >= 0) return rc;
  if (!(d.fx > 0) || !(d.fy > 0) || std::isnan(d.cx) || std::isnan(d.cy))
    return a.fail("a depth image needs intrinsics: --intrinsics FILE or --fx --fy --cx --cy"), 2;
  if (uint64_t{img.width} * img.height > cfg::kMaxFramePixels)
    return a.fail("%s is %ux%u; the pixel stages hold at most %u pixels", d.input, img.width, img.height,
                  cfg::kMaxFramePixels),
           1;
  if (fw::io::backProjectDepth(img, {d.fx, d.fy, d.cx, d.cy}, d.unit_mm, &in.planes, &err) != fw::Status::Ok)
    return a.fail("%s", err.text), 1;
  if (d.amp_path) {
    fw::io::Image16 amp;
    if (fw::io::readDepthImage(d.amp_path, &amp, &err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
    if (amp.width != img.width || amp.height != img.height)
      return a.fail("%s is %ux%u but %s is %ux%u", d.amp_path, amp.width, amp.height, d.input, img.width, img.height),
             1;
    in.amp_pixels = amp.pixels;
  }
  return -1;
}

// The input file, sniffed: a depth image or a PCD cloud. Returns -1 to go on, else the exit status.
int loadInput(Args& a, DetectOptions& d, DetectInput& in) {
  std::vector<uint8_t> bytes;
  fw::ErrorText err;
  if (fw::io::readFileBytes(d.input, &bytes, &err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
  in.is_image = fw::io::sniffImageFormat(bytes.data(), bytes.size()) != fw::io::ImageFormat::Unknown;
  const int rc = in.is_image ? loadDepthImage(a, d, bytes, in) : loadCloud(a, d, bytes, in);
  if (rc >= 0) return rc;
  if (!d.amp_path && !d.explicit_amp_min) d.p.amplitude_min = 0;
  return -1;
}

// The result as one JSON line: the input, the parameters, the stage counts, the clusters, the hand.
void writeDetectJson(const DetectOptions& d, const DetectInput& in, const rt::Pipeline& pipeline,
                     const rt::FrameResult& r, const StageTimes& times) {
  const rt::PipelineParams& p = d.p;
  Json j(stdout);
  j.beginObject();
  j.kv("input", d.input);
  j.kv("kind", in.is_image ? "depth_image" : "pcd");
  if (in.is_image) {
    j.kv("width", in.planes.width);
    j.kv("height", in.planes.height);
  } else {
    j.kv("width", in.pcd.width);
    j.kv("height", in.pcd.height);
    j.kv("non_finite_skipped", in.pcd.non_finite);
  }
  j.beginObject("params");
  j.kv("k", p.k);
  j.kv("k0", p.k0);
  j.kv("alpha", p.alpha);
  j.kv("outliers", p.outliers);
  j.kv("amplitude_min", uint32_t{p.amplitude_min});
  // What ran: a cloud skips the pixel stages, so no down-sampling was applied to it.
  j.kv("downsample", in.is_image ? rt::downsampleName(p.downsample) : "none");
  j.kv("point_budget", p.point_budget);
  j.kv("cluster_tolerance_m", p.cluster_tolerance_m);
  j.kv("rule", rt::clusterRuleName(p.rule));
  j.kv("min_hand_points", p.min_hand_points);
  j.kv("min_hand_size_m", p.min_hand_size_m);
  j.endObject();
  writeCounts(j, r.counts);
  const auto& so = pipeline.outliers().stats();
  j.beginObject("outliers");
  j.kv("mean", so.mean);
  j.kv("stddev", so.stddev);
  j.kv("threshold", so.threshold);
  j.endObject();
  j.beginArray("clusters");
  for (const auto& c : pipeline.clusters().clusters()) {
    j.beginObject();
    j.kv("points", c.points);
    j.kv("centroid", c.centroid);
    j.kv("range_m", c.centroid_range_m);
    j.kv("size_m", c.sizeM());
    j.endObject();
  }
  j.endArray();
  writeRejected(j, r);
  j.kv("hand", r.detected);
  if (r.detected) {
    writeBox(j, "box", r.raw);
  } else {
    j.kv("reason", rt::noHandReasonName(r.reason));
  }
  j.kv("repeat", d.repeat);
  times.write(j, "time_us");
  j.endObject();
  j.line();
}

}  // namespace

int cmdDetect(int argc, char** argv) {
  Args a("detect", argc, argv);
  DetectOptions d;
  if (const int prc = parseDetectOptions(a, d); prc >= 0) return prc;
  auto in = std::make_unique<DetectInput>();
  if (const int lrc = loadInput(a, d, *in); lrc >= 0) return lrc;

  drv::PosixClock clock;
  auto pipeline = std::make_unique<rt::Pipeline>(d.p, clock);
  // Sized from the input: a depth image's mode (the whole frame for `none`), a cloud's points.
  const fw::Status rs = in->is_image ? pipeline->reserveFor(in->planes.width, in->planes.height)
                                     : pipeline->reserve(0, static_cast<uint32_t>(in->pcd.points.size()));
  if (rs != fw::Status::Ok) return a.fail("pipeline: cannot reserve for %s (%s)", d.input, fw::statusName(rs)), 1;
  hal::TofFrameView view;
  if (in->is_image) {
    view = in->planes.view();
    view.amplitude = in->amp_pixels.empty() ? nullptr : in->amp_pixels.data();
    view.intrinsics = {d.fx, d.fy, d.cx, d.cy};
  }
  rt::FrameResult r;
  StageTimes times;
  for (uint32_t i = 0; i < d.repeat; ++i) {
    pipeline->resetTracking();
    const fw::Status s = in->is_image ? pipeline->processFrame(view, r) : pipeline->processCloud(in->pcd.points, r);
    if (s != fw::Status::Ok) return a.fail("pipeline: %s", fw::statusName(s)), 1;
    times.add(r);
  }
  if (d.dump && !dumpStages(d.dump, *pipeline, r)) return 1;
  writeDetectJson(d, *in, *pipeline, r, times);
  return 0;
}

}  // namespace cli
