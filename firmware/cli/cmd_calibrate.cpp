// backreach calibrate: the installer's registration of the ToF camera to the display by touching targets
// (firmware/calib). The display shows one target at a time (the anaglyph renderer draws it at its depth);
// the installer holds a fingertip at it until it is taken; the pose is fitted from all pairs and written to
// a NEW configuration file (atomically: a temporary file in the same folder, then rename), which replaces
// an existing file only after the installer confirms it (or with --yes).
//
// Boards: `sim` (the simulated ToF camera; a simulated installer touches each target, the camera's true
// pose being the simulated kiosk's, so the recovered pose can be checked against the truth and the contact
// error of the hand spheres measured before and after). Progress goes to stderr, the result as one JSON
// object to stdout.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_installer.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/boards/start_calibration.hpp"
#include "firmware/calib/calib_scene.hpp"
#include "firmware/calib/calibration.hpp"
#include "firmware/calib/runner.hpp"
#include "firmware/cli/calibration_output.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/config/config_file.hpp"
#include "firmware/io/png.hpp"
#include "render/egl_headless.hpp"
#include "render/renderer.hpp"
#include "rt_pipeline/pipeline.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach calibrate [options]\n"
    "Registers the ToF camera to the display: hold a fingertip still at each target shown until it is taken.\n"
    "  --config FILE       the configuration to start from (its camera.pose is the starting guess; default:\n"
    "                      the built-in defaults)\n"
    "  --out FILE          write the calibrated configuration here (default FILE.calibrated with --config,\n"
    "                      else backreach-calibrated.toml); an existing file is replaced only after a yes on\n"
    "                      stdin (asked before the first target) or with --yes\n"
    "  --yes               replace an existing --out file without asking\n"
    "  --board sim         the board whose ToF camera is calibrated (this build: sim)\n"
    "  --grid C,R          targets per depth (default 3,3)\n"
    "  --area W,H          the targets' area on the display, metres (default: the display's size)\n"
    "  --margin F          fraction of each side of the area left free (default 0.15)\n"
    "  --depth-guide N,F   a depth guide is mounted: targets at N and F metres behind the glass (default: none,\n"
    "                      targets on the glass)\n"
    "  --hold S            seconds a fingertip must be held still (default 1.0)\n"
    "  --still-mm R        ...within R mm (default 10)\n"
    "  --strays N          up to N frames in a row whose fingertip jumps out of that radius (another finger's\n"
    "                      end) are dropped without starting the hold over (default 0)\n"
    "  --finger-radius-mm R  the fingertip's radius: the finger's end is fitted as a sphere of it (default 9)\n"
    "  --outlier-alpha A   the calibration pipeline's outlier removal (pipeline.alpha; default 0.5: the kiosk's\n"
    "                      0.1 erodes the thin end of the finger by an amount that varies from frame to frame)\n"
    "  --timeout S         seconds per target before the procedure gives up (default 20)\n"
    "  --max-rms MM        largest RMS residual accepted (default 5)\n"
    "  --no-gate           take a held fingertip however far the configured pose puts it from the target\n"
    "  --png DIR           render the display (headless) into DIR at each target and when it is taken\n"
    "  --quiet             no progress lines\n"
    "  --webcam            the webcam's pose instead (backreach calibrate --webcam --help)\n"
    "simulated board:\n"
    "  --sim-seed S        sensor noise seed (default 1); --sim-no-noise: no sensor noise\n"
    "  --sim-miss K,DX,DY,DZ   the first touch of target K (1-based) is off by (DX, DY, DZ) metres\n"
    "  --sim-miss-always   ...and so is every retake of it\n"
    "  --sim-shake K       the hand never holds still at target K\n"
    "  --sim-away K        the hand leaves the view every 0.9 s at target K\n"
    "  --sim-verify N      frames of the built-in hand script after calibrating, to measure the contact error\n"
    "                      of the hand spheres before and after (default 120)\n";

constexpr int64_t kPeriod = cfg::kFramePeriodNs;

using drv::sim::SimInstaller;
using fw::calib::inversePose;

struct Display {
  std::unique_ptr<render::HeadlessSurface> surface;
  std::unique_ptr<render::Renderer> renderer;
  fw::io::ImageRgb8 img;
  char notice[64] = {};
  uint32_t written = 0;
};

// The command's options: the output, the layout of the targets, the procedure's and the fingertip's
// parameters, the display's snapshots, and the simulated installer's faults.
struct CalibrateOptions {
  const char* out_path = nullptr;
  const char* png_dir = nullptr;
  bool yes = false, gate = true, sim_noise = true, miss_always = false;
  uint32_t sim_seed = 1, shake_k = 0, away_k = 0, miss_k = 0, verify_frames = 120;
  float miss[3] = {0, 0, 0};
  float grid[2] = {3, 3}, area[2] = {0, 0}, guide[2] = {0, 0};
  fw::calib::LayoutParams lp;
  fw::calib::ProcedureParams pp;
  float still_mm = pp.still_radius_m * 1e3f;
  float finger_mm = 9.0f;
  float outlier_alpha = 0.5f;
  CommonOptions opt;
};

// One of calibrate's own options at `o` (see kUsage): 1 consumed, 0 not one of them, -1 a bad value
// (reported).
int parseCalibrateOption(Args& a, const char* o, CalibrateOptions& c) {
  fw::calib::LayoutParams& lp = c.lp;
  fw::calib::ProcedureParams& pp = c.pp;
  bool ok = true;
  if (!std::strcmp(o, "--out")) ok = a.str(o, c.out_path);
  else if (!std::strcmp(o, "--yes")) c.yes = true;
  else if (!std::strcmp(o, "--grid")) {
    ok = a.floats(o, c.grid, 2);
    if (ok && (c.grid[0] != std::floor(c.grid[0]) || c.grid[1] != std::floor(c.grid[1]) || c.grid[0] < 2 ||
               c.grid[1] < 2 || c.grid[0] > 8 || c.grid[1] > 8))
      ok = a.fail("--grid: columns and rows are whole numbers 2..8");
  } else if (!std::strcmp(o, "--area")) {
    ok = a.floats(o, c.area, 2);
    if (ok && (!(c.area[0] > 0 && c.area[0] <= 5) || !(c.area[1] > 0 && c.area[1] <= 5)))
      ok = a.fail("--area: each side must be in (0, 5] m");
  } else if (!std::strcmp(o, "--margin")) ok = a.f32(o, lp.margin, 0.0f, 0.45f);
  else if (!std::strcmp(o, "--depth-guide")) {
    ok = a.floats(o, c.guide, 2);
    if (ok && (!(c.guide[0] > 0 && c.guide[0] < 3) || !(c.guide[1] > c.guide[0] && c.guide[1] < 3)))
      ok = a.fail("--depth-guide: 0 < NEAR < FAR < 3 m");
    lp.depth_guide = ok;
  } else if (!std::strcmp(o, "--hold")) ok = a.f32(o, pp.hold_s, 0.1f, 10.0f);
  else if (!std::strcmp(o, "--still-mm")) ok = a.f32(o, c.still_mm, 1.0f, 100.0f);
  else if (!std::strcmp(o, "--strays")) ok = a.u32(o, pp.max_strays, 0, 8);
  else if (!std::strcmp(o, "--finger-radius-mm")) ok = a.f32(o, c.finger_mm, 4.0f, 30.0f);
  else if (!std::strcmp(o, "--outlier-alpha")) ok = a.f32(o, c.outlier_alpha, -10.0f, 10.0f);
  else if (!std::strcmp(o, "--timeout")) ok = a.f32(o, pp.target_timeout_s, 1.0f, 600.0f);
  else if (!std::strcmp(o, "--max-rms")) ok = a.f32(o, pp.max_rms_mm, 0.1f, 100.0f);
  else if (!std::strcmp(o, "--no-gate")) c.gate = false;
  else if (!std::strcmp(o, "--png")) ok = a.str(o, c.png_dir);
  else if (!std::strcmp(o, "--sim-seed")) ok = a.u32(o, c.sim_seed, 0, 0xFFFFFFFFu);
  else if (!std::strcmp(o, "--sim-no-noise")) c.sim_noise = false;
  else if (!std::strcmp(o, "--sim-miss")) {
    float v[4];
    ok = a.floats(o, v, 4);
    if (ok && (v[0] < 1 || v[0] > 64 || v[0] != std::floor(v[0]))) ok = a.fail("--sim-miss: K is a target number");
    c.miss_k = ok ? uint32_t(v[0]) : 0;
    c.miss[0] = v[1], c.miss[1] = v[2], c.miss[2] = v[3];
  } else if (!std::strcmp(o, "--sim-miss-always")) c.miss_always = true;
  else if (!std::strcmp(o, "--sim-shake")) ok = a.u32(o, c.shake_k, 1, 64);
  else if (!std::strcmp(o, "--sim-away")) ok = a.u32(o, c.away_k, 1, 64);
  else if (!std::strcmp(o, "--sim-verify")) ok = a.u32(o, c.verify_frames, 0, 10000);
  else return 0;
  return ok ? 1 : -1;
}

// Returns -1 to go on, else the exit status (help, or a usage error already reported).
int parseCalibrateOptions(Args& a, CalibrateOptions& c) {
  c.opt.accepts = CommonOptions::kConfig | CommonOptions::kBoard | CommonOptions::kQuiet;
  c.opt.board = "sim";
  const int prc = parseOptions(a, c.opt, nullptr, kUsage, [&](const char* o) { return parseCalibrateOption(a, o, c); });
  if (prc >= 0) return prc;
  if (std::strcmp(c.opt.board, "sim") != 0)
    return a.fail("--board %s: this build calibrates the simulated board's ToF camera only (--board sim)", c.opt.board),
           2;
  c.pp.still_radius_m = c.still_mm * 1e-3f;
  if (!c.gate) c.pp.prior_gate_m = 0;
  return -1;
}

// Everything the procedure works with: the starting configuration, the targets, the procedure, the
// simulated camera and installer, the pipeline, the display and the JSON result.
struct CalibrationRun {
  std::unique_ptr<fw::config::LoadedConfig> conf = std::make_unique<fw::config::LoadedConfig>();
  hal::Pose prior;  // the configured camera -> display pose
  hal::Vec3 targets[fw::calib::kMaxTargets];
  uint32_t n_targets = 0;
  std::unique_ptr<fw::calib::Procedure> proc;
  Json j{stdout};
  drv::ManualClock clock;
  std::unique_ptr<drv::sim::SimTofCamera> cam;
  std::unique_ptr<SimInstaller> installer;
  std::unique_ptr<hal::TofFrame> frame;
  std::unique_ptr<rt::Pipeline> pipeline;
  Display disp;
  std::unique_ptr<rt::SceneSnapshot> scene;
  std::unique_ptr<fw::calib::Runner> runner;
  bool hand = false;
  uint32_t fi = 0;  // frames run
};

// A refusal: said on stderr and as the JSON result. Returns the exit status, 1.
int refused(CalibrationRun& run, const char* why, const char* code) {
  std::fprintf(stderr, "backreach calibrate: refused: %s\n", why);
  run.j.beginObject()
      .kv("ok", false)
      .kv("refusal", code)
      .kv("message", why)
      .kv("targets", run.n_targets)
      .kv("taken", run.proc->takenCount())
      .endObject();
  std::fputc('\n', stdout);
  return 1;
}

// The targets laid out and checked (the layout, each in the camera's view as configured, with room for the
// hand around it). Returns -1 to go on, else the exit status.
int layOutTargets(Args& a, CalibrateOptions& c, CalibrationRun& run, hal::TofDeviceInfo& info) {
  fw::calib::LayoutParams& lp = c.lp;
  lp.columns = uint32_t(c.grid[0]);
  lp.rows = uint32_t(c.grid[1]);
  lp.width_m = c.area[0] > 0 ? c.area[0] : run.conf->board.display_width_m;
  lp.height_m = c.area[1] > 0 ? c.area[1] : run.conf->board.display_height_m;
  if (lp.depth_guide) lp.depth_near_m = c.guide[0], lp.depth_far_m = c.guide[1];
  run.n_targets = fw::calib::layoutTargets(lp, run.targets);
  if (run.n_targets == 0)
    return a.fail("the layout does not fit: at most %u targets in all", fw::calib::kMaxTargets), 2;
  run.proc =
      std::make_unique<fw::calib::Procedure>(c.pp, std::span<const hal::Vec3>(run.targets, run.n_targets), run.prior);
  if (run.proc->checkLayout() != fw::Status::Ok)
    return refused(run, run.proc->message(), fw::calib::refusalName(run.proc->refusal()));
  info.width = cfg::kTofWidth;
  info.height = cfg::kTofHeight;
  info.intrinsics = drv::sim::kioskIntrinsics();
  const uint32_t i = fw::calib::firstTargetOutOfView(std::span<const hal::Vec3>(run.targets, run.n_targets), run.prior,
                                                     info.intrinsics, info.width, info.height);
  if (i < run.n_targets) {
    char why[fw::calib::kMessageChars];
    std::snprintf(why, sizeof why, "target %u (%.3f, %.3f, %.3f m) is outside the ToF camera's view as configured; %s",
                  i + 1, double(run.targets[i].x), double(run.targets[i].y), double(run.targets[i].z),
                  lp.depth_guide ? "use a smaller --area or other depths"
                                 : "mount a depth guide behind the display (--depth-guide NEAR,FAR) or use a "
                                   "smaller --area");
    return refused(run, why, "not_in_view");
  }
  return -1;
}

// Start-up: the simulated camera with its installer, the frame, the pipeline, the display (with --png) and
// the procedure's runner. Returns -1 to go on, else the exit status.
int startCalibration(Args& a, const CalibrateOptions& c, CalibrationRun& run, hal::TofDeviceInfo& info) {
  drv::sim::SimConfig sc;
  sc.seed = c.sim_seed;
  sc.noise = c.sim_noise;
  run.cam = std::make_unique<drv::sim::SimTofCamera>(sc, run.clock);
  run.installer = std::make_unique<SimInstaller>();
  run.cam->setHandScript(run.installer.get());
  info = run.cam->info();
  run.frame = std::make_unique<hal::TofFrame>();
  if (run.frame->reserve(info.width, info.height) != fw::Status::Ok) return a.fail("no memory for a frame"), 1;
  rt::PipelineParams p = run.conf->board.pipeline;
  p.camera_to_display = run.prior;
  p.alpha = c.outlier_alpha;
  fw::ErrorText why;
  if (rt::validate(p, &why) != fw::Status::Ok) return a.fail("pipeline: %s", why.text), 2;
  run.pipeline = std::make_unique<rt::Pipeline>(p, run.clock);
  if (run.pipeline->reserveFor(info.width, info.height) != fw::Status::Ok)
    return a.fail("no memory for the pipeline"), 1;

  Display& disp = run.disp;
  run.scene = std::make_unique<rt::SceneSnapshot>();
  run.scene->table_y = -0.28f;
  if (c.png_dir != nullptr) {
    if (mkdir(c.png_dir, 0755) != 0 && errno != EEXIST)
      return a.fail("%s: cannot create: %s", c.png_dir, std::strerror(errno)), 1;
    fw::ErrorText err;
    render::HeadlessConfig hc;
    disp.surface = std::make_unique<render::HeadlessSurface>();
    if (disp.surface->open(hc, &err) != fw::Status::Ok) return a.fail("display: %s", err.text), 1;
    render::RenderConfig rc;
    rc.screen = render::centredPanel(run.conf->board.display_width_m, run.conf->board.display_height_m);
    rc.points = false;
    rc.notice = disp.notice;
    rc.gpu_wait_ns = 1'000'000'000;  // a snapshot per event, not the kiosk's frame budget
    disp.renderer = std::make_unique<render::Renderer>(run.clock);
    if (disp.renderer->init(rc, *disp.surface, &err) != fw::Status::Ok) return a.fail("display: %s", err.text), 1;
    disp.img.width = hc.width;
    disp.img.height = hc.height;
    disp.img.pixels.assign(size_t{hc.width} * hc.height * 3, 0);
  }
  fw::calib::FingertipParams fp;
  fp.finger_radius_m = c.finger_mm * 1e-3f;
  fp.band_m = c.finger_mm * 1e-3f;
  run.runner = std::make_unique<fw::calib::Runner>(*run.pipeline, *run.proc, fp, run.prior);
  return -1;
}

// The procedure's scene for the display; with --png, also rendered and written as PNG_DIR/TAG_K.png.
bool show(const CalibrateOptions& c, CalibrationRun& run, const char* tag, uint32_t k) {
  Display& disp = run.disp;
  fw::calib::calibrationScene(*run.proc, run.clock.nowNs(), run.hand, run.runner->result().box_display, *run.scene,
                              disp.notice, sizeof disp.notice);
  if (c.png_dir == nullptr) return true;
  fw::ErrorText err;
  if (disp.renderer->render(*run.scene, rt::EyePositions{}, nullptr) != fw::Status::Ok) return false;
  if (disp.surface->readRgb(disp.img.pixels.data(), disp.img.pixels.size(), &err) != fw::Status::Ok) return false;
  char path[700];
  std::snprintf(path, sizeof path, "%s/%s_%02u.png", c.png_dir, tag, k);
  fw::ErrorText ioe;
  if (fw::io::writePng(path, disp.img, &ioe) != fw::Status::Ok) return false;
  ++disp.written;
  return true;
}

// The simulated installer aimed at the current target from frame `frame_index` (with the faults asked for).
void aim(const CalibrateOptions& c, CalibrationRun& run, uint32_t frame_index) {
  const fw::calib::Procedure& proc = *run.proc;
  const uint32_t k = proc.current() + 1;
  const bool off = c.miss_k == k && (c.miss_always || (!proc.isTaken(k - 1) && proc.retakes() == 0));
  run.installer->aim(frame_index, proc.target(proc.current()),
                     off ? hal::Vec3{c.miss[0], c.miss[1], c.miss[2]} : hal::Vec3{}, c.shake_k == k, c.away_k == k);
}

constexpr uint32_t kMaxFrames = 200'000;

// The background learned (the simulated installer stays out of view until then), then each target touched
// and held, as the procedure takes, retakes or refuses them. Returns -1 to go on, else the exit status.
int touchTargets(Args& a, const CalibrateOptions& c, CalibrationRun& run) {
  const bool quiet = c.opt.quiet;
  fw::calib::Procedure& proc = *run.proc;
  if (!quiet) std::fprintf(stderr, "calibrate: learning the background: keep the hand out of the camera's view\n");
  uint32_t& fi = run.fi;
  fw::calib::RunStep st;
  for (; fi < kMaxFrames; ++fi, run.clock.advanceNs(kPeriod)) {
    if (run.cam->poll(*run.frame) != fw::Status::Ok) continue;
    if (run.runner->step(run.frame->view(), run.clock.nowNs(), st) != fw::Status::Ok)
      return a.fail("pipeline failed"), 1;
    if (st.learned) break;
  }
  aim(c, run, fi + 1);
  if (!quiet)
    std::fprintf(stderr, "calibrate: %u targets%s; hold a fingertip still at each for %.1f s\n", run.n_targets,
                 c.lp.depth_guide ? " at two depths" : " on the glass", double(c.pp.hold_s));
  if (!show(c, run, "target", 1)) return a.fail("display: rendering failed"), 1;
  bool told = false;  // one "moved / lost / away" line per target
  for (++fi, run.clock.advanceNs(kPeriod); fi < kMaxFrames && !proc.finished(); ++fi, run.clock.advanceNs(kPeriod)) {
    if (run.cam->poll(*run.frame) != fw::Status::Ok) continue;
    if (run.runner->step(run.frame->view(), run.clock.nowNs(), st) != fw::Status::Ok)
      return a.fail("pipeline failed"), 1;
    run.hand = st.hand;
    const fw::calib::Procedure::Event ev = st.event;
    using E = fw::calib::Procedure::Event;
    if (ev == E::Taken || ev == E::Retake || ev == E::Done) {
      const uint32_t t = proc.lastTaken();
      const hal::Vec3 m = proc.measured(t);
      // The simulated board knows where the fingertip really was: the target through the true pose.
      const hal::Vec3 e = 1e3f * (m - inversePose(run.cam->cameraToDisplay()).apply(proc.target(t)));
      if (!quiet)
        std::fprintf(stderr,
                     "calibrate: target %2u taken (camera %.3f %.3f %.3f m; sim: %+.1f %+.1f %+.1f mm from the "
                     "true fingertip)\n",
                     t + 1, double(m.x), double(m.y), double(m.z), double(e.x), double(e.y), double(e.z));
      if (!show(c, run, "taken", t + 1)) return a.fail("display: rendering failed"), 1;
    }
    if (ev == E::Retake && !quiet)
      std::fprintf(stderr, "calibrate: target %u is far off the others (residual %.1f mm): touch it again\n",
                   proc.current() + 1, double(proc.fit().worst_mm));
    if ((ev == E::Moved || ev == E::Lost || ev == E::FarFromTarget) && !quiet && !told)
      told = true, std::fprintf(stderr, "calibrate: target %u: %s\n", proc.current() + 1,
                                ev == E::Moved  ? "moved, hold still"
                                : ev == E::Lost ? "hand lost, keep it in view"
                                                : "held away from the target");
    if (ev == E::Taken || ev == E::Retake) {
      told = false;
      aim(c, run, fi + 1);
      if (!show(c, run, "target", proc.current() + 1)) return a.fail("display: rendering failed"), 1;
    }
  }
  if (!proc.finished()) return refused(run, "the camera delivered no more frames", "no_frames");
  if (proc.refusal() != fw::calib::Refusal::None) {
    (void)show(c, run, "refused", proc.current() + 1);
    return refused(run, proc.message(), fw::calib::refusalName(proc.refusal()));
  }
  (void)show(c, run, "done", run.n_targets);
  return -1;
}

// Contact error: where the hand's fingertip sphere lands in the scene (display coordinates through a pose)
// against where the real hand is (the same sphere through the true pose), over the built-in hand script.
struct ContactError {
  double sum_b = 0, sum_a = 0, max_b = 0, max_a = 0;  // before (the prior) and after (the fit), mm
  uint32_t frames = 0;
};

// Returns -1 to go on, else the exit status.
int measureContact(Args& a, const CalibrateOptions& c, CalibrationRun& run, const hal::Vec3& reach, ContactError& ce) {
  if (c.verify_frames == 0) return -1;
  const hal::Pose& fitted = run.proc->fit().camera_to_display;
  const hal::Pose truth = run.cam->cameraToDisplay();
  run.installer->verify(run.fi);
  run.pipeline->resetTracking();
  for (uint32_t k = 0; k < c.verify_frames; ++k, ++run.fi, run.clock.advanceNs(kPeriod)) {
    if (run.cam->poll(*run.frame) != fw::Status::Ok) continue;
    rt::FrameResult vr;
    if (run.pipeline->processFrame(run.frame->view(), vr) != fw::Status::Ok) return a.fail("pipeline failed"), 1;
    if (!vr.hand) continue;
    const hal::Vec3 s0 = vr.box.sphere_centres[0], s1 = vr.box.sphere_centres[1];
    const hal::Vec3 s = hal::dot(s1 - s0, reach) > 0 ? s1 : s0;  // the sphere at the fingertip end
    const hal::Vec3 real = truth.apply(s);
    const double eb = hal::norm(run.prior.apply(s) - real) * 1e3, ea = hal::norm(fitted.apply(s) - real) * 1e3;
    ce.sum_b += eb, ce.sum_a += ea, ce.max_b = std::max(ce.max_b, eb), ce.max_a = std::max(ce.max_a, ea);
    ++ce.frames;
  }
  return -1;
}

// The fit's lines on stderr: the residuals, the new pose and the configured one, the contact error.
void printFit(const CalibrationRun& run, const ContactError& ce) {
  boards::CalibrationReport report;
  boards::calibrationReport(run.proc->fit(), run.proc->retakes(), -1, run.prior, "was     ", report);
  std::fprintf(stderr, "calibrate: %s\ncalibrate: %s\ncalibrate: %s\n", report.fit, report.pose, report.was);
  if (ce.frames > 0)
    std::fprintf(stderr,
                 "calibrate: hand-sphere contact error over %u frames: before mean %.1f max %.1f mm, "
                 "after mean %.1f max %.1f mm\n",
                 ce.frames, ce.sum_b / ce.frames, ce.max_b, ce.sum_a / ce.frames, ce.max_a);
}

// The fitted pose written into a copy of the configuration at --out, and the result as one JSON line.
// Returns the exit status (1 not written).
int writeResult(const CalibrateOptions& c, CalibrationRun& run, const ContactError& ce) {
  const fw::calib::Fit& fit = run.proc->fit();
  const fw::calib::PoseDelta change = fw::calib::poseDelta(fit.camera_to_display, run.prior);
  const hal::Pose truth = run.cam->cameraToDisplay();
  const fw::calib::PoseDelta err_after = fw::calib::poseDelta(fit.camera_to_display, truth);
  const fw::calib::PoseDelta err_before = fw::calib::poseDelta(run.prior, truth);
  const fw::config::PoseSpec spec = fw::config::specFromPose(fit.camera_to_display);
  if (!c.opt.quiet) printFit(run, ce);

  run.conf->board.tof_to_display = fit.camera_to_display;
  char werr[800] = {};
  const bool written = fw::config::writeConfigAtomically(
      *run.conf, c.out_path, "Written by backreach calibrate (the ToF camera's pose from touched targets).", werr,
      sizeof werr);
  if (!written) std::fprintf(stderr, "backreach calibrate: %s\n", werr);
  else if (!c.opt.quiet) std::fprintf(stderr, "calibrate: wrote %s\n", c.out_path);

  Json& j = run.j;
  j.beginObject().kv("ok", written).kv("board", "sim").kv("targets", run.n_targets).kv("retakes", run.proc->retakes());
  j.kv("rms_mm", fit.rms_mm).kv("worst_mm", fit.worst_mm).kv("worst_target", fit.worst_index + 1);
  j.beginArray("residual_mm");
  for (uint32_t i = 0; i < fit.pairs; ++i) j.value(double(fit.residual_mm[i]));
  j.endArray();
  j.beginArray("position_m");
  for (float v : spec.position_m) j.value(double(v));
  j.endArray().beginArray("rotation_deg");
  for (float v : spec.rotation_deg) j.value(double(v));
  j.endArray();
  j.kv("change_mm", change.distance_mm)
      .kv("change_deg", change.angle_deg)
      .kv("change_translation_mm", change.translation_mm);
  j.kv("truth_error_mm", err_after.distance_mm).kv("truth_error_deg", err_after.angle_deg);
  j.kv("prior_error_mm", err_before.distance_mm).kv("prior_error_deg", err_before.angle_deg);
  j.kv("contact_frames", ce.frames);
  j.kv("contact_before_mean_mm", ce.frames ? ce.sum_b / ce.frames : 0.0).kv("contact_before_max_mm", ce.max_b);
  j.kv("contact_after_mean_mm", ce.frames ? ce.sum_a / ce.frames : 0.0).kv("contact_after_max_mm", ce.max_a);
  j.kv("frames", run.fi).kv("images", run.disp.written).kv("out", written ? c.out_path : "");
  j.endObject();
  std::fputc('\n', stdout);
  if (run.disp.renderer) run.disp.renderer->shutdown();
  return written ? 0 : 1;
}

}  // namespace

//! `calibrate --webcam` (cmd_calibrate_webcam.cpp): the webcam's pose from head readings at stations.
int cmdCalibrateWebcam(int argc, char** argv);

int cmdCalibrate(int argc, char** argv) {
  for (int i = 0; i < argc; ++i)
    if (!std::strcmp(argv[i], "--webcam")) return cmdCalibrateWebcam(argc, argv);
  Args a("calibrate", argc, argv);
  auto c = std::make_unique<CalibrateOptions>();
  if (const int prc = parseCalibrateOptions(a, *c); prc >= 0) return prc;
  // The configuration to start from.
  auto run = std::make_unique<CalibrationRun>();
  char default_out[600];
  if (const int rc = loadCalibrationConfig(a, c->opt.config, *run->conf, c->out_path, default_out, sizeof default_out);
      rc >= 0)
    return rc;
  run->prior = run->conf->board.tof_to_display;
  // Never over an existing file without a yes: asked before the procedure, so a no costs nothing.
  if (!confirmReplace(c->out_path, c->yes)) return 1;
  hal::TofDeviceInfo info;
  if (const int rc = layOutTargets(a, *c, *run, info); rc >= 0) return rc;
  if (const int rc = startCalibration(a, *c, *run, info); rc >= 0) return rc;
  const hal::Vec3 reach = run->runner->reach();  // the hand reaches into the space behind the display
  if (run->cam->startStream() != fw::Status::Ok) return a.fail("the ToF camera did not start"), 1;
  if (const int rc = touchTargets(a, *c, *run); rc >= 0) return rc;
  ContactError ce;
  if (const int rc = measureContact(a, *c, *run, reach, ce); rc >= 0) return rc;
  return writeResult(*c, *run, ce);
}

}  // namespace cli
