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

}  // namespace

int cmdDetect(int argc, char** argv) {
  Args a("detect", argc, argv);
  rt::PipelineParams p;
  p.background = false;  // one image: there is no background to learn
  const char* input = nullptr;
  const char* intr_path = nullptr;
  const char* amp_path = nullptr;
  const char* dump = nullptr;
  float fx = 0, fy = 0, cx = NAN, cy = NAN, unit_mm = 1.0f;
  uint32_t repeat = 1;
  bool explicit_amp_min = false;
  bool explicit_downsample = false;
  CommonOptions common;  // detect takes none of the common options
  const int prc = parseOptions(a, common, &p, kUsage, [&](const char* o) {
    // A pipeline option the input's kind would otherwise set: noted, then read by the pipeline's parser.
    explicit_amp_min |= std::strcmp(o, "--amplitude-min") == 0;
    explicit_downsample |= std::strcmp(o, "--downsample") == 0;
    bool ok = true;
    if (!std::strcmp(o, "--intrinsics"))
      ok = a.str(o, intr_path);
    else if (!std::strcmp(o, "--fx"))
      ok = a.f32(o, fx, 1e-3f, 1e6f);
    else if (!std::strcmp(o, "--fy"))
      ok = a.f32(o, fy, 1e-3f, 1e6f);
    else if (!std::strcmp(o, "--cx"))
      ok = a.f32(o, cx, -1e6f, 1e6f);
    else if (!std::strcmp(o, "--cy"))
      ok = a.f32(o, cy, -1e6f, 1e6f);
    else if (!std::strcmp(o, "--depth-unit-mm"))
      ok = a.f32(o, unit_mm, 1e-6f, 1e6f);
    else if (!std::strcmp(o, "--amplitude"))
      ok = a.str(o, amp_path);
    else if (!std::strcmp(o, "--repeat"))
      ok = a.u32(o, repeat, 1, 100000);
    else if (!std::strcmp(o, "--dump"))
      ok = a.str(o, dump);
    else if (o[0] == '-' && o[1] != '\0')
      return 0;  // a pipeline option, else unknown
    else if (input)
      ok = a.fail("one input only ('%s' and '%s')", input, o);
    else
      input = o;
    return ok ? 1 : -1;
  });
  if (prc >= 0) return prc;
  if (!input) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  fw::ErrorText why;
  if (rt::validate(p, &why) != fw::Status::Ok) return a.fail("%s", why.text), 2;

  // ---- Load the input -----------------------------------------------------------------------------
  std::vector<uint8_t> bytes;
  fw::ErrorText err;
  if (fw::io::readFileBytes(input, &bytes, &err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
  const bool is_image = fw::io::sniffImageFormat(bytes.data(), bytes.size()) != fw::io::ImageFormat::Unknown;
  fw::io::PointCloud pcd;
  fw::io::DepthPlanes planes;
  std::vector<uint16_t> amp_pixels;
  if (!is_image) {
    fw::io::PcdReadOptions ro;
    ro.skip_non_finite = true;
    if (fw::io::decodePcd(bytes.data(), bytes.size(), input, ro, &pcd, &err) != fw::Status::Ok)
      return a.fail("%s", err.text), 1;
    if (pcd.points.empty()) return a.fail("%s has no finite points", input), 1;
    if (pcd.points.size() > cfg::kMaxFramePixels)
      return a.fail("%s has %zu finite points; the pipeline holds at most %u (decimate the cloud first)", input,
                    pcd.points.size(), cfg::kMaxFramePixels),
             1;
    // A cloud goes to the neighbour search whole: the pixel stages (and their down-sampling) are for
    // depth images. Say so when another mode was asked for, rather than report a mode not run.
    if (explicit_downsample && p.downsample != rt::DownsampleMode::None)
      std::fprintf(stderr, "backreach detect: warning: --downsample %s applies to depth images; the cloud %s runs "
                   "at full resolution (%zu points)\n", rt::downsampleName(p.downsample), input, pcd.points.size());
  } else {
    fw::io::Image16 img;
    if (fw::io::decodeDepthImage(bytes.data(), bytes.size(), input, &img, &err) != fw::Status::Ok)
      return a.fail("%s", err.text), 1;
    if (intr_path) {
      std::vector<uint8_t> jb;
      if (fw::io::readFileBytes(intr_path, &jb, &err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
      const std::string text(jb.begin(), jb.end());
      double v = 0;
      if (!jsonNumber(text, "fx", v)) return a.fail("%s: no number \"fx\"", intr_path), 1;
      fx = float(v);
      if (!jsonNumber(text, "fy", v)) return a.fail("%s: no number \"fy\"", intr_path), 1;
      fy = float(v);
      if (!jsonNumber(text, "cx", v)) return a.fail("%s: no number \"cx\"", intr_path), 1;
      cx = float(v);
      if (!jsonNumber(text, "cy", v)) return a.fail("%s: no number \"cy\"", intr_path), 1;
      cy = float(v);
      if (jsonNumber(text, "depth_unit_mm", v)) unit_mm = float(v);
      if (!(fx > 0 && fy > 0 && unit_mm > 0)) return a.fail("%s: fx, fy and depth_unit_mm must be > 0", intr_path), 1;
    }
    if (!(fx > 0) || !(fy > 0) || std::isnan(cx) || std::isnan(cy))
      return a.fail("a depth image needs intrinsics: --intrinsics FILE or --fx --fy --cx --cy"), 2;
    if (uint64_t{img.width} * img.height > cfg::kMaxFramePixels)
      return a.fail("%s is %ux%u; the pixel stages hold at most %u pixels", input, img.width, img.height,
                    cfg::kMaxFramePixels),
             1;
    if (fw::io::backProjectDepth(img, {fx, fy, cx, cy}, unit_mm, &planes, &err) != fw::Status::Ok)
      return a.fail("%s", err.text), 1;
    if (amp_path) {
      fw::io::Image16 amp;
      if (fw::io::readDepthImage(amp_path, &amp, &err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
      if (amp.width != img.width || amp.height != img.height)
        return a.fail("%s is %ux%u but %s is %ux%u", amp_path, amp.width, amp.height, input, img.width, img.height), 1;
      amp_pixels = amp.pixels;
    }
  }
  if (!amp_path && !explicit_amp_min) p.amplitude_min = 0;

  // ---- Run ----------------------------------------------------------------------------------------
  drv::PosixClock clock;
  auto pipeline = std::make_unique<rt::Pipeline>(p, clock);
  // Sized from the input: a depth image's mode (the whole frame for `none`), a cloud's points.
  const fw::Status rs = is_image ? pipeline->reserveFor(planes.width, planes.height)
                                 : pipeline->reserve(0, static_cast<uint32_t>(pcd.points.size()));
  if (rs != fw::Status::Ok) return a.fail("pipeline: cannot reserve for %s (%s)", input, fw::statusName(rs)), 1;
  hal::TofFrameView view;
  if (is_image) {
    view = planes.view();
    view.amplitude = amp_pixels.empty() ? nullptr : amp_pixels.data();
    view.intrinsics = {fx, fy, cx, cy};
  }
  rt::FrameResult r;
  StageTimes times;
  for (uint32_t i = 0; i < repeat; ++i) {
    pipeline->resetTracking();
    const fw::Status s = is_image ? pipeline->processFrame(view, r) : pipeline->processCloud(pcd.points, r);
    if (s != fw::Status::Ok) return a.fail("pipeline: %s", fw::statusName(s)), 1;
    times.add(r);
  }
  if (dump && !dumpStages(dump, *pipeline, r)) return 1;

  Json j(stdout);
  j.beginObject();
  j.kv("input", input);
  j.kv("kind", is_image ? "depth_image" : "pcd");
  if (is_image) {
    j.kv("width", planes.width);
    j.kv("height", planes.height);
  } else {
    j.kv("width", pcd.width);
    j.kv("height", pcd.height);
    j.kv("non_finite_skipped", pcd.non_finite);
  }
  j.beginObject("params");
  j.kv("k", p.k);
  j.kv("k0", p.k0);
  j.kv("alpha", p.alpha);
  j.kv("outliers", p.outliers);
  j.kv("amplitude_min", uint32_t{p.amplitude_min});
  // What ran: a cloud skips the pixel stages, so no down-sampling was applied to it.
  j.kv("downsample", is_image ? rt::downsampleName(p.downsample) : "none");
  j.kv("point_budget", p.point_budget);
  j.kv("cluster_tolerance_m", p.cluster_tolerance_m);
  j.kv("rule", rt::clusterRuleName(p.rule));
  j.kv("min_hand_points", p.min_hand_points);
  j.kv("min_hand_size_m", p.min_hand_size_m);
  j.endObject();
  writeCounts(j, r.counts);
  const auto& so = pipeline->outliers().stats();
  j.beginObject("outliers");
  j.kv("mean", so.mean);
  j.kv("stddev", so.stddev);
  j.kv("threshold", so.threshold);
  j.endObject();
  j.beginArray("clusters");
  for (const auto& c : pipeline->clusters().clusters()) {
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
  j.kv("repeat", repeat);
  times.write(j, "time_us");
  j.endObject();
  j.line();
  return 0;
}

}  // namespace cli
