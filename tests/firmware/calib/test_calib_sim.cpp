// The installer's calibration on the simulated kiosk, through the procedure's library (fw::calib::Runner on
// the detection pipeline, the simulated ToF camera with its sensor noise on, the simulated installer holding
// the model hand's fingertip at each target): the configured ToF pose is off the simulated kiosk's true one
// by a known offset (20 mm on each axis and 3, 2, -1.5 degrees: 34.6 mm and 3.9 degrees in all), and the
// recovered pose must be within 3 mm and 0.5 degrees of the true one; after it the hand spheres must land
// on the hand (the contact error before and after). 12 targets (3 x 2 at 0.25 and 0.35 m behind the glass), 0.3 s
// holds (at least 8 frames) with one stray frame dropped: 232 frames in all, sized for emulation.
#include <gtest/gtest.h>

#include <cstdio>
#include <memory>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_installer.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/calib/runner.hpp"
#include "firmware/config/config_file.hpp"

namespace {

using fw::calib::Procedure;

struct SimSetup {
  uint32_t seed = 1;
  uint32_t columns = 3, rows = 2;
  float hold_s = 0.3f;
  uint32_t max_strays = 1;          // a frame whose fingertip jumped to another finger does not restart the hold
  float finger_radius_m = 0.0095f;  // the model hand's middle finger (drivers/sim/sim_scene.cpp)
  uint32_t verify_frames = 12;
};

struct Outcome {
  bool done = false;
  fw::calib::Refusal refusal = fw::calib::Refusal::None;
  uint32_t targets = 0, frames = 0, retakes = 0;
  fw::calib::Fit fit{};
  fw::calib::PoseDelta before{}, after{};
  double contact_before_mm = 0, contact_after_mm = 0;
  uint32_t contact_frames = 0;
};

// The configured pose: the simulated kiosk's [0, 0.24, 0.04] m / [55, 0, 0] deg, off by a known offset.
hal::Pose offsetPrior() {
  fw::config::PoseSpec s;
  s.position_m[0] = 0.02f, s.position_m[1] = 0.26f, s.position_m[2] = 0.02f;
  s.rotation_deg[0] = 58.0f, s.rotation_deg[1] = 2.0f, s.rotation_deg[2] = -1.5f;
  return fw::config::poseFromSpec(s);
}

void calibrateOnSim(const SimSetup& su, Outcome& out) {
  const hal::Pose prior = offsetPrior();
  fw::calib::LayoutParams lp;
  lp.width_m = 0.20f, lp.height_m = 0.14f;  // what the simulated camera sees at both depths
  lp.columns = su.columns, lp.rows = su.rows;
  lp.depth_guide = true, lp.depth_near_m = 0.25f, lp.depth_far_m = 0.35f;
  hal::Vec3 targets[fw::calib::kMaxTargets];
  out.targets = fw::calib::layoutTargets(lp, targets);
  ASSERT_GT(out.targets, 0u);
  fw::calib::ProcedureParams pp;
  pp.hold_s = su.hold_s;
  pp.max_strays = su.max_strays;
  auto proc = std::make_unique<Procedure>(pp, std::span<const hal::Vec3>(targets, out.targets), prior);
  ASSERT_EQ(proc->checkLayout(), fw::Status::Ok) << proc->message();

  drv::ManualClock clock;
  drv::sim::SimConfig sc;
  sc.noise = true;
  auto cam = std::make_unique<drv::sim::SimTofCamera>(sc, clock);
  auto installer = std::make_unique<drv::sim::SimInstaller>();
  cam->setHandScript(installer.get());
  const hal::TofDeviceInfo info = cam->info();
  auto frame = std::make_unique<hal::TofFrame>();
  ASSERT_EQ(frame->reserve(info.width, info.height), fw::Status::Ok);
  auto conf = std::make_unique<fw::config::LoadedConfig>();  // the simulated kiosk's pipeline settings
  rt::PipelineParams p = conf->board.pipeline;
  p.camera_to_display = prior;
  p.alpha = 0.5f;            // the calibration's outlier removal (as `backreach calibrate`)
  p.background_frames = 20;  // the hand is out of view while the background is learned
  auto pipeline = std::make_unique<rt::Pipeline>(p, clock);
  ASSERT_EQ(pipeline->reserveFor(info.width, info.height), fw::Status::Ok);
  fw::calib::FingertipParams fp;
  fp.finger_radius_m = su.finger_radius_m;
  fp.band_m = su.finger_radius_m;
  fw::calib::Runner runner(*pipeline, *proc, fp, prior);
  ASSERT_EQ(cam->startStream(), fw::Status::Ok);

  const hal::Pose truth = cam->cameraToDisplay();
  const hal::Pose truth_inv = fw::calib::inversePose(truth);
  const int64_t period = cfg::kFramePeriodNs;
  uint32_t fi = 0;
  fw::calib::RunStep st;
  using E = Procedure::Event;
  for (; fi < 5000 && !proc->finished(); ++fi, clock.advanceNs(period)) {
    if (cam->poll(*frame) != fw::Status::Ok) continue;
    ASSERT_EQ(runner.step(frame->view(), clock.nowNs(), st), fw::Status::Ok);
    if (st.learned) installer->aim(fi + 1, proc->target(proc->current()));
    if (st.event == E::Taken || st.event == E::Retake || st.event == E::Done) {
      const uint32_t t = proc->lastTaken();
      const hal::Vec3 e = 1e3f * (proc->measured(t) - truth_inv.apply(proc->target(t)));
      std::printf("target %2u taken at frame %3u: %+.1f %+.1f %+.1f mm from the true fingertip\n", t + 1, fi,
                  double(e.x), double(e.y), double(e.z));
    }
    if (st.event == E::Taken || st.event == E::Retake) installer->aim(fi + 1, proc->target(proc->current()));
  }
  out.frames = fi;
  out.done = proc->finished() && proc->refusal() == fw::calib::Refusal::None;
  out.refusal = proc->refusal();
  out.retakes = proc->retakes();
  if (!out.done) return;
  out.fit = proc->fit();
  out.after = fw::calib::poseDelta(out.fit.camera_to_display, truth);
  out.before = fw::calib::poseDelta(prior, truth);

  // The contact error: the fingertip sphere through a pose against the same sphere through the true pose,
  // over frames of the built-in hand script.
  installer->verify(fi);
  pipeline->resetTracking();
  for (uint32_t k = 0; k < su.verify_frames; ++k, ++fi, clock.advanceNs(period)) {
    if (cam->poll(*frame) != fw::Status::Ok) continue;
    rt::FrameResult r;
    ASSERT_EQ(pipeline->processFrame(frame->view(), r), fw::Status::Ok);
    if (!r.hand) continue;
    const hal::Vec3 s0 = r.box.sphere_centres[0], s1 = r.box.sphere_centres[1];
    const hal::Vec3 s = hal::dot(s1 - s0, runner.reach()) > 0 ? s1 : s0;
    const hal::Vec3 real = truth.apply(s);
    out.contact_before_mm += 1e3 * hal::norm(prior.apply(s) - real);
    out.contact_after_mm += 1e3 * hal::norm(out.fit.camera_to_display.apply(s) - real);
    ++out.contact_frames;
  }
  if (out.contact_frames > 0) out.contact_before_mm /= out.contact_frames, out.contact_after_mm /= out.contact_frames;
  out.frames = fi;
}

void report(const Outcome& o) {
  std::printf(
      "%u targets, %u frames, %u retakes: RMS %.2f mm, worst %.2f mm; pose error %.2f mm %.3f deg (configured: "
      "%.1f mm %.2f deg); contact error %.1f -> %.1f mm over %u frames\n",
      o.targets, o.frames, o.retakes, double(o.fit.rms_mm), double(o.fit.worst_mm), double(o.after.distance_mm),
      double(o.after.angle_deg), double(o.before.distance_mm), double(o.before.angle_deg), o.contact_before_mm,
      o.contact_after_mm, o.contact_frames);
}

TEST(CalibSim, RecoversTheTruePoseWithin3mmAndHalfADegree) {
  SimSetup su;
  Outcome o;
  calibrateOnSim(su, o);
  ASSERT_TRUE(o.done) << "refused: " << fw::calib::refusalName(o.refusal);
  report(o);
  // The configured pose really was off...
  EXPECT_GT(o.before.distance_mm, 30.0f);
  EXPECT_GT(o.before.angle_deg, 3.0f);
  // ...and the recovered one is within the goal.
  EXPECT_LE(o.after.distance_mm, 3.0f);
  EXPECT_LE(o.after.angle_deg, 0.5f);
  EXPECT_LT(o.fit.rms_mm, 5.0f);
  // The hand spheres: far off the hand before, within 3 mm after.
  ASSERT_GE(o.contact_frames, 10u);
  EXPECT_GT(o.contact_before_mm, 25.0);
  EXPECT_LE(o.contact_after_mm, 3.0);
}

}  // namespace
