// backreach tof: opens the USB ToF module (libusb, drivers/usb_tof) by VID/PID and optional serial, streams
// N frames through the detection pipeline and prints one JSON line per frame, then the driver's counters
// (frames, drops, CRC errors, resyncs, reconnects, stalls...) in a summary line. For bring-up and for a
// maintainer checking a camera in the field; the firmware run uses the same driver.
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_scene.hpp"
#include "drivers/usb_tof/usb_tof_camera.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/cli/report.hpp"
#include "rt_pipeline/pipeline.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach tof [options]\n"
    "  --vid V          USB vendor id, hex (default 1209)\n"
    "  --pid P          USB product id, hex (default b7c0)\n"
    "  --serial S       only the camera with this serial number (default: the first one found)\n"
    "  --frames N       frames to stream (default 100)\n"
    "  --timeout S      give up after S seconds without the N frames (default 30)\n"
    "  --integration U  integration time, microseconds (50..4000, default 1000)\n"
    "  --modulation M   modulation frequency, 100 kHz units (50..400, default 300)\n"
    "  --period MS      frame period, milliseconds (10..1000, default 45)\n"
    "  --stall-ms MS    no valid frame this long: reset and reopen (default 500)\n"
    "  --quiet          no per-frame lines, only the summary\n";

bool parseHex16(Args& a, const char* opt, uint16_t& out) {
  const char* s = nullptr;
  if (!a.str(opt, s)) return false;
  if (s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) s += 2;
  char* end = nullptr;
  errno = 0;
  const unsigned long v = std::strtoul(s, &end, 16);
  if (errno != 0 || end == s || *end != '\0' || v > 0xffff) return a.fail("%s: '%s' is not a 16-bit hex id", opt, s);
  out = static_cast<uint16_t>(v);
  return true;
}

void writeCounters(Json& j, const drv::usbtof::CounterSnapshot& c) {
  j.beginObject("counters");
  j.kv("frames", c.frames);
  j.kv("drops", c.drops);
  j.kv("crc_errors", c.crc_errors);
  j.kv("bad_headers", c.bad_headers);
  j.kv("partial_frames", c.partial_frames);
  j.kv("resyncs", c.resyncs);
  j.kv("garbage_bytes", c.garbage_bytes);
  j.kv("seq_gaps", c.seq_gaps);
  j.kv("seq_stale", c.seq_stale);
  j.kv("transfer_errors", c.transfer_errors);
  j.kv("disconnects", c.disconnects);
  j.kv("stalls", c.stalls);
  j.kv("open_failures", c.open_failures);
  j.kv("reconnects", c.reconnects);
  j.kv("cancel_timeouts", c.cancel_timeouts);
  j.endObject();
}

}  // namespace

int cmdTof(int argc, char** argv) {
  Args a("tof", argc, argv);
  rt::PipelineParams p;
  drv::usbtof::StreamerConfig sc;
  uint32_t frames = 100, timeout_s = 30, integration = sc.integration_us, modulation = sc.modulation_100khz,
           period = sc.frame_period_ms, stall_ms = 500;
  bool quiet = false;
  while (!a.done()) {
    const char* o = a.next();
    const int pr = parsePipelineOption(a, o, p);
    if (pr < 0) return 2;
    if (pr > 0) continue;
    bool ok = true;
    if (!std::strcmp(o, "--help") || !std::strcmp(o, "-h")) {
      std::fputs(kUsage, stdout);
      std::fputs(kPipelineOptionsHelp, stdout);
      return 0;
    } else if (!std::strcmp(o, "--vid")) ok = parseHex16(a, o, sc.vid);
    else if (!std::strcmp(o, "--pid")) ok = parseHex16(a, o, sc.pid);
    else if (!std::strcmp(o, "--serial")) {
      const char* s = nullptr;
      ok = a.str(o, s);
      if (ok && std::strlen(s) >= sizeof sc.serial)
        ok = a.fail("--serial: longer than %zu characters", sizeof sc.serial - 1);
      if (ok) std::snprintf(sc.serial, sizeof sc.serial, "%s", s);
    } else if (!std::strcmp(o, "--frames")) ok = a.u32(o, frames, 1, 100'000'000);
    else if (!std::strcmp(o, "--timeout")) ok = a.u32(o, timeout_s, 1, 86'400);
    else if (!std::strcmp(o, "--integration"))
      ok = a.u32(o, integration, drv::usbtof::kIntegrationUsMin, drv::usbtof::kIntegrationUsMax);
    else if (!std::strcmp(o, "--modulation"))
      ok = a.u32(o, modulation, drv::usbtof::kModulation100kHzMin, drv::usbtof::kModulation100kHzMax);
    else if (!std::strcmp(o, "--period"))
      ok = a.u32(o, period, drv::usbtof::kFramePeriodMsMin, drv::usbtof::kFramePeriodMsMax);
    else if (!std::strcmp(o, "--stall-ms")) ok = a.u32(o, stall_ms, 10, 60'000);
    else if (!std::strcmp(o, "--quiet")) quiet = true;
    else ok = a.fail("unknown option '%s' (see backreach tof --help)", o);
    if (!ok) return 2;
  }
  sc.integration_us = static_cast<uint16_t>(integration);
  sc.modulation_100khz = static_cast<uint16_t>(modulation);
  sc.frame_period_ms = static_cast<uint16_t>(period);
  sc.stall_timeout_ns = int64_t{stall_ms} * 1'000'000;
  if (drv::usbtof::validateConfig(sc) != fw::Status::Ok) return a.fail("camera configuration out of range"), 2;

  // Start-up: every large buffer is reserved here, before the first frame.
  drv::PosixClock clock;
  p.camera_to_display = drv::sim::kioskCameraToDisplay();  // the kiosk's camera mounting
  const char* why = nullptr;
  if (rt::validate(p, &why) != fw::Status::Ok) return a.fail("%s", why), 2;
  auto pipeline = std::make_unique<rt::Pipeline>(p, clock);
  if (pipeline->reserveFor(sc.max_width, sc.max_height) != fw::Status::Ok) return a.fail("no memory for the pipeline"), 1;
  auto frame = std::make_unique<hal::TofFrame>();
  if (frame->reserve(sc.max_width, sc.max_height) != fw::Status::Ok) return a.fail("no memory for a frame"), 1;
  auto cam = std::make_unique<drv::usbtof::UsbTofCamera>(sc, drv::usbtof::LibusbLinkParams{}, clock);
  const fw::Status os = cam->open();
  if (os != fw::Status::Ok)
    std::fprintf(stderr, "backreach tof: camera %04x:%04x not ready (%s); retrying until --timeout\n", sc.vid, sc.pid,
                 fw::statusName(os));
  if (cam->startStream() != fw::Status::Ok) return a.fail("the camera's I/O thread did not start"), 1;

  Json j(stdout);
  StageTimes times;
  uint32_t got = 0, hands = 0, rejected = 0;
  const int64_t t_start = clock.nowNs();
  const int64_t deadline = t_start + int64_t{timeout_s} * 1'000'000'000;
  bool announced = false;
  while (got < frames && clock.nowNs() < deadline) {
    const fw::Status s = cam->poll(*frame);
    if (s != fw::Status::Ok) {
      clock.sleepUntilNs(clock.nowNs() + 2'000'000);
      continue;
    }
    if (!announced) {
      const hal::TofDeviceInfo info = cam->info();
      std::fprintf(stderr, "backreach tof: streaming from %04x:%04x serial %s firmware %s, %ux%u\n", sc.vid, sc.pid,
                   info.serial, info.firmware, info.width, info.height);
      announced = true;
    }
    ++got;
    rt::FrameResult r;
    if (pipeline->processFrame(frame->view(), r) != fw::Status::Ok) {
      ++rejected;
      continue;
    }
    if (r.reason != rt::NoHandReason::LearningBackground) times.add(r);
    hands += r.hand;
    if (!quiet) {
      j.beginObject();
      j.kv("seq", frame->seq);
      j.kv("t_ms", double(r.t_capture_ns) * 1e-6);
      j.kv("state", rt::trackStateName(r.state));
      if (!r.detected) j.kv("reason", rt::noHandReasonName(r.reason));
      writeCounts(j, r.counts);
      if (r.hand) {
        writeBox(j, "box", r.box);
        writeBox(j, "box_display", r.box_display);
      }
      j.endObject();
      j.line();
    }
  }
  cam->stopStream();
  const drv::usbtof::CounterSnapshot c = cam->counters();
  const hal::TofDeviceInfo info = cam->info();
  cam->close();
  j.beginObject();
  j.beginObject("summary");
  j.kv("frames_requested", frames);
  j.kv("frames", got);
  j.kv("frames_with_hand", hands);
  j.kv("pipeline_rejected", rejected);
  j.kv("wall_s", double(clock.nowNs() - t_start) * 1e-9);
  j.kv("serial", info.serial);
  j.kv("firmware", info.firmware);
  j.kv("hotplug", cam->hotplugSupported());
  writeCounters(j, c);
  times.write(j, "time_us");
  j.endObject();
  j.endObject();
  j.line();
  std::fprintf(stderr,
               "backreach tof: %u/%u frames; drops %llu, crc errors %llu, resyncs %llu, stalls %llu, reconnects %llu\n",
               got, frames, (unsigned long long)c.drops, (unsigned long long)c.crc_errors,
               (unsigned long long)c.resyncs, (unsigned long long)c.stalls, (unsigned long long)c.reconnects);
  return got == frames ? 0 : 1;
}

}  // namespace cli
