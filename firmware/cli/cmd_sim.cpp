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

// The command's options: the pipeline's, the common ones, the accuracy criterion and the dice wall.
struct SimOptions {
  rt::PipelineParams p;
  CommonOptions opt;
  float centre_tol = 0.015f, axis_tol = 15.0f;
  bool physics = true;
  rt::phys::PhysicsConfig pc;
};

// Returns -1 to go on, else the exit status (help, or a usage error already reported).
int parseSimOptions(Args& a, SimOptions& o) {
  o.p.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  o.opt.accepts = CommonOptions::kFrames | CommonOptions::kSeed | CommonOptions::kPaced | CommonOptions::kQuiet;
  o.opt.frames = drv::sim::SimTofCamera::kLoopFrames;
  return parseOptions(a, o.opt, &o.p, kUsage, [&](const char* opt) {
    bool ok = true;
    if (!std::strcmp(opt, "--centre-tol")) ok = a.f32(opt, o.centre_tol, 0.0f, 10.0f);
    else if (!std::strcmp(opt, "--axis-tol")) ok = a.f32(opt, o.axis_tol, 0.0f, 90.0f);
    else if (!std::strcmp(opt, "--no-physics")) o.physics = false;
    else if (!std::strcmp(opt, "--slab-z")) ok = a.f32(opt, o.pc.slabs[0].z, 0.0f, 3.0f);
    else if (!std::strcmp(opt, "--rebuild-idle")) ok = a.f32(opt, o.pc.rebuild_idle_s, 0.0f, 3600.0f);
    else if (!std::strcmp(opt, "--dice")) {
      float cr[2];
      ok = a.floats(opt, cr, 2);
      if (ok && (cr[0] < 1 || cr[0] > 64 || cr[1] < 1 || cr[1] > 64 || cr[0] != std::floor(cr[0]) ||
                 cr[1] != std::floor(cr[1])))
        ok = a.fail("--dice: columns and rows are whole numbers 1..64");
      if (ok) o.pc.slabs[0].columns = uint16_t(cr[0]), o.pc.slabs[0].rows = uint16_t(cr[1]);
    } else return 0;
    return ok ? 1 : -1;
  });
}

// What the run counts over its frames: the accuracy against the ground truth, the stage and physics times.
struct SimTally {
  StageTimes times;
  rt::ResultHash result_hash;  // every frame the pipeline processed, as run, record and replay print it
  std::vector<double> err_raw, err_tracked, axis_raw, phys_us, phys_hand_us;
  uint32_t max_moved = 0, max_fallen = 0, phys_errors = 0, camera_misses = 0;
  uint32_t present = 0, detected_present = 0, within = 0, within_tracked = 0, absent = 0, false_raw = 0,
           false_tracked = 0;
};

// One frame against its ground truth: the errors (NaN where not measured), counted into the tally.
struct FrameErrors {
  double centre = NAN, tracked_centre = NAN, axis = NAN;
};

FrameErrors scoreFrame(const SimOptions& o, const drv::sim::HandTruth& truth, const rt::FrameResult& r, SimTally& t) {
  FrameErrors e;
  if (!truth.present) {
    ++t.absent;
    t.false_raw += r.detected;
    t.false_tracked += r.hand;
    return e;
  }
  ++t.present;
  if (r.detected) {
    ++t.detected_present;
    e.centre = hal::norm(r.raw.centre - truth.visible_centroid);
    e.axis = axisErrorDeg(r.raw.axes[0], truth.forearm_axis);
    t.err_raw.push_back(e.centre);
    t.axis_raw.push_back(e.axis);
    t.within += (e.centre <= o.centre_tol && e.axis <= o.axis_tol);
  }
  if (r.hand) {
    e.tracked_centre = hal::norm(r.box.centre - truth.visible_centroid);
    t.err_tracked.push_back(e.tracked_centre);
    t.within_tracked +=
        (e.tracked_centre <= o.centre_tol && axisErrorDeg(r.box.axes[0], truth.forearm_axis) <= o.axis_tol);
  }
  return e;
}

// The physics step on frame `i`'s result, timed and counted. Returns its time; `hand_in_wall`: a circle
// of the hand is in the wall.
int64_t stepPhysics(rt::phys::PhysicsStage& phys, const rt::FrameResult& r, uint32_t i, drv::PosixClock& wall,
                    SimTally& t, bool& hand_in_wall) {
  const int64_t t0 = wall.nowNs();
  const fw::Status ps = phys.step(r);
  const int64_t ns = wall.nowNs() - t0;
  if (ps != fw::Status::Ok) {
    ++t.phys_errors;
    std::fprintf(stderr, "backreach sim: frame %u: physics: %s\n", i, fw::statusName(ps));
  }
  hand_in_wall = false;
  for (uint32_t k = 0; k < rt::phys::kCirclesPerSlab; ++k) hand_in_wall |= phys.circle(0, k).active;
  t.phys_us.push_back(double(ns) * 1e-3);
  if (hand_in_wall) t.phys_hand_us.push_back(double(ns) * 1e-3);
  t.max_moved = std::max(t.max_moved, phys.movedCount());
  t.max_fallen = std::max(t.max_fallen, phys.fallenCount());
  return ns;
}

// The frame's JSON line: the result, the truth, the errors, the times and (with physics) the dice.
void writeFrameLine(Json& j, const rt::FrameResult& r, const drv::sim::HandTruth& truth, const FrameErrors& e,
                    const rt::phys::PhysicsStage* phys, int64_t phys_ns, bool hand_in_wall) {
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
  j.kv("centre_m", e.centre);
  j.kv("tracked_centre_m", e.tracked_centre);
  j.kv("axis_deg", e.axis);
  j.endObject();
  beginFrameTimes(j, r);
  if (phys) j.kv("physics", double(phys_ns) * 1e-3);
  j.endObject();
  if (phys) {
    j.beginObject("dice");
    j.kv("moved", phys->movedCount());
    j.kv("fallen", phys->fallenCount());
    j.kv("hand_in_wall", hand_in_wall);
    j.kv("contacts", phys->contactCount());
    j.endObject();
  }
  j.endObject();
  j.line();
}

// The frames: each through the pipeline, scored, stepped through the physics and (unless --quiet) written.
// Returns 0, or 1 when the pipeline rejected a frame.
int runFrames(const SimOptions& o, SimRig& rig, FramePacer& pacer, rt::phys::PhysicsStage* phys, Json& j, SimTally& t) {
  const uint32_t frames = o.opt.frames;
  for (uint32_t i = 0; i < frames; ++i) {
    const fw::Status s = pacer.next(i, *rig.cam, *rig.frame);
    if (s != fw::Status::Ok) {
      std::fprintf(stderr, "backreach sim: frame %u: camera: %s\n", i, fw::statusName(s));
      ++t.camera_misses;
      continue;
    }
    const drv::sim::HandTruth truth = rig.cam->lastTruth();
    rt::FrameResult r;
    if (rig.pipeline->processFrame(rig.frame->view(), r) != fw::Status::Ok) {
      std::fprintf(stderr, "backreach sim: frame %u: pipeline rejected the frame\n", i);
      return 1;
    }
    t.result_hash.add(r);
    if (r.reason != rt::NoHandReason::LearningBackground) t.times.add(r);
    int64_t phys_ns = 0;
    bool hand_in_wall = false;
    if (phys) phys_ns = stepPhysics(*phys, r, i, pacer.wall(), t, hand_in_wall);
    const FrameErrors e = scoreFrame(o, truth, r, t);
    if (!o.opt.quiet) writeFrameLine(j, r, truth, e, phys, phys_ns, hand_in_wall);
    if ((i + 1) % 100 == 0 || i + 1 == frames)
      std::fprintf(stderr, "\rbackreach sim: frame %u/%u  (%u with a hand, %u detected)   ", i + 1, frames, t.present,
                   t.detected_present);
  }
  std::fputc('\n', stderr);
  return 0;
}

// The exit summary: one JSON line on stdout (its "time_us" beside the tables) and the text on stderr.
void reportSim(const SimOptions& o, const SimTally& t, const rt::phys::PhysicsStage* phys, double wall_s, Json& j) {
  const uint32_t frames = o.opt.frames;
  const double frac = t.present ? double(t.within) / t.present : NAN;
  const double frac_tr = t.present ? double(t.within_tracked) / t.present : NAN;
  char result_hex[24], state_hex[24];
  std::snprintf(result_hex, sizeof result_hex, "%016llx", static_cast<unsigned long long>(t.result_hash.value()));
  Summary sum;
  {
    SummaryPart& head = sum.add();
    std::snprintf(head.lead, sizeof head.lead, "summary: ");
    head.rows.u(R | T, "frames", "%llu frames", frames, "")
        .u(R, "seed", nullptr, o.opt.seed)
        .scaled(T, nullptr, "(%.1f s of sensor time", frames, 0.045, " ")
        .f(R | T, "wall_s", "%.1f s wall)", wall_s)
        .u(R | T, "frames_with_hand", "%llu with a hand", t.present)
        .u(R | T, "frames_without_hand", "%llu without", t.absent)
        .s(R, "result_hash", nullptr, result_hex);
  }
  sum.add()
      .rows.u(R | T, "detected_with_hand", "detected on %llu", t.detected_present, "")
      .u(T, nullptr, "of %llu hand frames", t.present, " ")
      .f(T, nullptr, "within %.1f cm", o.centre_tol, Counters::kCenti, "; ")
      .f(T, nullptr, "and %.0f deg:", o.axis_tol, " ")
      .u(R, "within_tolerance", nullptr, t.within)
      .f(R | T, "within_tolerance_fraction", "%.1f%%", frac, Counters::kPercent, " ")
      .f(R | T, "tracked_within_tolerance_fraction", "(tracked: %.1f%%)", frac_tr, Counters::kPercent, " ");
  sum.add()
      .rows
      .f(R | T, "centre_error_median_m", "centre error median %.1f mm", percentile(t.err_raw, 0.5), Counters::kMilli,
         "")
      .f(R | T, "centre_error_p95_m", "p95 %.1f mm", percentile(t.err_raw, 0.95), Counters::kMilli)
      .f(R, "tracked_centre_error_median_m", nullptr, percentile(t.err_tracked, 0.5))
      .f(R | T, "axis_error_median_deg", "long-axis error median %.1f deg", percentile(t.axis_raw, 0.5), "; ")
      .f(R | T, "axis_error_p95_deg", "p95 %.1f deg", percentile(t.axis_raw, 0.95));
  sum.add()
      .rows.u(R | T, "false_detections", "false detections on hand-free frames: %llu", t.false_raw, "")
      .u(R | T, "false_tracked", "(tracked: %llu)", t.false_tracked, " ");
  {
    SummaryPart& st = sum.add();
    st.json = false;  // the JSON has every stage's median, p99 and max ("time_us")
    std::snprintf(st.lead, sizeof st.lead, "  stage medians (us): ");
    st.rows.f(T, nullptr, "pixels %.0f", t.times.medianUs(0), "")
        .f(T, nullptr, "knn %.0f", t.times.medianUs(1))
        .f(T, nullptr, "outliers %.0f", t.times.medianUs(2))
        .f(T, nullptr, "cluster %.0f", t.times.medianUs(3))
        .f(T, nullptr, "hand_box %.0f", t.times.medianUs(4))
        .f(T, nullptr, "total %.0f", t.times.medianUs(rt::kStageCount), "; ");
  }
  if (phys) {
    const rt::phys::PhysicsCounters& k = phys->counters();
    std::snprintf(state_hex, sizeof state_hex, "%016llx", static_cast<unsigned long long>(phys->stateHash()));
    SummaryPart& d = sum.add(SummaryPart::kObject, "dice");
    std::snprintf(d.lead, sizeof d.lead, "  dice: ");
    d.rows.u(R | T, "moved", "%llu", phys->movedCount(), "")
        .u(R | T, "count", "of %llu moved", phys->dieCount(), " ")
        .u(R | T, "fallen", "%llu fallen at the end", phys->fallenCount())
        .u(R | T, "max_moved", "(most %llu moved", t.max_moved, " ")
        .u(R | T, "max_fallen", "%llu fallen)", t.max_fallen)
        .u(R | T, "rebuilds_idle", "%llu idle rebuilds;", k.rebuilds_idle, "; ")
        .u(R, "engagements", nullptr, k.engagements)
        .u(R, "rebuilds_command", nullptr, k.rebuilds_command)
        .u(R, "arena_exhausted", nullptr, k.arena_exhausted)
        .u(R, "heap_fallbacks", nullptr, k.heap_fallbacks)
        .u(R, "bad_input", nullptr, k.bad_input)
        .u(R, "step_errors", nullptr, t.phys_errors)
        .u(R, "max_contacts", nullptr, k.max_contacts)
        .u(R, "arena_high_water_bytes", nullptr, k.arena_high_water)
        .u(R, "arena_limit_bytes", nullptr, k.arena_limit)
        .s(R, "state_hash", nullptr, state_hex);
    sum.add(SummaryPart::kObject, "dice")
        .rows.f(R | T, "step_median_us", "physics step median %.0f us", percentile(t.phys_us, 0.5), "")
        .f(R | T, "step_hand_in_wall_median_us", "(hand in the wall %.0f us)", percentile(t.phys_hand_us, 0.5), " ")
        .f(R | T, "step_p99_us", "p99 %.0f us", percentile(t.phys_us, 0.99));
  }
  j.beginObject();
  j.beginObject("summary");
  sum.writeJson(j);
  t.times.write(j, "time_us");
  j.endObject();
  j.endObject();
  j.line();
  sum.writeText(stderr);
}

}  // namespace

int cmdSim(int argc, char** argv) {
  Args a("sim", argc, argv);
  auto o = std::make_unique<SimOptions>();
  if (const int prc = parseSimOptions(a, *o); prc >= 0) return prc;
  FramePacer pacer(o->opt.paced);
  // Start-up: every large buffer is reserved here, before the first frame.
  SimRig rig;
  if (const int rc = rig.start(a, o->opt.seed, pacer, o->p)) return rc;
  if (rig.cam->startStream() != fw::Status::Ok) return a.fail("simulated camera failed to start"), 1;
  auto phys = std::make_unique<rt::phys::PhysicsStage>();
  if (o->physics) {
    fw::ErrorText why;
    const fw::Status ps = phys->init(o->pc, &why);
    if (ps == fw::Status::InvalidArg) return a.fail("physics: %s", why.text), 2;
    if (ps != fw::Status::Ok)
      return a.fail("physics: %s (%s)", !why.empty() ? why.text : "init failed", fw::statusName(ps)), 1;
  }
  auto t = std::make_unique<SimTally>();
  t->phys_us.reserve(o->opt.frames);
  t->phys_hand_us.reserve(o->opt.frames);
  Json j(stdout);
  const int64_t t_start = pacer.wall().nowNs();
  if (const int rc = runFrames(*o, rig, pacer, o->physics ? phys.get() : nullptr, j, *t)) return rc;
  reportSim(*o, *t, o->physics ? phys.get() : nullptr, double(pacer.wall().nowNs() - t_start) * 1e-9, j);
  // Frames the camera did not deliver or the physics could not step: the run is not the one asked for.
  if (t->camera_misses || t->phys_errors) {
    std::fprintf(stderr, "backreach sim: %u of %u frames without a camera frame, %u physics errors\n", t->camera_misses,
                 o->opt.frames, t->phys_errors);
    return 1;
  }
  return 0;
}

}  // namespace cli
