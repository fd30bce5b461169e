// The camera drivers' counters as report tables (Counters): each counter named once, for `tof`'s summary,
// `run`'s summary and its progress lines.
#pragma once

#include "drivers/kinect2/kinect2_camera.hpp"
#include "drivers/usb_tof/usb_tof_counters.hpp"
#include "drivers/uvc_depth/uvc_depth_camera.hpp"
#include "firmware/cli/report.hpp"

namespace cli {

Counters usbCounters(const drv::usbtof::CounterSnapshot& c);
//! `state` and `infrared` lead the table (the run's views); `tof` reports them beside it.
Counters uvcCounters(const drv::uvc::UvcCounters& c, const char* state, bool infrared);
//! `state`, the serial and the mode lead the table (the run's views).
Counters kinect2Counters(const kinect2::CameraCounters& c, const char* state, const hal::TofDeviceInfo& info);

}  // namespace cli
