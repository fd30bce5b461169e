#include "firmware/boards/start_calibration.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <memory>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_installer.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/calib/calib_scene.hpp"
#include "firmware/calib/calibration.hpp"
#include "firmware/calib/runner.hpp"
#include "firmware/config/last_good.hpp"
#include "firmware/io/png.hpp"
#include "render/renderer.hpp"
#include "rt_pipeline/pipeline.hpp"

namespace boards {
namespace {

constexpr int64_t kPeriod = cfg::kFramePeriodNs;
// Frames before the procedure gives up whatever happens (its own timeouts end it long before: 20 s per
// target at most, a few targets).
constexpr uint32_t kMaxFrames = 40'000;

void log(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
void log(const char* fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  std::fputs("backreach run: calibration: ", stderr);
  std::vfprintf(stderr, fmt, ap);
  std::fputc('\n', stderr);
  va_end(ap);
}

StartCalibrationResult refused(const char* why) {
  log("refused: %s", why);
  log("the game starts with the configured camera.pose");
  return StartCalibrationResult::Refused;
}

// The installer's display during the procedure (see the header): the renderer on the board's display, on
// the calibrating thread (EGL binds the context to it), closed again before the game's render thread opens it.
class CalibrationDisplay {
 public:
  ~CalibrationDisplay() { close(); }
  //! False (logged) when the display or the renderer does not start: the procedure goes on without it.
  bool open(app::Display* d, bool readback, const BoardConfig& c) {
    if (d == nullptr) return false;
    fw::ErrorText err;
    if (d->open(&err) != fw::Status::Ok) {
      log("the display did not open (%s): the targets are not shown", err.text);
      return false;
    }
    d_ = d;
    render::RenderConfig rc = c.render;
    rc.points = false;
    rc.notice = notice_;
    rc.gpu_wait_ns = 1'000'000'000;  // a scene per event, not the game's frame budget (the renderer's most)
    renderer_ = std::make_unique<render::Renderer>(clock_);
    if (renderer_->init(rc, d->surface(), &err) != fw::Status::Ok) {
      log("the renderer did not start (%s): the targets are not shown", err.text);
      close();
      return false;
    }
    scene_ = std::make_unique<rt::SceneSnapshot>();
    scene_->table_y = c.table_y;
    dir_ = readback ? c.snapshot_dir : nullptr;
    if (dir_ && mkdir(dir_, 0755) != 0 && errno != EEXIST) {
      log("%s: cannot create (%s): no snapshots of the targets", dir_, std::strerror(errno));
      dir_ = nullptr;
    }
    if (dir_) {
      img_.width = d->surface().width();
      img_.height = d->surface().height();
      img_.pixels.assign(size_t{img_.width} * img_.height * 3, 0);
    }
    return true;
  }
  bool active() const { return renderer_ != nullptr; }
  //! The procedure's state at `t_ns`; `tag` (with target `k`, 1-based) also writes it as a snapshot.
  void show(const fw::calib::Procedure& pr, int64_t t_ns, bool hand, const rt::HandBox& box, const char* tag = nullptr,
            uint32_t k = 0) {
    if (!renderer_) return;
    last_ns_ = t_ns;
    fw::calib::calibrationScene(pr, t_ns, hand, box, *scene_, notice_, sizeof notice_);
    if (renderer_->render(*scene_, rt::EyePositions{}, nullptr) != fw::Status::Ok) {
      // A scene not presented in time (llvmpipe under emulation): the next one is tried; logged once.
      if (render_failures_++ == 0) log("a scene of the targets was not presented in time");
      return;
    }
    if (!tag || !dir_) return;
    fw::ErrorText err;
    char path[fw::config::kMaxPathChars + 48];
    std::snprintf(path, sizeof path, "%s/calibration_%s_%02u.png", dir_, tag, k);
    if (d_->surface().readRgb(img_.pixels.data(), img_.pixels.size(), &err) != fw::Status::Ok ||
        fw::io::writePng(path, img_, &err) != fw::Status::Ok)
      log("%s: not written (%s)", path, err.text);
  }
  //! Between events: every 0.5 s of frame time (the hold's progress).
  bool due(int64_t t_ns) const { return renderer_ && t_ns - last_ns_ >= 500'000'000; }
  void close() {
    if (renderer_) renderer_->shutdown();
    renderer_.reset();
    if (d_) d_->close();
    d_ = nullptr;
  }

 private:
  app::Display* d_ = nullptr;
  drv::PosixClock clock_;
  std::unique_ptr<render::Renderer> renderer_;
  std::unique_ptr<rt::SceneSnapshot> scene_;
  fw::io::ImageRgb8 img_;
  const char* dir_ = nullptr;
  int64_t last_ns_ = 0;
  uint32_t render_failures_ = 0;
  char notice_[64] = {};
};

// The simulated board's: its own simulated ToF camera (the board's noise seed) on a manual clock, one frame
// period per poll, with the simulated installer's hand going to each target.
class SimCalibrationCamera final : public CalibrationCamera {
 public:
  explicit SimCalibrationCamera(const drv::sim::SimConfig& sim) : cam_(sim, clock_) {
    cam_.setHandScript(&installer_);
    const hal::TofDeviceInfo info = cam_.info();
    width = info.width;
    height = info.height;
  }
  hal::TofCamera& camera() override { return cam_; }
  int64_t nowNs() const override { return clock_.nowNs(); }
  void wait() override {
    ++frame_;
    clock_.advanceNs(kPeriod);
  }
  void aim(hal::Vec3 target) override { installer_.aim(frame_ + 1, target); }
  void leave() override { installer_.leave(); }

 private:
  drv::ManualClock clock_;
  drv::sim::SimTofCamera cam_;  // after clock_, which it holds
  drv::sim::SimInstaller installer_;
  uint32_t frame_ = 0;
};

}  // namespace

void calibrationReport(const fw::calib::Fit& fit, uint32_t retakes, int64_t frames, const hal::Pose& prior,
                       const char* was_label, CalibrationReport& out) {
  const fw::calib::PoseDelta change = fw::calib::poseDelta(fit.camera_to_display, prior);
  const fw::config::PoseSpec spec = fw::config::specFromPose(fit.camera_to_display);
  const fw::config::PoseSpec was = fw::config::specFromPose(prior);
  const int n =
      std::snprintf(out.fit, sizeof out.fit, "%u targets, RMS residual %.2f mm, worst %.2f mm (target %u), %u retakes",
                    fit.pairs, double(fit.rms_mm), double(fit.worst_mm), fit.worst_index + 1, retakes);
  if (frames >= 0 && n > 0 && size_t(n) < sizeof out.fit)
    std::snprintf(out.fit + n, sizeof out.fit - size_t(n), ", %lld frames", static_cast<long long>(frames));
  std::snprintf(out.pose, sizeof out.pose,
                "camera.pose position_m = [%.4f, %.4f, %.4f]  rotation_deg = [%.2f, %.2f, %.2f]",
                double(spec.position_m[0]), double(spec.position_m[1]), double(spec.position_m[2]),
                double(spec.rotation_deg[0]), double(spec.rotation_deg[1]), double(spec.rotation_deg[2]));
  std::snprintf(
      out.was, sizeof out.was,
      "%s position_m = [%.4f, %.4f, %.4f]  rotation_deg = [%.2f, %.2f, %.2f]  (moved %.1f mm, turned %.2f deg)",
      was_label, double(was.position_m[0]), double(was.position_m[1]), double(was.position_m[2]),
      double(was.rotation_deg[0]), double(was.rotation_deg[1]), double(was.rotation_deg[2]), double(change.distance_mm),
      double(change.angle_deg));
}

StartCalibrationResult simStartupCalibration(const fw::config::LoadedConfig& file, const BoardConfig& c,
                                             const char* config_path, app::Display* display, bool readback) {
  if (!c.calibration.on_start) return StartCalibrationResult::Off;
  auto cam = std::make_unique<SimCalibrationCamera>(c.sim);
  cam->display = display;
  cam->readback = readback;
  return startupCalibration(file, c, config_path, *cam);
}

StartCalibrationResult startupCalibration(const fw::config::LoadedConfig& file, const BoardConfig& c,
                                          const char* config_path, CalibrationCamera& cam) {
  const BoardConfig::StartCalibration& sc = c.calibration;
  if (!sc.on_start) return StartCalibrationResult::Off;
  char out_buf[fw::config::kMaxPathChars + 16];
  const char* out = sc.output;
  if (out == nullptr) {
    std::snprintf(out_buf, sizeof out_buf, "%s.calibrated", config_path ? config_path : "backreach");
    out = out_buf;
  }
  if (fw::config::sameFile(out, config_path)) {
    log("calibration.output %s is the configuration itself: it is never overwritten; name another file", out);
    log("the game starts with the configured camera.pose");
    return StartCalibrationResult::Unavailable;
  }

  // The targets, checked before any frame.
  const hal::Pose prior = c.tof_to_display;
  fw::calib::LayoutParams lp;
  lp.columns = sc.columns;
  lp.rows = sc.rows;
  lp.width_m = sc.width_m > 0 ? sc.width_m : c.display_width_m;
  lp.height_m = sc.height_m > 0 ? sc.height_m : c.display_height_m;
  lp.depth_guide = sc.depth_near_m > 0 && sc.depth_far_m > sc.depth_near_m;
  if (lp.depth_guide) lp.depth_near_m = sc.depth_near_m, lp.depth_far_m = sc.depth_far_m;
  hal::Vec3 targets[fw::calib::kMaxTargets];
  const uint32_t n_targets = fw::calib::layoutTargets(lp, targets);
  if (n_targets == 0) return refused("the target layout does not fit: fewer calibration.columns or rows");
  fw::calib::ProcedureParams pp;
  pp.hold_s = sc.hold_s;
  pp.max_strays = sc.strays;
  auto proc = std::make_unique<fw::calib::Procedure>(pp, std::span<const hal::Vec3>(targets, n_targets), prior);
  if (proc->checkLayout() != fw::Status::Ok) return refused(proc->message());

  auto frame = std::make_unique<hal::TofFrame>();
  if (frame->reserve(cam.width, cam.height) != fw::Status::Ok) return refused("no memory for a frame");
  rt::PipelineParams p = c.pipeline;
  p.camera_to_display = prior;
  p.alpha = 0.5f;  // as backreach calibrate: the kiosk's 0.1 erodes the thin end of the finger
  fw::ErrorText bad;
  if (rt::validate(p, &bad) != fw::Status::Ok) return refused(!bad.empty() ? bad.text : "pipeline parameters");
  drv::ManualClock pipeline_clock;  // the pipeline's stage times only; the procedure runs on the frames' times
  auto pipeline = std::make_unique<rt::Pipeline>(p, pipeline_clock);
  if (pipeline->reserveFor(cam.width, cam.height) != fw::Status::Ok) return refused("no memory for the pipeline");
  fw::calib::FingertipParams fp;
  fp.finger_radius_m = fp.band_m = sc.finger_radius_mm * 1e-3f;  // as backreach calibrate --finger-radius-mm
  fw::calib::Runner runner(*pipeline, *proc, fp, prior);
  hal::TofCamera& tof = cam.camera();
  if (tof.startStream() != fw::Status::Ok) return refused("the ToF camera did not start");
  // Stopped and closed on every way out: the game starts the stream again.
  struct Stop {
    hal::TofCamera& t;
    ~Stop() {
      t.stopStream();
      t.close();
    }
  } stop{tof};
  auto disp = std::make_unique<CalibrationDisplay>();  // closed before the camera is stopped
  disp->open(cam.display, cam.readback, c);
  const rt::HandBox no_hand{};

  log("%u targets%s; learning the background: keep the hand out of the camera's view", n_targets,
      lp.depth_guide ? " at two depths" : " on the glass");
  uint32_t fi = 0, idle = 0;
  fw::calib::RunStep st;
  // The next frame (false: none within max_idle_polls). Its time is the frame's capture time when the
  // camera gives one, else the board's clock.
  int64_t t_frame = 0;
  auto next = [&]() -> bool {
    for (;;) {
      if (tof.poll(*frame) == fw::Status::Ok) {
        idle = 0;
        const int64_t t = frame->view().t_capture_ns;
        t_frame = t > 0 ? t : cam.nowNs();
        return true;
      }
      if (++idle > cam.max_idle_polls) return false;
      cam.wait();
    }
  };
  bool viewed = false;
  for (; fi < kMaxFrames; ++fi, cam.wait()) {
    if (!next()) return refused("the ToF camera delivered no frames: check its cable and tof.driver");
    if (!viewed) {
      // Every target must be in the camera's view as configured, with room for the hand around it (the
      // first frame's intrinsics and mode).
      viewed = true;
      const hal::TofFrameView fv = frame->view();
      const uint32_t i = fw::calib::firstTargetOutOfView(std::span<const hal::Vec3>(targets, n_targets), prior,
                                                         fv.intrinsics, fv.width, fv.height);
      if (i < n_targets) {
        char why[fw::calib::kMessageChars];
        std::snprintf(why, sizeof why,
                      "target %u (%.3f, %.3f, %.3f m) is outside the ToF camera's view as configured; %s", i + 1,
                      double(targets[i].x), double(targets[i].y), double(targets[i].z),
                      lp.depth_guide ? "use a smaller calibration.width_m / height_m or other depths"
                                     : "mount a depth guide behind the display (calibration.depth_near_m, "
                                       "depth_far_m)");
        return refused(why);
      }
    }
    if (runner.step(frame->view(), t_frame, st) != fw::Status::Ok) return refused("the pipeline failed");
    if (st.learned) break;
    if (fi == 0 || disp->due(t_frame)) disp->show(*proc, t_frame, false, no_hand);
  }
  cam.aim(proc->target(proc->current()));
  disp->show(*proc, t_frame, false, no_hand, "target", proc->current() + 1);
  log("hold a fingertip still at each target for %.1f s", double(pp.hold_s));
  using E = fw::calib::Procedure::Event;
  for (++fi, cam.wait(); fi < kMaxFrames && !proc->finished(); ++fi, cam.wait()) {
    if (!next()) break;
    if (runner.step(frame->view(), t_frame, st) != fw::Status::Ok) return refused("the pipeline failed");
    const E ev = st.event;
    if (ev == E::Taken || ev == E::Retake || ev == E::Done) {
      const hal::Vec3 m = proc->measured(proc->lastTaken());
      log("target %u/%u taken (camera %.3f %.3f %.3f m)", proc->lastTaken() + 1, n_targets, double(m.x), double(m.y),
          double(m.z));
    }
    if (ev == E::Retake)
      log("target %u is far off the others (residual %.1f mm): touch it again", proc->current() + 1,
          double(proc->fit().worst_mm));
    if (ev == E::Done) {
      disp->show(*proc, t_frame, st.hand, runner.result().box_display, "done", n_targets);
    } else if (ev == E::Taken || ev == E::Retake) {
      cam.aim(proc->target(proc->current()));
      disp->show(*proc, t_frame, st.hand, runner.result().box_display, "target", proc->current() + 1);
    } else if (ev == E::HoldStarted || ev == E::Lost || ev == E::FarFromTarget || ev == E::Refused ||
               disp->due(t_frame)) {
      disp->show(*proc, t_frame, st.hand, runner.result().box_display);
    }
  }
  cam.leave();
  disp->close();
  if (!proc->finished()) return refused("the camera delivered no more frames");
  if (proc->refusal() != fw::calib::Refusal::None) return refused(proc->message());

  const fw::calib::Fit& fit = proc->fit();
  CalibrationReport report;
  calibrationReport(fit, proc->retakes(), fi, prior, "configured ", report);
  log("%s", report.fit);
  log("%s", report.pose);
  log("%s", report.was);

  // The written file: the configuration as loaded, the new pose, and no calibration at the next start.
  auto result = std::make_unique<fw::config::LoadedConfig>(file);
  result->board.tof_to_display = fit.camera_to_display;
  result->board.calibration.on_start = false;
  char why[fw::config::kMaxPathChars * 2 + 128] = {};
  if (!fw::config::writeConfigAtomically(*result, out,
                                         "Written by backreach run's start-up calibration (the ToF "
                                         "camera's pose from touched targets).",
                                         why, sizeof why)) {
    log("%s", why);
    log("the game starts with the configured camera.pose");
    return StartCalibrationResult::Unavailable;
  }
  log("wrote %s (calibration.on_start = false there); copy it over the configuration to use the new pose", out);
  log("the game starts with the configured camera.pose");
  return StartCalibrationResult::Written;
}

}  // namespace boards
