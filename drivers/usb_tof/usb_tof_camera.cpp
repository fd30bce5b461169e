#include "drivers/usb_tof/usb_tof_camera.hpp"

namespace drv::usbtof {

UsbTofCamera::UsbTofCamera(const StreamerConfig& config, const LibusbLinkParams& link_params, hal::Clock& clock)
    : link_(link_params), streamer_(link_, clock, config) {}

UsbTofCamera::~UsbTofCamera() { close(); }

fw::Status UsbTofCamera::open() {
  if (opened_) return fw::Status::Ok;
  FW_TRY(link_.init());
  opened_ = true;
  return streamer_.start();
}

fw::Status UsbTofCamera::startStream() {
  if (!opened_) {
    const fw::Status s = open();
    // Not found yet is fine: the I/O thread keeps trying with backoff.
    if (s != fw::Status::Ok && !opened_) return s;
  }
  if (thread_.joinable()) return fw::Status::Ok;
  stop_.store(false, std::memory_order_relaxed);
  thread_ = std::thread([this] { run(); });
  return fw::Status::Ok;
}

void UsbTofCamera::run() {
  while (!stop_.load(std::memory_order_relaxed)) {
    if (heartbeat_) heartbeat_(heartbeat_ctx_);
    streamer_.step();
  }
}

void UsbTofCamera::stopStream() {
  if (!thread_.joinable()) return;
  stop_.store(true, std::memory_order_relaxed);
  thread_.join();
}

void UsbTofCamera::close() {
  stopStream();
  if (opened_) streamer_.shutdown();
  opened_ = false;
}

}  // namespace drv::usbtof
