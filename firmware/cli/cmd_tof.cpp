// backreach tof: opens the USB ToF module (libusb, drivers/usb_tof), with --driver uvc a UVC depth camera
// (Z16 over V4L2, drivers/uvc_depth) by VID/PID and optional serial, or with --driver kinect2 a Kinect v2
// (libusb, drivers/kinect2) by optional serial; streams N frames through the detection
// pipeline and prints one JSON line per frame, then the driver's counters (frames, drops, CRC errors or
// rejected buffers, sequence gaps, reconnects, stalls...) in a summary line. For bring-up and for a
// maintainer checking a camera in the field; the firmware run uses the same drivers.
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "drivers/kinect2/kinect2_camera.hpp"
#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_scene.hpp"
#include "drivers/usb_tof/usb_tof_camera.hpp"
#include "drivers/uvc_depth/uvc_depth_camera.hpp"
#include "drivers/v4l2/v4l2_io.hpp"
#include "firmware/cli/camera_counters.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/cli/pacing.hpp"
#include "firmware/cli/report.hpp"
#include "rt_pipeline/pipeline.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach tof [options]\n"
    "  --driver D       usb (the USB ToF module, default), uvc (a UVC depth camera: RealSense D4xx, SR30x...)\n"
    "                   or kinect2 (a Kinect v2, 045e:02c4/02d8/02d9; --vid/--pid do not apply)\n"
    "  --vid V          USB vendor id, hex (default 1209; uvc: 8086)\n"
    "  --pid P          USB product id, hex (default b7c0; uvc: 0b48, the SR305)\n"
    "  --serial S       only the camera with this serial number (default: the first one found)\n"
    "  --frames N       frames to stream (default 100)\n"
    "  --timeout S      give up after S seconds without the N frames (default 30)\n"
    "  --integration U  integration time, microseconds (50..4000, default 1000)\n"
    "  --modulation M   modulation frequency, 100 kHz units (50..400, default 300)\n"
    "  --period MS      frame period, milliseconds (10..1000, default 45)\n"
    "  --stall-ms MS    no valid frame this long: reset and reopen (default 500)\n"
    "  --quiet          no per-frame lines, only the summary\n"
    "  uvc only:\n"
    "  --width W --height H --fps F   wanted mode (default 640x480@30; the nearest supported one is used)\n"
    "  --depth-unit-mm U  one Z16 count in mm (default 0.125: SR30x; RealSense D4xx: 1)\n"
    "  --fx F --fy F --cx C --cy C    the depth stream's intrinsics at that mode (required)\n"
    "  --no-infrared    do not use the infrared stream as amplitude\n"
    "  --sysfs DIR      look for the camera under DIR instead of /sys (tests)\n"
    "  kinect2 only:\n"
    "  --decimate       decode every second row and column (256x212 instead of 512x424)\n";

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

}  // namespace

int cmdTof(int argc, char** argv) {
  Args a("tof", argc, argv);
  rt::PipelineParams p;
  drv::usbtof::StreamerConfig sc;
  CommonOptions opt;
  opt.accepts = CommonOptions::kFrames | CommonOptions::kQuiet;
  opt.frames = 100;
  uint32_t timeout_s = 30, integration = sc.integration_us, modulation = sc.modulation_100khz,
           period = sc.frame_period_ms, stall_ms = 500;
  const char* driver = "usb";
  drv::uvc::UvcDepthConfig uc;
  kinect2::CameraConfig kc;
  bool vid_set = false, pid_set = false;
  const int prc = parseOptions(a, opt, &p, kUsage, [&](const char* o) {
    bool ok = true;
    if (!std::strcmp(o, "--driver")) {
      ok = a.str(o, driver);
      if (ok && std::strcmp(driver, "usb") && std::strcmp(driver, "uvc") && std::strcmp(driver, "kinect2"))
        ok = a.fail("--driver: '%s' is not usb, uvc or kinect2", driver);
    } else if (!std::strcmp(o, "--vid")) ok = parseHex16(a, o, sc.vid), vid_set = true;
    else if (!std::strcmp(o, "--pid")) ok = parseHex16(a, o, sc.pid), pid_set = true;
    else if (!std::strcmp(o, "--width")) ok = a.u32(o, uc.width, 16, 8192);
    else if (!std::strcmp(o, "--height")) ok = a.u32(o, uc.height, 16, 8192);
    else if (!std::strcmp(o, "--fps")) ok = a.u32(o, uc.fps, 1, 1000);
    else if (!std::strcmp(o, "--depth-unit-mm")) ok = a.f32(o, uc.depth_unit_mm, 0.001f, 100.0f);
    else if (!std::strcmp(o, "--fx")) ok = a.f32(o, uc.intrinsics.fx, 1.0f, 1e5f);
    else if (!std::strcmp(o, "--fy")) ok = a.f32(o, uc.intrinsics.fy, 1.0f, 1e5f);
    else if (!std::strcmp(o, "--cx")) ok = a.f32(o, uc.intrinsics.cx, 0.0f, 8192.0f);
    else if (!std::strcmp(o, "--cy")) ok = a.f32(o, uc.intrinsics.cy, 0.0f, 8192.0f);
    else if (!std::strcmp(o, "--decimate")) kc.decimate = true;
    else if (!std::strcmp(o, "--no-infrared")) uc.infrared = drv::uvc::Infrared::Off;
    else if (!std::strcmp(o, "--sysfs")) {
      const char* d = nullptr;
      ok = a.str(o, d);
      if (ok && std::strlen(d) >= sizeof uc.sysfs_root) ok = a.fail("--sysfs: path too long");
      if (ok) std::snprintf(uc.sysfs_root, sizeof uc.sysfs_root, "%s", d);
    } else if (!std::strcmp(o, "--serial")) {
      const char* sn = nullptr;
      ok = a.str(o, sn);
      if (ok && std::strlen(sn) >= sizeof sc.serial)
        ok = a.fail("--serial: longer than %zu characters", sizeof sc.serial - 1);
      if (ok) std::snprintf(sc.serial, sizeof sc.serial, "%s", sn);
    } else if (!std::strcmp(o, "--timeout")) ok = a.u32(o, timeout_s, 1, 86'400);
    else if (!std::strcmp(o, "--integration"))
      ok = a.u32(o, integration, drv::usbtof::kIntegrationUsMin, drv::usbtof::kIntegrationUsMax);
    else if (!std::strcmp(o, "--modulation"))
      ok = a.u32(o, modulation, drv::usbtof::kModulation100kHzMin, drv::usbtof::kModulation100kHzMax);
    else if (!std::strcmp(o, "--period"))
      ok = a.u32(o, period, drv::usbtof::kFramePeriodMsMin, drv::usbtof::kFramePeriodMsMax);
    else if (!std::strcmp(o, "--stall-ms")) ok = a.u32(o, stall_ms, 10, 60'000);
    else return 0;
    return ok ? 1 : -1;
  });
  if (prc >= 0) return prc;
  const uint32_t frames = opt.frames;
  const bool quiet = opt.quiet;
  sc.integration_us = static_cast<uint16_t>(integration);
  sc.modulation_100khz = static_cast<uint16_t>(modulation);
  sc.frame_period_ms = static_cast<uint16_t>(period);
  sc.stall_timeout_ns = int64_t{stall_ms} * 1'000'000;
  const bool uvc = !std::strcmp(driver, "uvc");
  const bool kinect = !std::strcmp(driver, "kinect2");
  if (kinect) {
    if (vid_set || pid_set) return a.fail("--driver kinect2 finds the sensor by its own ids: no --vid/--pid"), 2;
    if (std::strlen(sc.serial) >= sizeof kc.serial) return a.fail("--serial: longer than %zu characters", sizeof kc.serial - 1), 2;
    std::snprintf(kc.serial, sizeof kc.serial, "%s", sc.serial);
    kc.stall_timeout_ns = sc.stall_timeout_ns;
    if (kinect2::validateConfig(kc) != fw::Status::Ok) return a.fail("Kinect v2 settings out of range"), 2;
  } else if (uvc) {
    uc.vid = vid_set ? sc.vid : drv::uvc::kIntelVid;
    uc.pid = pid_set ? sc.pid : drv::uvc::kSr305Pid;
    std::snprintf(uc.serial, sizeof uc.serial, "%s", sc.serial);
    uc.stall_timeout_ns = sc.stall_timeout_ns;
    fw::ErrorText why;
    if (!(uc.intrinsics.fx > 0) || !(uc.intrinsics.fy > 0))
      return a.fail("--driver uvc needs the depth intrinsics: --fx --fy --cx --cy (CONFIG.md says where to read them)"), 2;
    if (drv::uvc::validateConfig(uc, &why) != fw::Status::Ok) return a.fail("%s", why.text), 2;
  } else if (drv::usbtof::validateConfig(sc) != fw::Status::Ok) {
    return a.fail("camera configuration out of range"), 2;
  }

  // Start-up: every large buffer is reserved here, before the first frame.
  drv::PosixClock clock;
  p.camera_to_display = drv::sim::kioskCameraToDisplay();  // the kiosk's camera mounting
  fw::ErrorText why;
  if (rt::validate(p, &why) != fw::Status::Ok) return a.fail("%s", why.text), 2;
  auto frame = std::make_unique<hal::TofFrame>();
  const fw::Status rs =
      uvc ? frame->reserve(static_cast<uint16_t>(uc.width), static_cast<uint16_t>(uc.height))
      : kinect ? frame->reserve(static_cast<uint16_t>(kc.decimate ? kinect2::kWidth / 2 : kinect2::kWidth),
                                static_cast<uint16_t>(kc.decimate ? kinect2::kHeight / 2 : kinect2::kHeight))
               : frame->reserve(sc.max_width, sc.max_height);
  if (rs != fw::Status::Ok) return a.fail("no memory for a frame"), 1;
  std::unique_ptr<drv::usbtof::UsbTofCamera> usb;
  drv::v4l2::SystemIo sys_io;
  std::unique_ptr<drv::uvc::UvcDepthCamera> uvc_cam;
  std::unique_ptr<kinect2::Kinect2Camera> k2;
  hal::TofCamera* cam = nullptr;
  if (kinect) {
    k2 = std::make_unique<kinect2::Kinect2Camera>(kc, clock);
    cam = k2.get();
  } else if (uvc) {
    uvc_cam = std::make_unique<drv::uvc::UvcDepthCamera>(sys_io, clock, uc);
    cam = uvc_cam.get();
  } else {
    usb = std::make_unique<drv::usbtof::UsbTofCamera>(sc, drv::usbtof::LibusbLinkParams{}, clock);
    cam = usb.get();
  }
  const fw::Status os = cam->open();
  char rep[512] = {};
  if (uvc_cam) uvc_cam->report(rep, sizeof rep);
  if (k2 && os != fw::Status::Ok && k2->lastFailedStep() != kinect2::StartStep::None)
    std::snprintf(rep, sizeof rep, "start-up step '%s' failed", kinect2::startStepName(k2->lastFailedStep()));
  char id[32];
  if (kinect)
    std::snprintf(id, sizeof id, "Kinect v2 %04x", kinect2::kVendorId);
  else
    std::snprintf(id, sizeof id, "%04x:%04x", uvc ? uc.vid : sc.vid, uvc ? uc.pid : sc.pid);
  if (os != fw::Status::Ok)
    std::fprintf(stderr, "backreach tof: camera %s not ready (%s%s%s); retrying until --timeout\n", id,
                 fw::statusName(os), rep[0] ? ": " : "", rep);
  else if (uvc_cam)
    std::fprintf(stderr, "backreach tof: %s\n", rep);
  if (uvc_cam && os == fw::Status::Ok && !uvc_cam->hasInfrared()) {
    std::fprintf(stderr, "backreach tof: warning: the camera streams no infrared: no amplitude, the amplitude threshold is off\n");
    p.amplitude_min = 0;
  }
  auto pipeline = std::make_unique<rt::Pipeline>(p, clock);
  if (pipeline->reserveFor(frame->width, frame->height) != fw::Status::Ok) return a.fail("no memory for the pipeline"), 1;
  if (cam->startStream() != fw::Status::Ok) return a.fail("the camera's I/O thread did not start"), 1;

  Json j(stdout);
  StageTimes times;
  uint32_t got = 0, hands = 0, rejected = 0;
  const int64_t t_start = clock.nowNs();
  const int64_t deadline = t_start + int64_t{timeout_s} * 1'000'000'000;
  bool announced = false;
  while (got < frames && clock.nowNs() < deadline) {
    // Any failure is retried until --timeout: the drivers reconnect on their own.
    if (pollFrame(*cam, *frame, clock, deadline, 2'000'000, true) != fw::Status::Ok) break;
    if (!announced) {
      const hal::TofDeviceInfo info = cam->info();
      std::fprintf(stderr, "backreach tof: streaming from %s serial %s firmware %s, %ux%u\n", id, info.serial,
                   info.firmware, info.width, info.height);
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
      writeFrameHead(j, "seq", r);
      j.endObject();
      j.line();
    }
  }
  cam->stopStream();
  const drv::usbtof::CounterSnapshot c = usb ? usb->counters() : drv::usbtof::CounterSnapshot{};
  const drv::uvc::UvcCounters uvcc = uvc_cam ? uvc_cam->counters() : drv::uvc::UvcCounters{};
  const kinect2::CameraCounters kcc = k2 ? k2->counters() : kinect2::CameraCounters{};
  const hal::TofDeviceInfo info = cam->info();
  if (uvc_cam) uvc_cam->report(rep, sizeof rep);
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
  j.kv("driver", driver);
  if (usb) {
    j.kv("hotplug", usb->hotplugSupported());
    usbCounters(c).writeJson(j, Counters::kJson, "counters");
  } else if (k2) {
    j.kv("width", uint32_t{info.width});
    j.kv("height", uint32_t{info.height});
    j.kv("state", kinect2::cameraStateName(k2->state()));
    j.kv("hotplug", k2->hotplugActive());
    kinect2Counters(kcc, "", info).writeJson(j, Counters::kJson, "counters");
  } else {
    j.kv("width", uint32_t{info.width});
    j.kv("height", uint32_t{info.height});
    j.kv("mode", rep);
    j.kv("infrared", uvc_cam->hasInfrared());
    uvcCounters(uvcc, "", false).writeJson(j, Counters::kJson, "counters");
  }
  times.write(j, "time_us");
  j.endObject();
  j.endObject();
  j.line();
  std::fprintf(stderr, "backreach tof: %u/%u frames; ", got, frames);
  const Counters summary = k2 ? kinect2Counters(kcc, "", info) : uvc_cam ? uvcCounters(uvcc, "", false) : usbCounters(c);
  summary.writeText(stderr, Counters::kShort);
  std::fputc('\n', stderr);
  if (got < frames) {
    std::fprintf(stderr, "backreach tof: %u of the %u frames asked for within --timeout %u s%s\n", got, frames,
                 timeout_s, announced ? "" : " (no camera streamed)");
    return 1;
  }
  return 0;
}

}  // namespace cli
