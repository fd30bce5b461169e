#include "rt_pipeline/face/face_service.hpp"

namespace rt::face {

fw::Status FaceService::init(const FaceServiceParams& params) {
  if (!params.cascade || params.frame_timeout_ns <= 0 || params.display_latency_ns < 0) return fw::Status::InvalidArg;
  FW_TRY(tracker_.init(*params.cascade, params.tracker));
  p_ = params;
  head_.configure(params.head);
  return fw::Status::Ok;
}

fw::Status FaceService::step() {
  const fw::Status s = camera_.waitFrame(frame_, p_.frame_timeout_ns);
  const int64_t now = clock_.nowNs();
  if (s != fw::Status::Ok) {
    if (s == fw::Status::Timeout || s == fw::Status::NotReady) {
      timeouts_.fetch_add(1, std::memory_order_relaxed);
    } else {
      camera_errors_.fetch_add(1, std::memory_order_relaxed);
    }
    out_.publish(head_.update(false, {}, now, now + p_.display_latency_ns, p_.calibration.model.ipd_m));
    published_.fetch_add(1, std::memory_order_relaxed);
    return s;
  }
  const int64_t t0 = now;
  frames_.fetch_add(1, std::memory_order_relaxed);
  const GrayView v{frame_.luma.data(), frame_.width, frame_.height, frame_.width};
  const fw::Status ts = tracker_.update(v, &obs_);
  if (ts != fw::Status::Ok) camera_errors_.fetch_add(1, std::memory_order_relaxed);
  if (obs_.full_frame) full_frame_.fetch_add(1, std::memory_order_relaxed);
  bool found = ts == fw::Status::Ok && obs_.found;
  hal::Vec3 head{};
  if (found) {
    HeadCalibration cal = p_.calibration;
    cal.intrinsics = p_.calibration.intrinsics.scaledTo(frame_.width, frame_.height);
    const auto h = headInDisplay(obs_.box, cal);
    found = h.ok();
    if (found) head = h.value();
  }
  if (found) faces_.fetch_add(1, std::memory_order_relaxed);
  const int64_t t_capture = frame_.t_capture_ns;
  out_.publish(head_.update(found, head, t_capture, t_capture + p_.display_latency_ns, p_.calibration.model.ipd_m));
  published_.fetch_add(1, std::memory_order_relaxed);
  const int64_t dt = clock_.nowNs() - t0;
  last_process_ns_.store(dt, std::memory_order_relaxed);
  if (dt > max_process_ns_.load(std::memory_order_relaxed)) max_process_ns_.store(dt, std::memory_order_relaxed);
  last_windows_.store(obs_.stats.windows, std::memory_order_relaxed);
  return fw::Status::Ok;
}

void FaceService::start() {
  if (running_.exchange(true)) return;
  thread_ = std::thread([this] { loop(); });
}

void FaceService::stop() {
  if (!running_.exchange(false)) return;
  if (thread_.joinable()) thread_.join();
}

void FaceService::loop() {
  while (running_.load(std::memory_order_relaxed)) {
    const fw::Status s = step();
    // A gone camera returns at once while it is being re-opened (with its own backoff); do not spin.
    if (s == fw::Status::Disconnected || s == fw::Status::IoError) clock_.sleepUntilNs(clock_.nowNs() + 20'000'000);
  }
}

FaceServiceStats FaceService::stats() const {
  FaceServiceStats s;
  s.frames = frames_.load(std::memory_order_relaxed);
  s.faces = faces_.load(std::memory_order_relaxed);
  s.full_frame = full_frame_.load(std::memory_order_relaxed);
  s.timeouts = timeouts_.load(std::memory_order_relaxed);
  s.camera_errors = camera_errors_.load(std::memory_order_relaxed);
  s.published = published_.load(std::memory_order_relaxed);
  s.last_process_ns = last_process_ns_.load(std::memory_order_relaxed);
  s.max_process_ns = max_process_ns_.load(std::memory_order_relaxed);
  s.last_windows = last_windows_.load(std::memory_order_relaxed);
  return s;
}

}  // namespace rt::face
