// hal::TofCamera over the USB ToF module: libusb link + the streaming state machine + the I/O thread.
//
//   open()        libusb up, ring reserved, first connect attempt (Ok, or the attempt's Status; the I/O
//                 thread keeps retrying with backoff once startStream() runs)
//   startStream() starts the I/O thread (it owns every libusb call from then on)
//   poll()        the RT side: newest valid frame, never blocks, no allocation
//   stopStream()  stops the I/O thread; its last step ends within pump_timeout_ms, then a bounded cancel
//   close()       releases the device
#pragma once

#include <atomic>
#include <memory>
#include <thread>

#include "drivers/usb_tof/libusb_link.hpp"
#include "drivers/usb_tof/tof_streamer.hpp"
#include "hal/clock.hpp"
#include "hal/tof_camera.hpp"

namespace drv::usbtof {

class UsbTofCamera final : public hal::TofCamera {
 public:
  //! `clock` must outlive the camera. Allocates the ring and the frame slots.
  UsbTofCamera(const StreamerConfig& config, const LibusbLinkParams& link_params, hal::Clock& clock);
  ~UsbTofCamera() override;

  fw::Status open() override;
  void close() override;
  fw::Status startStream() override;
  void stopStream() override;
  hal::TofDeviceInfo info() const override { return streamer_.info(); }
  fw::Status poll(hal::TofFrame& out) override { return streamer_.poll(out); }

  CounterSnapshot counters() const { return streamer_.counters().snapshot(); }
  LinkState state() const { return streamer_.state(); }
  bool hotplugSupported() const { return link_.hotplugSupported(); }
  //! libusb_submit_transfer calls so far (read after stopStream() for an exact figure).
  uint64_t submits() const { return link_.submits(); }

  //! Called by the I/O thread on every pass of its loop (each pass is bounded by the pump and control
  //! timeouts, also while reconnecting): the thread's health heartbeat. Set before startStream().
  void setHeartbeat(void (*fn)(void* ctx), void* ctx) {
    heartbeat_ = fn;
    heartbeat_ctx_ = ctx;
  }

 private:
  void run();
  void (*heartbeat_)(void* ctx) = nullptr;
  void* heartbeat_ctx_ = nullptr;

  LibusbLink link_;
  TofStreamer streamer_;
  bool opened_ = false;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace drv::usbtof
