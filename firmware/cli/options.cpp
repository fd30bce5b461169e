#include "firmware/cli/options.hpp"

#include "firmware/config/capacities.hpp"
#include "rt_pipeline/worker_pool.hpp"

#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace cli {

bool Args::fail(const char* fmt, ...) {
  std::fprintf(stderr, "backreach %s: ", cmd_);
  va_list ap;
  va_start(ap, fmt);
  std::vfprintf(stderr, fmt, ap);
  va_end(ap);
  std::fputc('\n', stderr);
  return false;
}

bool Args::str(const char* opt, const char*& out) {
  if (done()) return fail("%s needs a value", opt);
  out = next();
  return true;
}

bool Args::u32(const char* opt, uint32_t& out, uint32_t lo, uint32_t hi) {
  const char* s = nullptr;
  if (!str(opt, s)) return false;
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(s, &end, 10);
  if (errno != 0 || end == s || *end != '\0' || s[0] == '-') return fail("%s: '%s' is not a whole number", opt, s);
  if (v < lo || v > hi) return fail("%s: %s is out of range %u..%u", opt, s, lo, hi);
  out = static_cast<uint32_t>(v);
  return true;
}

bool Args::f32(const char* opt, float& out, float lo, float hi) {
  const char* s = nullptr;
  if (!str(opt, s)) return false;
  char* end = nullptr;
  errno = 0;
  const float v = std::strtof(s, &end);
  if (errno != 0 || end == s || *end != '\0' || !std::isfinite(v)) return fail("%s: '%s' is not a number", opt, s);
  if (v < lo || v > hi) return fail("%s: %s is out of range %g..%g", opt, s, double(lo), double(hi));
  out = v;
  return true;
}

bool Args::floats(const char* opt, float* out, int n) {
  const char* s = nullptr;
  if (!str(opt, s)) return false;
  const char* p = s;
  for (int i = 0; i < n; ++i) {
    char* end = nullptr;
    out[i] = std::strtof(p, &end);
    if (end == p || !std::isfinite(out[i])) return fail("%s: '%s' needs %d comma-separated numbers", opt, s, n);
    p = end;
    if (i + 1 < n) {
      if (*p != ',') return fail("%s: '%s' needs %d comma-separated numbers", opt, s, n);
      ++p;
    }
  }
  if (*p != '\0') return fail("%s: '%s' needs %d comma-separated numbers", opt, s, n);
  return true;
}

const char* const kPipelineOptionsHelp =
    "pipeline options (defaults are the paper's where it gives one):\n"
    "  --amplitude-min A      discard pixels with amplitude < A (default 200; depth images: no amplitude, unless --amplitude)\n"
    "  --min-range M          range gate on z in metres (default 0.05)\n"
    "  --max-range M          (default 3.0)\n"
    "  --no-background        no z-test against a learned background\n"
    "  --background-frames N  frames learned, minimum depth per pixel (default 50)\n"
    "  --background-margin M  foreground iff z < background - M (default 0.03)\n"
    "  --downsample MODE      none | 2x2 | adaptive (default adaptive)\n"
    "  --point-budget N       adaptive: most points for the neighbour search (default 10000)\n"
    "  --workers N            threads of the neighbour search and outlier statistics (1..8, default 1;\n"
    "                         the results are the same for any count)\n"
    "  --k K                  neighbours per point (default 30)\n"
    "  --k0 K0                nearest neighbours ignored by the outlier test (default 10; 0 = PCL's SOR)\n"
    "  --alpha A              discard if D > mean + A * std (default 0.1)\n"
    "  --no-outliers          skip statistical outlier removal\n"
    "  --cluster-tolerance M  link distance for clustering (default 0.015)\n"
    "  --min-cluster N        smallest cluster reported (default 30)\n"
    "  --rule R               largest | nearest | volume (default largest)\n"
    "  --volume x0,y0,z0,x1,y1,z1  interaction volume for --rule volume (display coordinates, metres)\n"
    "  --min-hand-points N    fewer points: no hand (default 80; counted in the down-sampled cloud)\n"
    "  --min-hand-size M      a cluster smaller than M metres across (bounding-box diagonal) is not a hand\n"
    "                         (default 0.05; the same at any down-sampling stride; 0: any)\n"
    "  --no-tracking          no gating, sign continuity or smoothing between frames\n";

int parseCommonOption(Args& a, const char* o, CommonOptions& c) {
  auto is = [&](const char* name, uint32_t bit) { return (c.accepts & bit) && std::strcmp(o, name) == 0; };
  auto r = [](bool ok) { return ok ? 1 : -1; };
  if (is("--frames", CommonOptions::kFrames)) return r(a.u32(o, c.frames, c.frames_min, c.frames_max));
  if (is("--seed", CommonOptions::kSeed)) return r(a.u32(o, c.seed, 0, 0xFFFFFFFFu));
  if (is("--paced", CommonOptions::kPaced)) return c.paced = true, 1;
  if (is("--unpaced", CommonOptions::kUnpaced)) return c.paced = false, 1;
  if (is("--quiet", CommonOptions::kQuiet)) return c.quiet = true, 1;
  if (is("--board", CommonOptions::kBoard)) return r(a.str(o, c.board));
  if (is("--config", CommonOptions::kConfig)) return r(a.str(o, c.config));
  if (is("--json", CommonOptions::kJson)) return c.json = true, 1;
  return 0;
}

int parsePipelineOption(Args& a, const char* o, rt::PipelineParams& p) {
  auto is = [&](const char* name) { return std::strcmp(o, name) == 0; };
  auto r = [](bool ok) { return ok ? 1 : -1; };
  uint32_t u = 0;
  if (is("--amplitude-min")) {
    const bool ok = a.u32(o, u, 0, 65535);
    p.amplitude_min = static_cast<uint16_t>(u);
    return r(ok);
  }
  if (is("--min-range")) return r(a.f32(o, p.min_range_m, 0.0f, 100.0f));
  if (is("--max-range")) return r(a.f32(o, p.max_range_m, 0.0f, 100.0f));
  if (is("--no-background")) {
    p.background = false;
    return 1;
  }
  if (is("--background-frames")) return r(a.u32(o, p.background_frames, 1, 1000));
  if (is("--background-margin")) return r(a.f32(o, p.background_margin_m, 0.0f, 1.0f));
  if (is("--downsample")) {
    const char* s = nullptr;
    if (!a.str(o, s)) return -1;
    if (!std::strcmp(s, "none")) p.downsample = rt::DownsampleMode::None;
    else if (!std::strcmp(s, "2x2")) p.downsample = rt::DownsampleMode::TwoByTwo;
    else if (!std::strcmp(s, "adaptive")) p.downsample = rt::DownsampleMode::Adaptive;
    else return r(a.fail("--downsample: '%s' is not none, 2x2 or adaptive", s));
    return 1;
  }
  if (is("--point-budget")) return r(a.u32(o, p.point_budget, 100, cfg::kMaxPointBudget));
  if (is("--workers")) return r(a.u32(o, p.workers, 1, rt::WorkerPool::kMaxWorkers));
  if (is("--k")) return r(a.u32(o, p.k, 1, cfg::kMaxK));
  if (is("--k0")) return r(a.u32(o, p.k0, 0, cfg::kMaxK - 1));
  if (is("--alpha")) return r(a.f32(o, p.alpha, -10.0f, 10.0f));
  if (is("--no-outliers")) {
    p.outliers = false;
    return 1;
  }
  if (is("--cluster-tolerance")) return r(a.f32(o, p.cluster_tolerance_m, 1e-5f, 1.0f));
  if (is("--min-cluster")) return r(a.u32(o, p.min_cluster_points, 1, cfg::kMaxPointBudget));
  if (is("--rule")) {
    const char* s = nullptr;
    if (!a.str(o, s)) return -1;
    if (!std::strcmp(s, "largest")) p.rule = rt::ClusterRule::Largest;
    else if (!std::strcmp(s, "nearest")) p.rule = rt::ClusterRule::Nearest;
    else if (!std::strcmp(s, "volume")) p.rule = rt::ClusterRule::InVolume;
    else return r(a.fail("--rule: '%s' is not largest, nearest or volume", s));
    return 1;
  }
  if (is("--volume")) {
    float v[6];
    if (!a.floats(o, v, 6)) return -1;
    p.volume.min = {v[0], v[1], v[2]};
    p.volume.max = {v[3], v[4], v[5]};
    return 1;
  }
  if (is("--min-hand-points")) return r(a.u32(o, p.min_hand_points, 3, cfg::kMaxPointBudget));
  if (is("--min-hand-size")) return r(a.f32(o, p.min_hand_size_m, 0.0f, 1.0f));
  if (is("--no-tracking")) {
    p.tracking = false;
    return 1;
  }
  return 0;
}

}  // namespace cli
