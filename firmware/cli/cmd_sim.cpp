// backreach sim: the detection pipeline on the simulated ToF camera, frame by frame, against the
// simulation's ground truth, and the physics stage (the wall of dice the hand topples) on its result. One
// JSON line per frame on stdout, a summary line at the end, and progress plus a human-readable summary on
// stderr.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/cli/pacing.hpp"
#include "firmware/cli/report.hpp"
#include "rt_pipeline/physics/physics_stage.hpp"
#include "rt_pipeline/pipeline.hpp"
#include "rt_pipeline/result_hash.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach sim [options]\n"
    "  --frames N     frames to run (default 620: one loop of the hand script, 27.9 s of sensor time)\n"
    "  --seed S       noise seed (default 1)\n"
    "  --paced        run in real time, one frame every 45 ms (default: as fast as possible)\n"
    "  --quiet        no per-frame lines, only the summary\n"
    "  --centre-tol M accuracy criterion for the summary: centre error (default 0.015 m)\n"
    "  --axis-tol D   and long-axis error in degrees (default 15)\n"
    "  --no-physics   skip the physics stage (no dice)\n"
    "  --slab-z M     depth of the dice wall behind the display (default 0.36 m)\n"
    "  --dice C,R     the wall's columns and rows (default 12,7)\n"
    "  --rebuild-idle S  rebuild the wall after S seconds without a hand (default 5; 0: never)\n";

// The views of the summary's tables: its JSON object and its text lines.
constexpr uint8_t R = Counters::kRunJson, T = Counters::kText;

constexpr double kRadToDeg = 57.29577951308232;

double axisErrorDeg(hal::Vec3 a, hal::Vec3 b) {
  const double d = std::fabs(double(hal::dot(hal::normalized(a), hal::normalized(b))));
  return std::acos(std::min(1.0, d)) * kRadToDeg;
}

}  // namespace

int cmdSim(int argc, char** argv) {
  Args a("sim", argc, argv);
  rt::PipelineParams p;
  p.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  CommonOptions opt;
  opt.accepts = CommonOptions::kFrames | CommonOptions::kSeed | CommonOptions::kPaced | CommonOptions::kQuiet;
  opt.frames = drv::sim::SimTofCamera::kLoopFrames;
  float centre_tol = 0.015f, axis_tol = 15.0f;
  bool physics = true;
  rt::phys::PhysicsConfig pc;
  const int prc = parseOptions(a, opt, &p, kUsage, [&](const char* o) {
    bool ok = true;
    if (!std::strcmp(o, "--centre-tol")) ok = a.f32(o, centre_tol, 0.0f, 10.0f);
    else if (!std::strcmp(o, "--axis-tol")) ok = a.f32(o, axis_tol, 0.0f, 90.0f);
    else if (!std::strcmp(o, "--no-physics")) physics = false;
    else if (!std::strcmp(o, "--slab-z")) ok = a.f32(o, pc.slabs[0].z, 0.0f, 3.0f);
    else if (!std::strcmp(o, "--rebuild-idle")) ok = a.f32(o, pc.rebuild_idle_s, 0.0f, 3600.0f);
    else if (!std::strcmp(o, "--dice")) {
      float cr[2];
      ok = a.floats(o, cr, 2);
      if (ok && (cr[0] < 1 || cr[0] > 64 || cr[1] < 1 || cr[1] > 64 || cr[0] != std::floor(cr[0]) ||
                 cr[1] != std::floor(cr[1])))
        ok = a.fail("--dice: columns and rows are whole numbers 1..64");
      if (ok) pc.slabs[0].columns = uint16_t(cr[0]), pc.slabs[0].rows = uint16_t(cr[1]);
    } else return 0;
    return ok ? 1 : -1;
  });
  if (prc >= 0) return prc;
  const uint32_t frames = opt.frames, seed = opt.seed;
  const bool quiet = opt.quiet;

  FramePacer pacer(opt.paced);
  drv::PosixClock& wall = pacer.wall();
  // Start-up: every large buffer is reserved here, before the first frame.
  SimRig rig;
  if (const int rc = rig.start(a, opt.seed, pacer, p)) return rc;
  drv::sim::SimTofCamera* cam = rig.cam.get();
  hal::TofFrame* frame = rig.frame.get();
  rt::Pipeline* pipeline = rig.pipeline.get();
  if (cam->startStream() != fw::Status::Ok) return a.fail("simulated camera failed to start"), 1;
  auto phys = std::make_unique<rt::phys::PhysicsStage>();
  fw::ErrorText why;
  if (physics) {
    const fw::Status ps = phys->init(pc, &why);
    if (ps == fw::Status::InvalidArg) return a.fail("physics: %s", why.text), 2;
    if (ps != fw::Status::Ok)
      return a.fail("physics: %s (%s)", !why.empty() ? why.text : "init failed", fw::statusName(ps)), 1;
  }

  Json j(stdout);
  StageTimes times;
  rt::ResultHash result_hash;  // every frame the pipeline processed, as run, record and replay print it
  std::vector<double> err_raw, err_tracked, axis_raw, phys_us, phys_hand_us;
  phys_us.reserve(frames);
  phys_hand_us.reserve(frames);
  uint32_t max_moved = 0, max_fallen = 0, phys_errors = 0, camera_misses = 0;
  uint32_t present = 0, detected_present = 0, within = 0, within_tracked = 0, absent = 0, false_raw = 0,
           false_tracked = 0;
  const int64_t t_start = wall.nowNs();
  for (uint32_t i = 0; i < frames; ++i) {
    const fw::Status s = pacer.next(i, *cam, *frame);
    if (s != fw::Status::Ok) {
      std::fprintf(stderr, "backreach sim: frame %u: camera: %s\n", i, fw::statusName(s));
      ++camera_misses;
      continue;
    }
    const drv::sim::HandTruth truth = cam->lastTruth();
    rt::FrameResult r;
    if (pipeline->processFrame(frame->view(), r) != fw::Status::Ok) {
      std::fprintf(stderr, "backreach sim: frame %u: pipeline rejected the frame\n", i);
      return 1;
    }
    result_hash.add(r);
    if (r.reason != rt::NoHandReason::LearningBackground) times.add(r);
    int64_t phys_ns = 0;
    bool circle_active = false;
    if (physics) {
      const int64_t t0 = wall.nowNs();
      const fw::Status ps = phys->step(r);
      phys_ns = wall.nowNs() - t0;
      if (ps != fw::Status::Ok) {
        ++phys_errors;
        std::fprintf(stderr, "backreach sim: frame %u: physics: %s\n", i, fw::statusName(ps));
      }
      for (uint32_t k = 0; k < rt::phys::kCirclesPerSlab; ++k) circle_active |= phys->circle(0, k).active;
      phys_us.push_back(double(phys_ns) * 1e-3);
      if (circle_active) phys_hand_us.push_back(double(phys_ns) * 1e-3);
      max_moved = std::max(max_moved, phys->movedCount());
      max_fallen = std::max(max_fallen, phys->fallenCount());
    }
    double e_raw = NAN, e_tr = NAN, ax = NAN;
    if (truth.present) {
      ++present;
      if (r.detected) {
        ++detected_present;
        e_raw = hal::norm(r.raw.centre - truth.visible_centroid);
        ax = axisErrorDeg(r.raw.axes[0], truth.forearm_axis);
        err_raw.push_back(e_raw);
        axis_raw.push_back(ax);
        within += (e_raw <= centre_tol && ax <= axis_tol);
      }
      if (r.hand) {
        e_tr = hal::norm(r.box.centre - truth.visible_centroid);
        err_tracked.push_back(e_tr);
        within_tracked += (e_tr <= centre_tol && axisErrorDeg(r.box.axes[0], truth.forearm_axis) <= axis_tol);
      }
    } else {
      ++absent;
      false_raw += r.detected;
      false_tracked += r.hand;
    }
    if (!quiet) {
      j.beginObject();
      writeFrameHead(j, "frame", r);
      j.beginObject("truth");
      j.kv("present", truth.present);
      if (truth.present) {
        j.kv("centroid", truth.visible_centroid);
        j.kv("forearm_axis", truth.forearm_axis);
      }
      j.endObject();
      j.beginObject("error");
      j.kv("centre_m", e_raw);
      j.kv("tracked_centre_m", e_tr);
      j.kv("axis_deg", ax);
      j.endObject();
      beginFrameTimes(j, r);
      if (physics) j.kv("physics", double(phys_ns) * 1e-3);
      j.endObject();
      if (physics) {
        j.beginObject("dice");
        j.kv("moved", phys->movedCount());
        j.kv("fallen", phys->fallenCount());
        j.kv("hand_in_wall", circle_active);
        j.kv("contacts", phys->contactCount());
        j.endObject();
      }
      j.endObject();
      j.line();
    }
    if ((i + 1) % 100 == 0 || i + 1 == frames)
      std::fprintf(stderr, "\rbackreach sim: frame %u/%u  (%u with a hand, %u detected)   ", i + 1, frames, present,
                   detected_present);
  }
  std::fputc('\n', stderr);
  const double wall_s = double(wall.nowNs() - t_start) * 1e-9;
  const double frac = present ? double(within) / present : NAN;
  const double frac_tr = present ? double(within_tracked) / present : NAN;
  char result_hex[24], state_hex[24];
  std::snprintf(result_hex, sizeof result_hex, "%016llx", static_cast<unsigned long long>(result_hash.value()));
  Summary sum;
  {
    SummaryPart& head = sum.add();
    std::snprintf(head.lead, sizeof head.lead, "summary: ");
    head.rows.u(R | T, "frames", "%llu frames", frames, "")
        .u(R, "seed", nullptr, seed)
        .scaled(T, nullptr, "(%.1f s of sensor time", frames, 0.045, " ")
        .f(R | T, "wall_s", "%.1f s wall)", wall_s)
        .u(R | T, "frames_with_hand", "%llu with a hand", present)
        .u(R | T, "frames_without_hand", "%llu without", absent)
        .s(R, "result_hash", nullptr, result_hex);
  }
  sum.add()
      .rows.u(R | T, "detected_with_hand", "detected on %llu", detected_present, "")
      .u(T, nullptr, "of %llu hand frames", present, " ")
      .f(T, nullptr, "within %.1f cm", centre_tol, Counters::kCenti, "; ")
      .f(T, nullptr, "and %.0f deg:", axis_tol, " ")
      .u(R, "within_tolerance", nullptr, within)
      .f(R | T, "within_tolerance_fraction", "%.1f%%", frac, Counters::kPercent, " ")
      .f(R | T, "tracked_within_tolerance_fraction", "(tracked: %.1f%%)", frac_tr, Counters::kPercent, " ");
  sum.add()
      .rows
      .f(R | T, "centre_error_median_m", "centre error median %.1f mm", percentile(err_raw, 0.5), Counters::kMilli, "")
      .f(R | T, "centre_error_p95_m", "p95 %.1f mm", percentile(err_raw, 0.95), Counters::kMilli)
      .f(R, "tracked_centre_error_median_m", nullptr, percentile(err_tracked, 0.5))
      .f(R | T, "axis_error_median_deg", "long-axis error median %.1f deg", percentile(axis_raw, 0.5), "; ")
      .f(R | T, "axis_error_p95_deg", "p95 %.1f deg", percentile(axis_raw, 0.95));
  sum.add()
      .rows.u(R | T, "false_detections", "false detections on hand-free frames: %llu", false_raw, "")
      .u(R | T, "false_tracked", "(tracked: %llu)", false_tracked, " ");
  {
    SummaryPart& st = sum.add();
    st.json = false;  // the JSON has every stage's median, p99 and max ("time_us")
    std::snprintf(st.lead, sizeof st.lead, "  stage medians (us): ");
    st.rows.f(T, nullptr, "pixels %.0f", times.medianUs(0), "")
        .f(T, nullptr, "knn %.0f", times.medianUs(1))
        .f(T, nullptr, "outliers %.0f", times.medianUs(2))
        .f(T, nullptr, "cluster %.0f", times.medianUs(3))
        .f(T, nullptr, "hand_box %.0f", times.medianUs(4))
        .f(T, nullptr, "total %.0f", times.medianUs(rt::kStageCount), "; ");
  }
  if (physics) {
    const rt::phys::PhysicsCounters& k = phys->counters();
    std::snprintf(state_hex, sizeof state_hex, "%016llx", static_cast<unsigned long long>(phys->stateHash()));
    SummaryPart& d = sum.add(SummaryPart::kObject, "dice");
    std::snprintf(d.lead, sizeof d.lead, "  dice: ");
    d.rows.u(R | T, "moved", "%llu", phys->movedCount(), "")
        .u(R | T, "count", "of %llu moved", phys->dieCount(), " ")
        .u(R | T, "fallen", "%llu fallen at the end", phys->fallenCount())
        .u(R | T, "max_moved", "(most %llu moved", max_moved, " ")
        .u(R | T, "max_fallen", "%llu fallen)", max_fallen)
        .u(R | T, "rebuilds_idle", "%llu idle rebuilds;", k.rebuilds_idle, "; ")
        .u(R, "engagements", nullptr, k.engagements)
        .u(R, "rebuilds_command", nullptr, k.rebuilds_command)
        .u(R, "arena_exhausted", nullptr, k.arena_exhausted)
        .u(R, "heap_fallbacks", nullptr, k.heap_fallbacks)
        .u(R, "bad_input", nullptr, k.bad_input)
        .u(R, "step_errors", nullptr, phys_errors)
        .u(R, "max_contacts", nullptr, k.max_contacts)
        .u(R, "arena_high_water_bytes", nullptr, k.arena_high_water)
        .u(R, "arena_limit_bytes", nullptr, k.arena_limit)
        .s(R, "state_hash", nullptr, state_hex);
    sum.add(SummaryPart::kObject, "dice")
        .rows.f(R | T, "step_median_us", "physics step median %.0f us", percentile(phys_us, 0.5), "")
        .f(R | T, "step_hand_in_wall_median_us", "(hand in the wall %.0f us)", percentile(phys_hand_us, 0.5), " ")
        .f(R | T, "step_p99_us", "p99 %.0f us", percentile(phys_us, 0.99));
  }
  j.beginObject();
  j.beginObject("summary");
  sum.writeJson(j);
  times.write(j, "time_us");
  j.endObject();
  j.endObject();
  j.line();
  sum.writeText(stderr);
  // Frames the camera did not deliver or the physics could not step: the run is not the one asked for.
  if (camera_misses || phys_errors) {
    std::fprintf(stderr, "backreach sim: %u of %u frames without a camera frame, %u physics errors\n", camera_misses,
                 frames, phys_errors);
    return 1;
  }
  return 0;
}

}  // namespace cli
