#include "drivers/libusb/libusb_hotplug.hpp"

#include <libusb.h>

namespace drv::libusb {

namespace {
int LIBUSB_CALL onHotplug(libusb_context*, libusb_device*, libusb_hotplug_event event, void* user) {
  auto* flag = static_cast<bool*>(user);
  if (event == LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED) *flag = true;
  return 0;  // stay registered
}
}  // namespace

bool HotplugWatch::start(libusb_context* ctx, uint16_t vid, const uint16_t* pids, int npids) {
  stop();
  if (ctx == nullptr || npids < 0 || npids > kMaxProducts || !libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG))
    return false;
  const int n = npids == 0 ? 1 : npids;
  for (int i = 0; i < n; ++i) {
    libusb_hotplug_callback_handle h = 0;
    const int r = libusb_hotplug_register_callback(ctx, LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED, LIBUSB_HOTPLUG_NO_FLAGS,
                                                   vid, npids == 0 ? LIBUSB_HOTPLUG_MATCH_ANY : pids[i],
                                                   LIBUSB_HOTPLUG_MATCH_ANY, &onHotplug, &pending_, &h);
    if (r != LIBUSB_SUCCESS) {
      for (int k = 0; k < nhandles_; ++k) libusb_hotplug_deregister_callback(ctx, handles_[k]);
      nhandles_ = 0;
      return false;
    }
    handles_[nhandles_++] = h;
  }
  ctx_ = ctx;
  pending_ = false;
  return true;
}

void HotplugWatch::stop() {
  if (ctx_ == nullptr) return;
  for (int k = 0; k < nhandles_; ++k) libusb_hotplug_deregister_callback(ctx_, handles_[k]);
  nhandles_ = 0;
  ctx_ = nullptr;
  pending_ = false;
}

bool HotplugWatch::takeArrival() {
  if (ctx_ == nullptr) return false;
  timeval zero{0, 0};
  (void)libusb_handle_events_timeout_completed(ctx_, &zero, nullptr);
  const bool a = pending_;
  pending_ = false;
  if (a) ++arrivals_;
  return a;
}

}  // namespace drv::libusb
