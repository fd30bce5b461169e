#include "drivers/sim/sim_stream_camera.hpp"

#include "firmware/config/capacities.hpp"

namespace drv::sim {

SimStreamCamera::SimStreamCamera(const SimConfig& config, hal::Clock& clock)
    : clock_(clock),
      camera_(std::make_unique<SimTofCamera>(config, sim_clock_)),
      slot_(std::make_unique<fw::LatestSlot<hal::TofFrame>>()) {}

SimStreamCamera::~SimStreamCamera() { stopStream(); }

fw::Status SimStreamCamera::reserve() {
  const hal::TofDeviceInfo mode = camera_->info();
  return slot_->forEachBuffer([&](hal::TofFrame& f) { return f.reserve(mode.width, mode.height); });
}

fw::Status SimStreamCamera::startStream() {
  if (running_.load()) return fw::Status::Ok;
  t0_ns_ = clock_.nowNs() + 100'000'000;  // frame 0 is rendered before its capture time
  running_.store(true);
  io_ = std::thread([this] {
    if (setup_) setup_(setup_ctx_);
    ioThread();
  });
  return fw::Status::Ok;
}

void SimStreamCamera::stopStream() {
  running_.store(false);
  if (io_.joinable()) io_.join();
}

void SimStreamCamera::produce(uint64_t i, int64_t t_capture_ns) {
  hal::TofFrame& f = slot_->back();
  camera_->render(static_cast<uint32_t>(i), f, nullptr);
  f.seq = static_cast<uint32_t>(i);
  f.t_capture_ns = t_capture_ns;
}

void SimStreamCamera::ioThread() {
  for (uint64_t i = 0; running_.load(std::memory_order_relaxed); ++i) {
    if (beat_) beat_(beat_ctx_);
    const int64_t t_capture = t0_ns_ + static_cast<int64_t>(i) * cfg::kFramePeriodNs;
    produce(i, t_capture);
    clock_.sleepUntilNs(t_capture);
    slot_->publish();
    handed_over_.fetch_add(1, std::memory_order_relaxed);
  }
}

fw::Status SimStreamCamera::trigger(uint64_t frame, int64_t* handed_over_ns) {
  produce(frame, static_cast<int64_t>(frame) * cfg::kFramePeriodNs);
  slot_->publish();
  handed_over_.fetch_add(1, std::memory_order_relaxed);
  if (handed_over_ns) *handed_over_ns = clock_.nowNs();
  return fw::Status::Ok;
}

fw::Status SimStreamCamera::poll(hal::TofFrame& out) {
  if (!slot_->update()) return fw::Status::NotReady;
  const hal::TofFrame& f = slot_->front();
  if (f.pixels() > out.capacity()) return fw::Status::NoSpace;
  out = f;
  return fw::Status::Ok;
}

}  // namespace drv::sim
