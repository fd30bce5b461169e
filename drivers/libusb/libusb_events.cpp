#include "drivers/libusb/libusb_events.hpp"

#include <libusb.h>

#include <ctime>

namespace drv::libusb {

namespace {
int64_t monotonicMs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000 + ts.tv_nsec / 1'000'000;
}
}  // namespace

int handleEventsFor(libusb_context* ctx, uint32_t timeout_ms) {
  timeval tv{static_cast<time_t>(timeout_ms / 1000), static_cast<suseconds_t>((timeout_ms % 1000) * 1000)};
  return libusb_handle_events_timeout_completed(ctx, &tv, nullptr);
}

bool drainTransfers(libusb_context* ctx, const uint32_t* in_flight, uint32_t bound_ms) {
  const int64_t deadline = monotonicMs() + bound_ms;
  while (*in_flight > 0) {
    const int64_t left = deadline - monotonicMs();
    if (left <= 0) break;
    (void)handleEventsFor(ctx, static_cast<uint32_t>(left < 10 ? left : 10));
  }
  return *in_flight == 0;
}

}  // namespace drv::libusb
