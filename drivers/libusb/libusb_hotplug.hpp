// libusb hotplug arrivals for the libusb drivers (usb_tof, kinect2): a replugged device is found at once
// instead of at the next tick of the reconnect backoff. Where libusb has no hotplug support
// (LIBUSB_CAP_HAS_HOTPLUG false), or registration fails, start() reports it and takeArrival() stays false:
// the driver's capped backoff remains the way back.
//
// Threads: start(), stop() and takeArrival() on the driver's I/O thread (the callback runs inside libusb's
// event handling there, from takeArrival() or the driver's own event passes).
#pragma once

#include <cstdint>

struct libusb_context;

namespace drv::libusb {

class HotplugWatch {
 public:
  static constexpr int kMaxProducts = 4;
  HotplugWatch() = default;
  ~HotplugWatch() { stop(); }
  HotplugWatch(const HotplugWatch&) = delete;
  HotplugWatch& operator=(const HotplugWatch&) = delete;

  //! Registers an arrival callback for `vid` and each of `pids` (at most kMaxProducts; none: any product).
  //! False when hotplug is not supported or a registration failed (nothing stays registered then).
  bool start(libusb_context* ctx, uint16_t vid, const uint16_t* pids, int npids);
  void stop();
  bool active() const { return ctx_ != nullptr; }

  //! True (once) when a matching device arrived since the last call. Gives libusb a non-blocking turn of
  //! event handling first (the callbacks are delivered there).
  bool takeArrival();
  //! Arrivals seen so far.
  uint64_t arrivals() const { return arrivals_; }

 private:
  libusb_context* ctx_ = nullptr;
  int handles_[kMaxProducts] = {};
  int nhandles_ = 0;
  bool pending_ = false;
  uint64_t arrivals_ = 0;
};

}  // namespace drv::libusb
