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

// The command's options: the driver and its camera's settings, the pipeline's parameters, the run's bounds.
struct TofOptions {
  rt::PipelineParams p;
  drv::usbtof::StreamerConfig sc;
  CommonOptions opt;
  uint32_t timeout_s = 30, integration = sc.integration_us, modulation = sc.modulation_100khz,
           period = sc.frame_period_ms, stall_ms = 500;
  const char* driver = "usb";
  drv::uvc::UvcDepthConfig uc;
  kinect2::CameraConfig kc;
  bool vid_set = false, pid_set = false;
  bool uvc() const { return !std::strcmp(driver, "uvc"); }
  bool kinect() const { return !std::strcmp(driver, "kinect2"); }
};

// One of tof's own options at `o` (see kUsage): 1 consumed, 0 not one of them, -1 a bad value (reported).
int parseTofOption(Args& a, const char* o, TofOptions& t) {
  drv::usbtof::StreamerConfig& sc = t.sc;
  drv::uvc::UvcDepthConfig& uc = t.uc;
  bool ok = true;
  if (!std::strcmp(o, "--driver")) {
    ok = a.str(o, t.driver);
    if (ok && std::strcmp(t.driver, "usb") && std::strcmp(t.driver, "uvc") && std::strcmp(t.driver, "kinect2"))
      ok = a.fail("--driver: '%s' is not usb, uvc or kinect2", t.driver);
  } else if (!std::strcmp(o, "--vid")) ok = parseHex16(a, o, sc.vid), t.vid_set = true;
  else if (!std::strcmp(o, "--pid")) ok = parseHex16(a, o, sc.pid), t.pid_set = true;
  else if (!std::strcmp(o, "--width")) ok = a.u32(o, uc.width, 16, 8192);
  else if (!std::strcmp(o, "--height")) ok = a.u32(o, uc.height, 16, 8192);
  else if (!std::strcmp(o, "--fps")) ok = a.u32(o, uc.fps, 1, 1000);
  else if (!std::strcmp(o, "--depth-unit-mm")) ok = a.f32(o, uc.depth_unit_mm, 0.001f, 100.0f);
  else if (!std::strcmp(o, "--fx")) ok = a.f32(o, uc.intrinsics.fx, 1.0f, 1e5f);
  else if (!std::strcmp(o, "--fy")) ok = a.f32(o, uc.intrinsics.fy, 1.0f, 1e5f);
  else if (!std::strcmp(o, "--cx")) ok = a.f32(o, uc.intrinsics.cx, 0.0f, 8192.0f);
  else if (!std::strcmp(o, "--cy")) ok = a.f32(o, uc.intrinsics.cy, 0.0f, 8192.0f);
  else if (!std::strcmp(o, "--decimate")) t.kc.decimate = true;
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
  } else if (!std::strcmp(o, "--timeout")) ok = a.u32(o, t.timeout_s, 1, 86'400);
  else if (!std::strcmp(o, "--integration"))
    ok = a.u32(o, t.integration, drv::usbtof::kIntegrationUsMin, drv::usbtof::kIntegrationUsMax);
  else if (!std::strcmp(o, "--modulation"))
    ok = a.u32(o, t.modulation, drv::usbtof::kModulation100kHzMin, drv::usbtof::kModulation100kHzMax);
  else if (!std::strcmp(o, "--period"))
    ok = a.u32(o, t.period, drv::usbtof::kFramePeriodMsMin, drv::usbtof::kFramePeriodMsMax);
  else if (!std::strcmp(o, "--stall-ms")) ok = a.u32(o, t.stall_ms, 10, 60'000);
  else return 0;
  return ok ? 1 : -1;
}

// The options, then the chosen driver's settings checked. Returns -1 to go on, else the exit status (help,
// or a usage error already reported).
int parseTofOptions(Args& a, TofOptions& t) {
  t.opt.accepts = CommonOptions::kFrames | CommonOptions::kQuiet;
  t.opt.frames = 100;
  const int prc = parseOptions(a, t.opt, &t.p, kUsage, [&](const char* o) { return parseTofOption(a, o, t); });
  if (prc >= 0) return prc;
  drv::usbtof::StreamerConfig& sc = t.sc;
  drv::uvc::UvcDepthConfig& uc = t.uc;
  kinect2::CameraConfig& kc = t.kc;
  sc.integration_us = static_cast<uint16_t>(t.integration);
  sc.modulation_100khz = static_cast<uint16_t>(t.modulation);
  sc.frame_period_ms = static_cast<uint16_t>(t.period);
  sc.stall_timeout_ns = int64_t{t.stall_ms} * 1'000'000;
  if (t.kinect()) {
    if (t.vid_set || t.pid_set) return a.fail("--driver kinect2 finds the sensor by its own ids: no --vid/--pid"), 2;
    if (std::strlen(sc.serial) >= sizeof kc.serial)
      return a.fail("--serial: longer than %zu characters", sizeof kc.serial - 1), 2;
    std::snprintf(kc.serial, sizeof kc.serial, "%s", sc.serial);
    kc.stall_timeout_ns = sc.stall_timeout_ns;
    if (kinect2::validateConfig(kc) != fw::Status::Ok) return a.fail("Kinect v2 settings out of range"), 2;
  } else if (t.uvc()) {
    uc.vid = t.vid_set ? sc.vid : drv::uvc::kIntelVid;
    uc.pid = t.pid_set ? sc.pid : drv::uvc::kSr305Pid;
    std::snprintf(uc.serial, sizeof uc.serial, "%s", sc.serial);
    uc.stall_timeout_ns = sc.stall_timeout_ns;
    fw::ErrorText why;
    if (!(uc.intrinsics.fx > 0) || !(uc.intrinsics.fy > 0))
      return a.fail("--driver uvc needs the depth intrinsics: --fx --fy --cx --cy (CONFIG.md says where to read them)"),
             2;
    if (drv::uvc::validateConfig(uc, &why) != fw::Status::Ok) return a.fail("%s", why.text), 2;
  } else if (drv::usbtof::validateConfig(sc) != fw::Status::Ok) {
    return a.fail("camera configuration out of range"), 2;
  }
  return -1;
}

// What start-up makes: the frame, the chosen driver's camera, the pipeline sized for the frame.
struct TofRig {
  drv::PosixClock clock;
  std::unique_ptr<hal::TofFrame> frame;
  std::unique_ptr<drv::usbtof::UsbTofCamera> usb;
  drv::v4l2::SystemIo sys_io;
  std::unique_ptr<drv::uvc::UvcDepthCamera> uvc_cam;
  std::unique_ptr<kinect2::Kinect2Camera> k2;
  hal::TofCamera* cam = nullptr;
  std::unique_ptr<rt::Pipeline> pipeline;
  char id[32] = {};    // the camera as the messages name it
  char rep[512] = {};  // the UVC camera's mode, or the Kinect v2's failed start-up step
};

// Start-up: every large buffer is reserved here, before the first frame; the camera opened (a camera not
// ready yet is retried while streaming) and its stream started. Returns -1 to go on, else the exit status.
int startCamera(Args& a, TofOptions& t, TofRig& rig) {
  const bool uvc = t.uvc(), kinect = t.kinect();
  const drv::usbtof::StreamerConfig& sc = t.sc;
  const drv::uvc::UvcDepthConfig& uc = t.uc;
  const kinect2::CameraConfig& kc = t.kc;
  t.p.camera_to_display = drv::sim::kioskCameraToDisplay();  // the kiosk's camera mounting
  fw::ErrorText why;
  if (rt::validate(t.p, &why) != fw::Status::Ok) return a.fail("%s", why.text), 2;
  rig.frame = std::make_unique<hal::TofFrame>();
  const fw::Status rs =
      uvc      ? rig.frame->reserve(static_cast<uint16_t>(uc.width), static_cast<uint16_t>(uc.height))
      : kinect ? rig.frame->reserve(static_cast<uint16_t>(kc.decimate ? kinect2::kWidth / 2 : kinect2::kWidth),
                                    static_cast<uint16_t>(kc.decimate ? kinect2::kHeight / 2 : kinect2::kHeight))
               : rig.frame->reserve(sc.max_width, sc.max_height);
  if (rs != fw::Status::Ok) return a.fail("no memory for a frame"), 1;
  if (kinect) {
    rig.k2 = std::make_unique<kinect2::Kinect2Camera>(kc, rig.clock);
    rig.cam = rig.k2.get();
  } else if (uvc) {
    rig.uvc_cam = std::make_unique<drv::uvc::UvcDepthCamera>(rig.sys_io, rig.clock, uc);
    rig.cam = rig.uvc_cam.get();
  } else {
    rig.usb = std::make_unique<drv::usbtof::UsbTofCamera>(sc, drv::usbtof::LibusbLinkParams{}, rig.clock);
    rig.cam = rig.usb.get();
  }
  const fw::Status os = rig.cam->open();
  if (rig.uvc_cam) rig.uvc_cam->report(rig.rep, sizeof rig.rep);
  if (rig.k2 && os != fw::Status::Ok && rig.k2->lastFailedStep() != kinect2::StartStep::None)
    std::snprintf(rig.rep, sizeof rig.rep, "start-up step '%s' failed",
                  kinect2::startStepName(rig.k2->lastFailedStep()));
  if (kinect) std::snprintf(rig.id, sizeof rig.id, "Kinect v2 %04x", kinect2::kVendorId);
  else std::snprintf(rig.id, sizeof rig.id, "%04x:%04x", uvc ? uc.vid : sc.vid, uvc ? uc.pid : sc.pid);
  if (os != fw::Status::Ok)
    std::fprintf(stderr, "backreach tof: camera %s not ready (%s%s%s); retrying until --timeout\n", rig.id,
                 fw::statusName(os), rig.rep[0] ? ": " : "", rig.rep);
  else if (rig.uvc_cam) std::fprintf(stderr, "backreach tof: %s\n", rig.rep);
  if (rig.uvc_cam && os == fw::Status::Ok && !rig.uvc_cam->hasInfrared()) {
    std::fprintf(
        stderr,
        "backreach tof: warning: the camera streams no infrared: no amplitude, the amplitude threshold is off\n");
    t.p.amplitude_min = 0;
  }
  rig.pipeline = std::make_unique<rt::Pipeline>(t.p, rig.clock);
  if (rig.pipeline->reserveFor(rig.frame->width, rig.frame->height) != fw::Status::Ok)
    return a.fail("no memory for the pipeline"), 1;
  if (rig.cam->startStream() != fw::Status::Ok) return a.fail("the camera's I/O thread did not start"), 1;
  return -1;
}

// What the stream counted.
struct TofTally {
  StageTimes times;
  uint32_t got = 0, hands = 0, rejected = 0;
  bool announced = false;  // a frame arrived and the camera's identity was printed
  int64_t t_start = 0;
};

// The frames asked for, or as many as arrive within --timeout: each through the pipeline and (unless
// --quiet) written as a JSON line.
void streamFrames(const TofOptions& t, TofRig& rig, Json& j, TofTally& n) {
  hal::TofCamera& cam = *rig.cam;
  n.t_start = rig.clock.nowNs();
  const int64_t deadline = n.t_start + int64_t{t.timeout_s} * 1'000'000'000;
  while (n.got < t.opt.frames && rig.clock.nowNs() < deadline) {
    // Any failure is retried until --timeout: the drivers reconnect on their own.
    if (pollFrame(cam, *rig.frame, rig.clock, deadline, 2'000'000, true) != fw::Status::Ok) break;
    if (!n.announced) {
      const hal::TofDeviceInfo info = cam.info();
      std::fprintf(stderr, "backreach tof: streaming from %s serial %s firmware %s, %ux%u\n", rig.id, info.serial,
                   info.firmware, info.width, info.height);
      n.announced = true;
    }
    ++n.got;
    rt::FrameResult r;
    if (rig.pipeline->processFrame(rig.frame->view(), r) != fw::Status::Ok) {
      ++n.rejected;
      continue;
    }
    if (r.reason != rt::NoHandReason::LearningBackground) n.times.add(r);
    n.hands += r.hand;
    if (!t.opt.quiet) {
      j.beginObject();
      writeFrameHead(j, "seq", r);
      j.endObject();
      j.line();
    }
  }
}

// The camera stopped and closed, then the summary: its JSON line on stdout (the driver's full counters),
// the short counters on stderr.
void reportTof(const TofOptions& t, TofRig& rig, const TofTally& n, Json& j) {
  hal::TofCamera& cam = *rig.cam;
  cam.stopStream();
  const drv::usbtof::CounterSnapshot c = rig.usb ? rig.usb->counters() : drv::usbtof::CounterSnapshot{};
  const drv::uvc::UvcCounters uvcc = rig.uvc_cam ? rig.uvc_cam->counters() : drv::uvc::UvcCounters{};
  const kinect2::CameraCounters kcc = rig.k2 ? rig.k2->counters() : kinect2::CameraCounters{};
  const hal::TofDeviceInfo info = cam.info();
  if (rig.uvc_cam) rig.uvc_cam->report(rig.rep, sizeof rig.rep);
  cam.close();
  j.beginObject();
  j.beginObject("summary");
  j.kv("frames_requested", t.opt.frames);
  j.kv("frames", n.got);
  j.kv("frames_with_hand", n.hands);
  j.kv("pipeline_rejected", n.rejected);
  j.kv("wall_s", double(rig.clock.nowNs() - n.t_start) * 1e-9);
  j.kv("serial", info.serial);
  j.kv("firmware", info.firmware);
  j.kv("driver", t.driver);
  if (rig.usb) {
    j.kv("hotplug", rig.usb->hotplugSupported());
    usbCounters(c).writeJson(j, Counters::kJson, "counters");
  } else if (rig.k2) {
    j.kv("width", uint32_t{info.width});
    j.kv("height", uint32_t{info.height});
    j.kv("state", kinect2::cameraStateName(rig.k2->state()));
    j.kv("hotplug", rig.k2->hotplugActive());
    kinect2Counters(kcc, "", info).writeJson(j, Counters::kJson, "counters");
  } else {
    j.kv("width", uint32_t{info.width});
    j.kv("height", uint32_t{info.height});
    j.kv("mode", rig.rep);
    j.kv("infrared", rig.uvc_cam->hasInfrared());
    uvcCounters(uvcc, "", false).writeJson(j, Counters::kJson, "counters");
  }
  n.times.write(j, "time_us");
  j.endObject();
  j.endObject();
  j.line();
  std::fprintf(stderr, "backreach tof: %u/%u frames; ", n.got, t.opt.frames);
  const Counters summary = rig.k2        ? kinect2Counters(kcc, "", info)
                           : rig.uvc_cam ? uvcCounters(uvcc, "", false)
                                         : usbCounters(c);
  summary.writeText(stderr, Counters::kShort);
  std::fputc('\n', stderr);
}

}  // namespace

int cmdTof(int argc, char** argv) {
  Args a("tof", argc, argv);
  auto t = std::make_unique<TofOptions>();
  if (const int prc = parseTofOptions(a, *t); prc >= 0) return prc;
  auto rig = std::make_unique<TofRig>();
  if (const int src = startCamera(a, *t, *rig); src >= 0) return src;
  Json j(stdout);
  TofTally n;
  streamFrames(*t, *rig, j, n);
  reportTof(*t, *rig, n, j);
  if (n.got < t->opt.frames) {
    std::fprintf(stderr, "backreach tof: %u of the %u frames asked for within --timeout %u s%s\n", n.got, t->opt.frames,
                 t->timeout_s, n.announced ? "" : " (no camera streamed)");
    return 1;
  }
  return 0;
}

}  // namespace cli
