#include "firmware/cli/camera_counters.hpp"

namespace cli {
namespace {
// The views (Counters::View) a counter shows in, spelled short so that each table reads as one.
constexpr uint8_t J = Counters::kJson, R = Counters::kRunJson, T = Counters::kText, P = Counters::kProgress,
                  S = Counters::kShort;
}  // namespace

Counters usbCounters(const drv::usbtof::CounterSnapshot& c) {
  Counters t;
  t.u(J | R | T | P, "frames", "frames %llu", c.frames)
      .u(J | R | T | P | S, "drops", "drops %llu", c.drops)
      .u(J | R | T | P | S, "crc_errors", "crc errors %llu", c.crc_errors)
      .u(J | R | T, "bad_headers", "bad headers %llu", c.bad_headers)
      .u(J | R | T, "partial_frames", "partial %llu", c.partial_frames)
      .u(J | R | T | P | S, "resyncs", "resyncs %llu", c.resyncs)
      .u(J | R, "garbage_bytes", nullptr, c.garbage_bytes)
      .u(J | R | T, "seq_gaps", "sequence gaps %llu", c.seq_gaps)
      .u(J, "seq_stale", nullptr, c.seq_stale)
      .u(J, "transfer_errors", nullptr, c.transfer_errors)
      .u(J | R | T | P | S, "stalls", "stalls %llu", c.stalls)
      .u(J | R | T, "disconnects", "disconnects %llu", c.disconnects)
      .u(J | R | T | P | S, "reconnects", "reconnects %llu", c.reconnects)
      .u(J | R | T, "open_failures", "open failures %llu", c.open_failures)
      .u(J | R | S, "found_by_hotplug", "(hotplug %llu", c.found_by_hotplug, " ")
      .u(J | R | S, "found_by_backoff", "backoff %llu)", c.found_by_backoff)
      .u(J, "hotplug_arrivals", nullptr, c.hotplug_arrivals)
      .u(J, "cancel_timeouts", nullptr, c.cancel_timeouts);
  return t;
}

Counters uvcCounters(const drv::uvc::UvcCounters& c, const char* state, bool infrared) {
  Counters t;
  t.s(R | T, "state", "%s", state)
      .b(R, "infrared", infrared)
      .u(J | R | T, "frames", "frames %llu", c.frames)
      .u(J | R | T | S, "seq_gaps", "sequence gaps %llu", c.seq_gaps)
      .u(J | R | T | S, "error_buffers", "error buffers %llu", c.error_buffers)
      .u(J | R | T | S, "short_buffers", "short buffers %llu", c.short_buffers)
      .u(J | R | T | S, "stalls", "stalls %llu", c.stalls)
      .u(J | R | T | S, "disconnects", "disconnects %llu", c.disconnects)
      .u(J | R | T | S, "reconnects", "reconnects %llu", c.reconnects)
      .u(J | R | T, "open_failures", "open failures %llu", c.open_failures)
      .u(J, "ioctl_errors", nullptr, c.ioctl_errors)
      .u(J, "non_monotonic", nullptr, c.non_monotonic)
      .u(J | R | T, "ir_frames", "infrared %llu", c.ir_frames)
      .u(J | R | T, "ir_unmatched", "(unmatched %llu)", c.ir_unmatched, " ")
      .u(J, "ir_bad_buffers", nullptr, c.ir_bad_buffers);
  return t;
}

Counters kinect2Counters(const kinect2::CameraCounters& c, const char* state, const hal::TofDeviceInfo& info) {
  Counters t;
  t.s(R | T, "state", "%s", state)
      .s(R, "serial", nullptr, info.serial)
      .u(R, "width", nullptr, info.width)
      .u(R, "height", nullptr, info.height)
      .u(J | R | T, "frames", "frames %llu", c.frames)
      .u(J | R | T | S, "incomplete", "incomplete %llu", c.incomplete)
      .u(J | R | T | S, "lost", "lost %llu", c.lost)
      .u(J | R | T | S, "bad_footer", "bad footers %llu", c.bad_footer)
      .u(J | R, "short_subpackets", nullptr, c.short_subpackets)
      .u(J, "overflows", nullptr, c.overflows)
      .u(J | R | T | S, "packet_errors", "packet errors %llu", c.packet_errors)
      .u(J | R, "transfer_errors", nullptr, c.transfer_errors)
      .u(J, "decode_errors", nullptr, c.decode_errors)
      .u(J | R | T | S, "command_timeouts", "command timeouts %llu", c.command_timeouts)
      .u(J, "command_attempts", nullptr, c.command_attempts)
      .u(J | R | T | S, "link_timeouts", "link timeouts %llu", c.link_timeouts)
      .u(J, "link_attempts", nullptr, c.link_attempts)
      .u(J | R, "link_refused", nullptr, c.link_refused)
      .u(J | R | T | S, "stalls", "stalls %llu", c.stalls)
      .u(J | R | T | S, "disconnects", "disconnects %llu", c.disconnects)
      .u(J | R | T | S, "reconnects", "reconnects %llu", c.reconnects)
      .u(J | R | S, "found_by_hotplug", "(hotplug %llu", c.found_by_hotplug, " ")
      .u(J | R | S, "found_by_backoff", "backoff %llu)", c.found_by_backoff)
      .u(J, "hotplug_arrivals", nullptr, c.hotplug_arrivals)
      .u(J | R | T, "open_failures", "open failures %llu", c.open_failures)
      .u(J | R, "foreign_camera", nullptr, c.foreign_camera)
      .u(J, "cancel_timeouts", nullptr, c.cancel_timeouts)
      .u(J, "resubmit_failures", nullptr, c.resubmit_failures)
      .u(J | R, "ring_full", nullptr, c.ring_full)
      .u(J | R, "decode_skipped", nullptr, c.decode_skipped)
      .u(J | R, "decode_cpu_us", nullptr, c.decode_cpu_ns / 1000);
  return t;
}

}  // namespace cli
