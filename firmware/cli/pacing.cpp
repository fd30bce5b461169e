#include "firmware/cli/pacing.hpp"

#include "firmware/config/capacities.hpp"

namespace cli {

fw::Status pollFrame(hal::TofCamera& cam, hal::TofFrame& frame, hal::Clock& clock, int64_t deadline_ns,
                     int64_t retry_ns, bool any_error) {
  fw::Status s = cam.poll(frame);
  while (s != fw::Status::Ok && (any_error || s == fw::Status::NotReady) && clock.nowNs() < deadline_ns) {
    clock.sleepUntilNs(clock.nowNs() + retry_ns);
    s = cam.poll(frame);
  }
  return s;
}

fw::Status FramePacer::next(uint32_t i, hal::TofCamera& cam, hal::TofFrame& frame) {
  if (!paced_) {
    if (i > 0) sim_.advanceNs(cfg::kFramePeriodNs);
    return cam.poll(frame);
  }
  if (next_ns_ == INT64_MIN) next_ns_ = wall_.nowNs();
  wall_.sleepUntilNs(next_ns_);
  next_ns_ += cfg::kFramePeriodNs;
  return pollFrame(cam, frame, wall_, wall_.nowNs() + 100'000'000, 1'000'000, false);
}

void FramePacer::keepRecordedPace(int64_t t_capture_ns) {
  if (!have_t0_) {
    have_t0_ = true;
    t0_rec_ = t_capture_ns;
    t0_wall_ = wall_.nowNs();
    return;
  }
  wall_.sleepUntilNs(t0_wall_ + (t_capture_ns - t0_rec_));
}

int SimRig::start(Args& a, uint32_t seed, FramePacer& pacer, rt::PipelineParams& p) {
  drv::sim::SimConfig sc;
  sc.seed = seed;
  cam = std::make_unique<drv::sim::SimTofCamera>(sc, pacer.cameraClock());
  frame = std::make_unique<hal::TofFrame>();
  if (frame->reserve(cam->info().width, cam->info().height) != fw::Status::Ok)
    return a.fail("no memory for a frame"), 1;
  p.camera_to_display = cam->cameraToDisplay();
  fw::ErrorText why;
  if (rt::validate(p, &why) != fw::Status::Ok) return a.fail("%s", why.text), 2;
  pipeline = std::make_unique<rt::Pipeline>(p, pacer.wall());
  if (pipeline->reserveFor(cam->info().width, cam->info().height) != fw::Status::Ok)
    return a.fail("no memory for the pipeline"), 1;
  return 0;
}

}  // namespace cli
