// The libusb event handling both libusb drivers (usb_tof, kinect2) run on their I/O threads: one bounded
// pass of libusb's event loop, and the bounded wait for cancelled transfers to come back.
#pragma once

#include <cstdint>

struct libusb_context;

namespace drv::libusb {

//! One pass of libusb's event handling, waiting at most `timeout_ms` for an event; libusb's return code.
int handleEventsFor(libusb_context* ctx, uint32_t timeout_ms);

//! Handles events until `*in_flight` is 0 (the callbacks decrement it) or `bound_ms` has passed, in waits
//! of at most 10 ms. True when every transfer came back.
bool drainTransfers(libusb_context* ctx, const uint32_t* in_flight, uint32_t bound_ms);

}  // namespace drv::libusb
