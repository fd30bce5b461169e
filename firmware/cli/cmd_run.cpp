// backreach run --board sim: the firmware's frame path on a board, paced at 45 ms (or unpaced), with the
// deadline-miss log, fault injection, progress on stderr, and the per-stage statistics at exit (a table on
// stderr and one JSON object on stdout).
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <thread>
#include <unistd.h>

#include "firmware/boards/config_binding.hpp"
#include "firmware/boards/start_calibration.hpp"
#include "firmware/boards/system.hpp"
#include "firmware/config/config_file.hpp"
#include "firmware/config/last_good.hpp"
#include "firmware/config/start_cause.hpp"
#include "firmware/cli/camera_counters.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/cli/report.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach run [--config FILE] [options]\n"
    "  --config FILE      settings and calibration from a TOML file (firmware/config/CONFIG.md); the options\n"
    "                     below override it. A file that does not load is reported and the run starts on the\n"
    "                     last good configuration (or the packaged, else the built-in defaults)\n"
    "  --state-dir DIR    where the last good configuration is kept (default $BACKREACH_STATE_DIR, else\n"
    "                     /var/lib/backreach when it exists; otherwise none is kept)\n"
    "  --board sim|kiosk  the board to run (default sim: the simulated ToF camera; kiosk: the USB ToF camera)\n"
    "  --tof-driver D     kiosk: usb (the USB ToF module), uvc (a UVC depth camera, [tof.uvc] in the config)\n"
    "                     or kinect2 (a Kinect v2); default: the file's tof.driver, else usb\n"
    "  --serial SN        kiosk: the camera module's serial (default: the first one found)\n"
    "  --uvc-sysfs DIR    kiosk, uvc: look for the camera under DIR instead of /sys (tests)\n"
    "  --frames N         executive frames to run (default 444: 20 s; 0 runs until SIGINT/SIGTERM)\n"
    "  --unpaced          as fast as possible instead of every 45 ms (same results)\n"
    "  --seed S           simulation noise seed (default 1)\n"
    "  --log FILE         deadline-miss log (default backreach-deadline.log); --no-log for none\n"
    "  --no-journal       no aggregated summaries to the journal\n"
    "  --kiosk-serial SN  the kiosk's serial in the log's identity records (default: the device tree's\n"
    "                     serial-number, else /etc/machine-id)\n"
    "  --rt-priority P    SCHED_FIFO priority of the executive (default 50; 0: normal priority)\n"
    "  --no-mlock         do not lock memory\n"
    "  --fault SPEC       inject a fault (repeatable):\n"
    "                       stall:STAGE:MS@FRAME[xN]  stage STAGE takes MS ms longer at executive frame FRAME (N frames)\n"
    "                       drop:N@FRAME              the sensor delivers no frame for N frames from sensor frame FRAME\n"
    "                       delay:MS@FRAME[xN]        sensor frames handed over MS ms late\n"
    "                       hang:THREAD@FRAME         THREAD (executive, tof_io, logger, worker1...) stops its heartbeat\n"
    "                       slow:detect:xF            a board F times slower: the detection spins for (F-1) x its\n"
    "                                                 measured time (paced runs; the point budget then adapts)\n"
    "                       unplug:N@FRAME            the camera is unplugged for N sensor frames (then relearns the background)\n"
    "                       bad:N@FRAME               N damaged sensor frames (torn header, stale time, all invalid, noise)\n"
    "                       face:N@FRAME              the viewer's face is lost for N frames (default viewing position)\n"
    "                     any but hang and slow may end in /EVERY: again every EVERY frames (e.g. unplug:40@2000/9000)\n"
    "  --watchdog DEV     kick a hardware watchdog (e.g. /dev/watchdog; magic close at exit)\n"
    "  --gpio-chip CHIP   heartbeat line 0 and status LED line 1 on CHIP (e.g. /dev/gpiochip0)\n"
    "  (with NOTIFY_SOCKET set, READY=1, STATUS= and WATCHDOG=1 go to the service manager)\n"
    "  --no-physics       no wall of dice\n"
    "  --workers N        threads of the detection (1..8, the executive's included; 0: the board's cores less 2)\n"
    "  --record FILE      record every sensor frame handed over (never blocking the executive)\n"
    "  --record-level L   zstd level of the recorded frames, 0 (stored raw: least CPU) to 9 (default 1)\n"
    "  --blackbox DIR     keep the last 4 s of frames in memory; write them to DIR on a deadline miss or lost tracking\n"
    "  --video FILE.y4m   render the anaglyph scene (headless, 800x480) from the scripted viewer into a video\n"
    "  --snapshots DIR    ... and PNG snapshots every --snapshot-every N frames (default 45)\n"
    "  --contact-sheet F  ... and one PNG of those frames as a 4x3 grid of labelled thumbnails (thinned evenly on\n"
    "                     long runs, so it spans the whole run)\n"
    "  --dubois           Dubois least-squares anaglyph instead of colour masks\n"
    "  --display OUT      none (default), headless (render every scene offscreen, nothing written: soaks) or\n"
    "                     kms (the kiosk's display through DRM/KMS; --drm-device, default /dev/dri/card0)\n"
    "  --webcam DEV       track the viewer's face on a V4L2 webcam (e.g. /dev/video0) instead of the scripted viewer\n"
    "  --quiet            no progress lines\n";

std::atomic<boards::System*> g_board{nullptr};
drv::v4l2::V4l2Io* g_uvc_io = nullptr;  // setRunUvcIo()
void (*g_calibration_target)(void*, int, hal::Vec3) = nullptr;  // setRunCalibrationTarget()
void* g_calibration_target_ctx = nullptr;
std::atomic<int> g_stop_signal{0};  // the signal that ended the run (0: none)
std::atomic<bool> g_stop_requested{false};  // requestRunStop()
std::atomic<uint64_t> g_frames_done{0};      // runFramesDone()
void onSignal(int sig) {
  g_stop_signal.store(sig);
  if (boards::System* b = g_board.load()) b->requestStop();
}

struct Stall {
  char stage[16];
  uint64_t frame;
  int64_t ns;
  uint32_t repeat;
  uint64_t every;
};

// Parses "stall:knn:30@500x3", "drop:5@300", "delay:20@400x10", "unplug:40@2000", "bad:4@900",
// "face:60@300", each with an optional "/EVERY" (again every EVERY frames).
bool parseFault(Args& a, const char* full_spec, boards::BoardConfig& c, Stall* stalls, uint32_t& nstalls) {
  char kind[16] = {}, stage[16] = {};
  double ms = 0;
  unsigned long long frame = 0;
  unsigned rep = 1;
  int used = 0;
  char spec[96];
  if (std::snprintf(spec, sizeof spec, "%s", full_spec) >= static_cast<int>(sizeof spec)) return a.fail("fault too long: '%s'", full_spec);
  unsigned long long every = 0;
  if (char* slash = std::strchr(spec, '/')) {
    char* end = nullptr;
    every = std::strtoull(slash + 1, &end, 10);
    if (!end || *end || every == 0) return a.fail("bad period in '%s' (/EVERY: a frame count)", full_spec);
    *slash = 0;
  }
  if (std::sscanf(spec, "%15[a-z]:%n", kind, &used) != 1) return a.fail("bad fault '%s'", spec);
  const char* rest = spec + used;
  if (!std::strcmp(kind, "stall")) {
    int n = 0;
    if (std::sscanf(rest, "%15[a-z_]:%lf@%llu%n", stage, &ms, &frame, &n) != 3) return a.fail("bad stall fault '%s' (stall:STAGE:MS@FRAME[xN])", spec);
    if (rest[n] == 'x' && std::sscanf(rest + n + 1, "%u", &rep) != 1) return a.fail("bad repeat in '%s'", spec);
    if (ms < 0 || ms > 10'000 || rep == 0 || nstalls >= 8) return a.fail("stall fault out of range (0-10000 ms, at most 8): '%s'", spec);
    Stall& s = stalls[nstalls++];
    std::snprintf(s.stage, sizeof s.stage, "%s", stage);
    s.frame = frame;
    s.ns = static_cast<int64_t>(ms * 1e6);
    s.repeat = rep;
    s.every = every;
    if (every && every < rep) return a.fail("the period must be at least the repeat count: '%s'", full_spec);
    return true;
  }
  if (!std::strcmp(kind, "slow")) {
    // A slower board: the detection's work multiplied (the stage spins for (F - 1) x its measured time).
    double f = 0;
    if (every || std::sscanf(rest, "detect:x%lf", &f) != 1 || !(f >= 1.0 && f <= 64.0))
      return a.fail("bad slow fault '%s' (slow:detect:xF, F 1..64)", full_spec);
    c.detect_slowdown = float(f);
    return true;
  }
  if (!std::strcmp(kind, "hang")) {
    if (every) return a.fail("a hang cannot repeat: '%s'", full_spec);
    char thread[16] = {};
    if (std::sscanf(rest, "%15[a-z_0-9]@%llu", thread, &frame) != 2) return a.fail("bad hang fault '%s' (hang:THREAD@FRAME)", spec);
    if (c.hang_count >= 4) return a.fail("at most 4 hang faults");
    boards::ThreadHang& h = c.hangs[c.hang_count++];
    std::snprintf(h.thread, sizeof h.thread, "%s", thread);
    h.frame = frame;
    return true;
  }
  if (c.sensor_fault_count >= boards::kMaxSensorFaults) return a.fail("at most %u sensor faults", boards::kMaxSensorFaults);
  boards::SensorFault& f = c.sensor_faults[c.sensor_fault_count];
  if (!std::strcmp(kind, "drop")) {
    unsigned n = 0;
    if (std::sscanf(rest, "%u@%llu", &n, &frame) != 2 || n == 0) return a.fail("bad drop fault '%s' (drop:N@FRAME)", spec);
    f = {boards::SensorFault::kDrop, frame, n, 0};
  } else if (!std::strcmp(kind, "delay")) {
    int n = 0;
    if (std::sscanf(rest, "%lf@%llu%n", &ms, &frame, &n) != 2) return a.fail("bad delay fault '%s' (delay:MS@FRAME[xN])", spec);
    if (rest[n] == 'x' && std::sscanf(rest + n + 1, "%u", &rep) != 1) return a.fail("bad repeat in '%s'", spec);
    if (ms < 0 || ms > 10'000 || rep == 0) return a.fail("delay fault out of range: '%s'", spec);
    f = {boards::SensorFault::kDelay, frame, rep, static_cast<int64_t>(ms * 1e6)};
  } else if (!std::strcmp(kind, "unplug") || !std::strcmp(kind, "bad") || !std::strcmp(kind, "face")) {
    unsigned n = 0;
    if (std::sscanf(rest, "%u@%llu", &n, &frame) != 2 || n == 0) return a.fail("bad %s fault '%s' (%s:N@FRAME)", kind, spec, kind);
    const boards::SensorFault::Kind k = kind[0] == 'u' ? boards::SensorFault::kUnplug
                                       : kind[0] == 'b' ? boards::SensorFault::kBad : boards::SensorFault::kFaceLost;
    f = {k, frame, n, 0};
  } else {
    return a.fail("unknown fault kind '%s' (stall, drop, delay, hang, unplug, bad, face)", kind);
  }
  f.every = every;
  if (every && every < f.count) return a.fail("the period must be at least the fault's frame count: '%s'", full_spec);
  ++c.sensor_fault_count;
  return true;
}

void statsRow(const char* name, int64_t budget_ns, const rt::exec::TimeHistogram& h, uint64_t overruns, bool has_budget) {
  char budget[24] = "-", over[24] = "-";
  if (has_budget) {
    std::snprintf(budget, sizeof budget, "%lld", static_cast<long long>(budget_ns / 1000));
    std::snprintf(over, sizeof over, "%llu", static_cast<unsigned long long>(overruns));
  }
  std::fprintf(stderr, "  %-22s %9s %9.0f %9.0f %9.0f %9.0f %9s\n", name, budget, h.minNs() / 1e3, h.quantileNs(0.5) / 1e3,
               h.quantileNs(0.99) / 1e3, h.maxNs() / 1e3, over);
}

// A camera's counters, one line (progress lines and the exit summary): "NAME camera: " and its table's text.
void printCamera(const char* name, const Counters& t, uint8_t view) {
  std::fprintf(stderr, "%s camera: ", name);
  t.writeText(stderr, view);
}

Counters uvcTable(const drv::uvc::UvcDepthCamera& cam) {
  return uvcCounters(cam.counters(), drv::uvc::uvcStateName(cam.state()), cam.hasInfrared());
}

void histJson(Json& j, const char* key, const rt::exec::TimeHistogram& h) {
  j.beginObject(key).kv("min_us", h.minNs() / 1e3).kv("median_us", h.quantileNs(0.5) / 1e3);
  j.kv("p99_us", h.quantileNs(0.99) / 1e3).kv("max_us", h.maxNs() / 1e3).kv("count", h.count()).endObject();
}

// The hash the deadline log's identity records carry: FNV-1a 64 of the effective configuration as
// `backreach config show` would print it (the paths are the file's; they do not change behaviour).
uint64_t configHash(const fw::config::LoadedConfig& file, const boards::BoardConfig& c, uint32_t frames, const char* board_name) {
  auto eff = std::make_unique<fw::config::LoadedConfig>(file);
  eff->board = boards::settingsOf(c);  // the paths stay the file's
  eff->frames = frames;
  eff->paced = c.paced;
  std::snprintf(eff->board_name, sizeof eff->board_name, "%s", board_name);
  char* text = nullptr;
  size_t len = 0;
  FILE* f = open_memstream(&text, &len);
  if (!f) return 0;
  fw::config::writeConfig(*eff, f);
  std::fclose(f);
  uint64_t h = 0xcbf29ce484222325ull;
  for (size_t i = 0; i < len; ++i) h = (h ^ static_cast<uint8_t>(text[i])) * 0x100000001b3ull;
  std::free(text);
  return h;
}

}  // namespace

void setRunUvcIo(drv::v4l2::V4l2Io* io) { g_uvc_io = io; }
void setRunCalibrationTarget(void (*hook)(void* ctx, int index, hal::Vec3 target), void* ctx) {
  g_calibration_target = hook;
  g_calibration_target_ctx = ctx;
}
void requestRunStop() { g_stop_requested.store(true); }
unsigned long long runFramesDone() { return g_frames_done.load(); }

namespace {
// The process's resident memory now and at its peak (VmRSS, VmHWM in /proc/self/status), in KiB; 0 when
// unknown. Read once at exit.
struct Resident {
  uint64_t rss_kb = 0, hwm_kb = 0;
};
Resident residentMemory() {
  Resident r;
  FILE* f = std::fopen("/proc/self/status", "r");
  if (!f) return r;
  char line[256];
  while (std::fgets(line, sizeof line, f)) {
    unsigned long long v = 0;
    if (std::sscanf(line, "VmRSS: %llu kB", &v) == 1) r.rss_kb = v;
    else if (std::sscanf(line, "VmHWM: %llu kB", &v) == 1) r.hwm_kb = v;
  }
  std::fclose(f);
  return r;
}
}  // namespace

int cmdRun(int argc, char** argv) {
  // A configuration file first (wherever --config stands); the other options override it.
  auto file = std::make_unique<fw::config::LoadedConfig>();
  const char* config_path = nullptr;
  const char* state_dir_opt = nullptr;
  for (int i = 0; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--config")) config_path = argv[i + 1];
    if (!std::strcmp(argv[i], "--state-dir")) state_dir_opt = argv[i + 1];
  }
  // A file that does not load starts the last good configuration instead (last_good.hpp); the notice
  // lives as long as the board (STATUS= and the overlay point at it).
  auto startup = std::make_unique<fw::config::StartupConfig>();
  const char* state_dir = fw::config::stateDir(state_dir_opt);
  if (config_path) {
    (void)fw::config::loadForStartup(config_path, state_dir, fw::config::packagedConfig(), *startup);
    *file = startup->config;
    if (startup->source != fw::config::ConfigSource::File) {
      for (uint32_t i = 0; i < startup->n_errors; ++i) std::fprintf(stderr, "%s\n", startup->errors[i].text);
      std::fprintf(stderr, "backreach run: %s: %u error%s (check it with: backreach config check FILE); starting on the %s%s%s\n",
                   config_path, startup->n_errors, startup->n_errors == 1 ? "" : "s",
                   fw::config::configSourceName(startup->source), startup->used_path[0] ? " " : "", startup->used_path);
    }
  } else {
    file->board.pipeline.amplitude_min = fw::config::kSimAmplitudeThreshold;
  }
  Args a("run", argc, argv);
  boards::BoardConfig c = boards::boardConfigOf(*file);  // its paths point into *file, which lives until the run ends
  const char* tof_driver = nullptr;  // --tof-driver: overrides the file's tof.driver
  uint32_t prio = static_cast<uint32_t>(c.rt_priority);
  CommonOptions opt;
  opt.accepts = CommonOptions::kFrames | CommonOptions::kSeed | CommonOptions::kUnpaced | CommonOptions::kQuiet |
                CommonOptions::kBoard | CommonOptions::kConfig;
  opt.frames = file->frames;
  opt.frames_min = 0;
  opt.frames_max = 1'000'000'000;
  opt.seed = static_cast<uint32_t>(c.sim.seed);
  opt.paced = c.paced;
  opt.board = file->board_name;
  Stall stalls[8];
  uint32_t nstalls = 0;
  const int prc = parseOptions(a, opt, &c.pipeline, kUsage, [&](const char* o) {
    bool ok = true;
    const char* v = nullptr;
    if (!std::strcmp(o, "--state-dir")) ok = a.str(o, v);  // read before the file (above)
    // The app's setting (0: the board's cores less I/O and rendering), before the pipeline's --workers.
    else if (!std::strcmp(o, "--workers")) ok = a.u32(o, c.workers, 0, rt::WorkerPool::kMaxWorkers);
    else if (!std::strcmp(o, "--tof-driver")) ok = a.str(o, tof_driver);
    else if (!std::strcmp(o, "--log")) ok = a.str(o, c.log_path);
    else if (!std::strcmp(o, "--no-log")) c.log_path = nullptr;
    else if (!std::strcmp(o, "--no-journal")) c.journal = false;
    else if (!std::strcmp(o, "--kiosk-serial")) ok = a.str(o, c.kiosk_serial);
    else if (!std::strcmp(o, "--rt-priority")) ok = a.u32(o, prio, 0, 99);
    else if (!std::strcmp(o, "--no-mlock")) c.lock_memory = false;
    else if (!std::strcmp(o, "--fault")) ok = a.str(o, v) && parseFault(a, v, c, stalls, nstalls);
    else if (!std::strcmp(o, "--no-physics")) c.physics = false;
    else if (!std::strcmp(o, "--record")) ok = a.str(o, c.record_path);
    else if (!std::strcmp(o, "--record-level")) {
      uint32_t level = 1;
      ok = a.u32(o, level, 0, 9);
      if (ok) c.recorder.level = static_cast<int>(level);
    } else if (!std::strcmp(o, "--uvc-sysfs")) {
      ok = a.str(o, v);
      if (ok && std::strlen(v) >= sizeof c.uvc.sysfs_root) ok = a.fail("--uvc-sysfs: path too long");
      if (ok) std::snprintf(c.uvc.sysfs_root, sizeof c.uvc.sysfs_root, "%s", v);
    } else if (!std::strcmp(o, "--blackbox")) ok = a.str(o, c.blackbox_dir);
    else if (!std::strcmp(o, "--video")) ok = a.str(o, c.video_path);
    else if (!std::strcmp(o, "--snapshots")) ok = a.str(o, c.snapshot_dir);
    else if (!std::strcmp(o, "--snapshot-every")) ok = a.u32(o, c.snapshot_every, 1, 100000);
    else if (!std::strcmp(o, "--dubois")) c.render.anaglyph = render::AnaglyphMode::Dubois;
    else if (!std::strcmp(o, "--display")) {
      ok = a.str(o, v);
      if (ok && !std::strcmp(v, "none")) c.display = boards::DisplayOutput::None;
      else if (ok && !std::strcmp(v, "headless")) c.display = boards::DisplayOutput::Headless;
      else if (ok && !std::strcmp(v, "kms")) c.display = boards::DisplayOutput::Kms;
      else if (ok) ok = a.fail("unknown display '%s' (none, headless, kms)", v);
    } else if (!std::strcmp(o, "--drm-device")) ok = a.str(o, c.kms.device);
    else if (!std::strcmp(o, "--webcam")) ok = a.str(o, c.webcam_device);
    else if (!std::strcmp(o, "--contact-sheet")) ok = a.str(o, c.contact_sheet_path);
    else if (!std::strcmp(o, "--serial")) {
      ok = a.str(o, v);
      if (ok) std::snprintf(c.usb.serial, sizeof c.usb.serial, "%s", v);
      if (ok) std::snprintf(c.kinect2.serial, sizeof c.kinect2.serial, "%s", v);
    } else if (!std::strcmp(o, "--watchdog")) ok = a.str(o, c.watchdog_device);
    else if (!std::strcmp(o, "--gpio-chip")) ok = a.str(o, c.gpio_chip);
    else return 0;
    return ok ? 1 : -1;
  });
  if (prc >= 0) return prc;
  const char* board_name = opt.board;
  const uint32_t frames = opt.frames;
  const bool quiet = opt.quiet;
  c.paced = opt.paced;
  if (tof_driver && std::strcmp(tof_driver, "usb") && std::strcmp(tof_driver, "uvc") && std::strcmp(tof_driver, "kinect2")) {
    std::fprintf(stderr, "backreach run: unknown ToF driver '%s' (usb, uvc, kinect2)\n", tof_driver);
    return 2;
  }
  if (!std::strcmp(board_name, "kiosk")) {
    using Tof = boards::BoardConfig::Tof;
    if (tof_driver)
      c.tof = !std::strcmp(tof_driver, "uvc") ? Tof::Uvc : !std::strcmp(tof_driver, "kinect2") ? Tof::Kinect2 : Tof::Usb;
    else if (c.tof == Tof::Sim)
      c.tof = Tof::Usb;  // the file named the sim board: the kiosk's default camera
  } else if (!std::strcmp(board_name, "sim")) {
    c.tof = boards::BoardConfig::Tof::Sim;
  } else {
    std::fprintf(stderr, "backreach run: unknown board '%s' (sim, kiosk)\n", board_name);
    return 2;
  }
  c.sim.seed = opt.seed;
  c.rt_priority = static_cast<int>(prio);
  if (g_uvc_io) c.uvc_io = g_uvc_io;
  c.calibration_target = g_calibration_target;
  c.calibration_target_ctx = g_calibration_target_ctx;
  c.config_hash = configHash(*file, c, frames, board_name);
  if (startup->notice[0]) c.status_notice = c.render.notice = startup->notice;

  auto b = std::make_unique<boards::System>();
  fw::ErrorText what;
  const fw::Status st = b->init(c, &what);
  if (st != fw::Status::Ok) {
    std::fprintf(stderr, "backreach run: %s (%s); nothing started\n", what.text, fw::statusName(st));
    return 1;
  }
  // [calibration] on_start: the installer's calibration on the board's camera before the game (the game
  // keeps the configured pose).
  (void)b->startupCalibration(*file, c, config_path);
  if (config_path && startup->source == fw::config::ConfigSource::File && state_dir) {
    fw::ErrorText why;
    if (fw::config::saveLastGood(config_path, state_dir, &why) != fw::Status::Ok)
      std::fprintf(stderr, "backreach run: warning: the last good configuration is not kept: %s\n", why.text);
  }
  // Why this start (the previous run's end, the hardware watchdogs' boot status): one line for the journal.
  {
    fw::config::StartCause cause;
    if (fw::config::recordStart(state_dir, static_cast<uint32_t>(getpid()), cause) != fw::Status::Ok)
      std::fprintf(stderr, "backreach run: warning: the run state is not recorded in %s\n", state_dir);
    std::fprintf(stderr, "backreach run: %s\n", cause.text);
  }
  for (uint32_t i = 0; i < nstalls; ++i)
    if (b->injectStall(stalls[i].stage, stalls[i].frame, stalls[i].ns, stalls[i].repeat, stalls[i].every) != fw::Status::Ok) {
      std::fprintf(stderr, "backreach run: unknown stage '%s' in a stall fault; stages:", stalls[i].stage);
      for (uint32_t s = 0; s < b->executive().stageCount(); ++s) std::fprintf(stderr, " %s", b->executive().stageName(uint8_t(s)));
      std::fputc('\n', stderr);
      return 2;
    }

  g_board.store(b.get());
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  g_stop_requested.store(false);  // one left from before this run is not for it
  timespec w0{}, w1{};
  clock_gettime(CLOCK_MONOTONIC, &w0);
  if (!quiet)
    std::fprintf(stderr, "backreach run: board %s%s%s, %u frames %s, deadline log %s\n", board_name,
                 config_path ? ", configuration " : "", config_path ? config_path : "", frames,
                 c.paced ? "paced at 45 ms" : "unpaced", c.log_path ? c.log_path : "(none)");
  // Progress while it runs (the board runs its own threads; this thread only watches).
  std::atomic<bool> finished{false};
  fw::Status run_status = fw::Status::Ok;
  std::thread runner([&] {
    run_status = b->run(frames);
    finished.store(true);
  });
  uint64_t last_shown = 0;
  bool rt_reported = false;
  timespec last{};
  clock_gettime(CLOCK_MONOTONIC, &last);
  for (;;) {
    timespec ts{0, 100'000'000};
    nanosleep(&ts, nullptr);
    if (g_stop_requested.exchange(false)) b->requestStop();
    const uint64_t done = b->framesDone();
    g_frames_done.store(done);
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    // Every 2 s on a fixed-length run; once a minute on an endless one (a service: stderr is the journal).
    if (!quiet && now.tv_sec - last.tv_sec >= (frames ? 2 : 60) && done != last_shown) {
      std::fprintf(stderr, "  frame %llu/%u, hand in %llu", static_cast<unsigned long long>(done), frames,
                   static_cast<unsigned long long>(b->handFrames()));
      if (const drv::uvc::UvcDepthCamera* cam = b->uvcCamera()) {
        std::fputs("; ", stderr);
        printCamera("uvc", uvcTable(*cam), Counters::kText);
      }
      if (const kinect2::Kinect2Camera* cam = b->kinect2Camera()) {
        std::fputs("; ", stderr);
        const hal::TofDeviceInfo info = cam->info();
        printCamera("kinect2", kinect2Counters(cam->counters(), kinect2::cameraStateName(cam->state()), info), Counters::kText);
      }
      if (c.tof == boards::BoardConfig::Tof::Usb) {
        std::fputs("; ", stderr);
        printCamera("usb", usbCounters(b->usbCounters()), Counters::kProgress);
      }
      std::fputc('\n', stderr);
      last_shown = done;
      last = now;
    }
    if (!rt_reported && done > 0) {
      char d[256];
      rt::exec::describe(b->realtime(), d, sizeof d);
      std::fprintf(stderr, "backreach run: executive thread: %s\n", d);
      rt_reported = true;
    }
    if (finished.load()) break;
  }
  runner.join();
  g_board.store(nullptr);
  g_frames_done.store(0);
  if (fw::config::recordCleanStop(state_dir) != fw::Status::Ok)
    std::fprintf(stderr, "backreach run: warning: the clean stop is not recorded in %s\n", state_dir);
  clock_gettime(CLOCK_MONOTONIC, &w1);
  const double wall = double(w1.tv_sec - w0.tv_sec) + double(w1.tv_nsec - w0.tv_nsec) / 1e9;

  if (run_status != fw::Status::Ok) {
    if (b->renderError()[0]) std::fprintf(stderr, "backreach run: %s\n", b->renderError());
    else std::fprintf(stderr, "backreach run: recording: %s\n", b->recorderError());
    return 1;
  }
  const rt::exec::Executive& e = b->executive();
  const rt::exec::ExecutiveCounters& k = e.counters();
  char rtdesc[256];
  rt::exec::describe(b->realtime(), rtdesc, sizeof rtdesc);
  std::fprintf(stderr, "backreach run: %llu frames in %.1f s (%s); %s\n", static_cast<unsigned long long>(k.frames), wall,
               c.paced ? "paced, 45 ms period" : "unpaced", rtdesc);
  std::fprintf(stderr, "  %-22s %9s %9s %9s %9s %9s %9s\n", "stage (us)", "budget", "min", "median", "p99", "max", "overruns");
  for (uint32_t s = 0; s < e.stageCount(); ++s)
    statsRow(e.stageName(uint8_t(s)), e.stageBudgetNs(uint8_t(s)), e.stageStats(uint8_t(s)).time, e.stageStats(uint8_t(s)).overruns, true);
  statsRow("frame (release->end)", e.config().period_ns, e.frameTime(), k.misses, true);
  statsRow("wake-up latency", 0, e.wakeLatency(), 0, false);
  statsRow("sensor->publish", 0, e.latency(), 0, false);
  const fw::log::MissLogWriter* log = b->log();
  std::fprintf(stderr, "  deadline misses %llu, frames with a stage over budget %llu, periods skipped %llu, frames without a new sensor frame %llu\n",
               static_cast<unsigned long long>(k.misses), static_cast<unsigned long long>(k.overrun_frames),
               static_cast<unsigned long long>(k.skipped_periods), static_cast<unsigned long long>(k.no_frame));
  {
    const rt::PointBudget& pb = b->app().pointBudget();
    std::fprintf(stderr, "  point budget (%s): last %u, lowest %u, lowered %llu times, raised %llu times (limits %u..%u)\n",
                 pb.params().adaptive ? "adaptive" : "fixed", pb.budget(), pb.lowest(),
                 static_cast<unsigned long long>(pb.lowered()), static_cast<unsigned long long>(pb.raised()),
                 pb.params().min_points, pb.params().max_points);
  }
  {
    std::fprintf(stderr, "  stage faults %llu in %llu frames", static_cast<unsigned long long>(k.stage_faults),
                 static_cast<unsigned long long>(k.fault_frames));
    const char* sep = ":";
    for (uint32_t s = 0; s < e.stageCount(); ++s) {
      const rt::exec::StageStats& ss = e.stageStats(uint8_t(s));
      if (!ss.faults) continue;
      std::fprintf(stderr, "%s %s %llu (last %s)", sep, e.stageName(uint8_t(s)), static_cast<unsigned long long>(ss.faults),
                   fw::statusName(ss.last_fault));
      sep = ",";
    }
    std::fputc('\n', stderr);
  }
  const Resident mem = residentMemory();
  const app::Hal& hal = b->board().hal();
  std::fprintf(stderr, "  resident memory at exit %.1f MiB, peak %.1f MiB (frames reserved for %ux%u)\n", mem.rss_kb / 1024.0,
               mem.hwm_kb / 1024.0, hal.tof_width, hal.tof_height);
  std::fprintf(stderr, "  sensor frames %llu (dropped by faults %llu); hand in %llu frames; result hash %016llx\n",
               static_cast<unsigned long long>(b->sensorFrames()), static_cast<unsigned long long>(b->sensorDropped()),
               static_cast<unsigned long long>(b->handFrames()), static_cast<unsigned long long>(b->resultHash()));
  if (log)
    std::fprintf(stderr, "  deadline log %s: %llu records written, %llu dropped (ring full), %llu write errors; review: backreach log %s\n",
                 log->path(), static_cast<unsigned long long>(log->counters().written),
                 static_cast<unsigned long long>(k.records_dropped), static_cast<unsigned long long>(log->counters().write_errors), log->path());

  // The summary's counter groups, each counter named once: its text line below, its JSON object further on.
  const rt::phys::PhysicsStage* ph = b->physics();
  char ph_hash[24] = {};
  Counters physics;
  if (ph) {
    std::snprintf(ph_hash, sizeof ph_hash, "%016llx", (unsigned long long)ph->stateHash());
    physics.u(Counters::kAll, "dice", "%llu dice", ph->dieCount())
        .u(Counters::kAll, "moved", "%llu moved", ph->movedCount())
        .u(Counters::kAll, "fallen", "%llu fallen", ph->fallenCount())
        .u(Counters::kAll, "rebuilds_idle", "%llu idle rebuilds", ph->counters().rebuilds_idle, "; ")
        .u(Counters::kAll, "arena_exhausted", "%llu arena exhaustions", ph->counters().arena_exhausted)
        .u(Counters::kAll, "step_errors", "%llu step errors", b->physicsErrors())
        .s(Counters::kAll, "state_hash", "state hash %s", ph_hash, "; ");
  }
  const drv::uvc::UvcDepthCamera* uvc_cam = b->uvcCamera();
  const Counters uvc = uvc_cam ? uvcTable(*uvc_cam) : Counters{};
  const kinect2::Kinect2Camera* k2_cam = b->kinect2Camera();
  const hal::TofDeviceInfo k2_info = k2_cam ? k2_cam->info() : hal::TofDeviceInfo{};
  const Counters k2 = k2_cam ? kinect2Counters(k2_cam->counters(), kinect2::cameraStateName(k2_cam->state()), k2_info) : Counters{};
  const Counters usb = usbCounters(b->usbCounters());
  const boards::SimCameraCounters cc = b->cameraCounters();
  Counters camera_faults;
  camera_faults.u(Counters::kAll, "unplugs", "%llu unplugs", cc.disconnects)
      .u(Counters::kAll, "unplugged_frames", "(%llu frames lost)", cc.unplugged_frames, " ")
      .u(Counters::kAll, "reconnects", "%llu reconnects (background relearned)", cc.reconnects)
      .u(Counters::kAll, "bad_frames", "%llu bad frames handed over", cc.bad_frames, "; ")
      .u(Counters::kAll, "rejected_frames", "%llu rejected by acquire", cc.rejected_frames)
      .u(Counters::kAll, "face_lost_frames", "%llu rendered frames with the face lost", cc.face_lost_frames, "; ");
  const hal::VideoCameraCounters wc = b->webcamCounters();
  const rt::face::FaceServiceStats fs = b->faceStats();
  Counters webcam;
  webcam.u(Counters::kAll, "frames", "%llu frames", wc.frames)
      .u(Counters::kAll, "faces", "%llu faces", fs.faces)
      .u(Counters::kText, nullptr, "%llu full-frame searches", fs.full_frame)
      .u(Counters::kAll, "timeouts", "%llu timeouts", fs.timeouts)
      .u(Counters::kAll, "camera_errors", "%llu camera errors", fs.camera_errors)
      .u(Counters::kAll, "disconnects", "%llu disconnects", wc.disconnects)
      .u(Counters::kAll, "reconnects", "%llu reconnects", wc.reconnects)
      .u(Counters::kAll, "open_failures", "%llu failed opens", b->webcamOpenFailures());
  const fw::rec::RecorderCounters rec = b->recorderCounters();
  Counters recording;
  recording.u(Counters::kAll, "frames_written", "%llu frames written", rec.frames_written)
      .u(Counters::kAll, "frames_dropped", "%llu dropped (ring full)", rec.frames_dropped)
      .u(Counters::kAll, "frames_refused", "%llu refused (cap)", rec.frames_refused)
      .scaled(Counters::kAll, "bytes", "%.1f MB", rec.bytes_written, 1e-6);

  if (ph) {
    std::fputs("  physics: ", stderr);
    physics.writeText(stderr, Counters::kText);
    std::fputc('\n', stderr);
  }
  if (uvc_cam) {
    char rep[512];
    uvc_cam->report(rep, sizeof rep);
    std::fprintf(stderr, "  uvc camera: %s\n  ", rep);
    printCamera("uvc", uvc, Counters::kText);
    std::fputc('\n', stderr);
  }
  if (k2_cam) {
    std::fprintf(stderr, "  kinect2 camera: serial %s, firmware %s, %ux%u\n  ", k2_info.serial, k2_info.firmware,
                 k2_info.width, k2_info.height);
    printCamera("kinect2", k2, Counters::kText);
    std::fputc('\n', stderr);
  }
  if (c.tof == boards::BoardConfig::Tof::Usb) {
    std::fputs("  ", stderr);
    printCamera("usb", usb, Counters::kText);
    std::fputc('\n', stderr);
  }
  if (cc.disconnects || cc.bad_frames || cc.rejected_frames || cc.face_lost_frames) {
    std::fputs("  camera faults: ", stderr);
    camera_faults.writeText(stderr, Counters::kText);
    std::fputc('\n', stderr);
  }
  if (b->hasWebcam()) {
    std::fprintf(stderr, "  webcam %s: ", c.webcam_device);
    webcam.writeText(stderr, Counters::kText);
    std::fputc('\n', stderr);
  }
  if (c.record_path) {
    std::fprintf(stderr, "  recording %s: ", c.record_path);
    recording.writeText(stderr, Counters::kText);
    std::fprintf(stderr, "; replay: backreach replay %s\n", c.record_path);
  }
  if (c.video_path || c.snapshot_dir || c.contact_sheet_path || c.display != boards::DisplayOutput::None) {
    const rt::exec::TimeHistogram& rh = b->renderTime();
    const render::RenderCounters* rcn = b->renderCounters();
    std::fprintf(stderr, "  render: %llu frames rendered (median %.1f ms, p99 %.1f ms%s), GL errors %llu, GPU waits timed out %llu "
                 "(frames dropped while the GPU was busy %llu)%s%s; "
                 "%u snapshots%s%s\n",
                 (unsigned long long)b->framesRendered(), rh.quantileNs(0.5) / 1e6, rh.quantileNs(0.99) / 1e6,
                 c.video_path || c.snapshot_dir || c.contact_sheet_path ? " incl. readback" : "",
                 (unsigned long long)(rcn ? rcn->gl_errors : 0), (unsigned long long)(rcn ? rcn->gpu_timeouts : 0),
                 (unsigned long long)(rcn ? rcn->gpu_busy_drops : 0),
                 c.video_path ? "; video " : "", c.video_path ? c.video_path : "", b->snapshotsWritten(),
                 c.snapshot_dir ? " in " : "", c.snapshot_dir ? c.snapshot_dir : "");
    const app::RenderFaults rf = b->renderFaults();
    std::fprintf(stderr, "  render faults: %llu frames failed (GL errors or the display's present), %llu late (bounded waits ran "
                 "out); %llu readbacks, %llu video frames, %llu snapshots failed\n",
                 (unsigned long long)rf.render_failures, (unsigned long long)rf.render_timeouts,
                 (unsigned long long)rf.readback_failures, (unsigned long long)rf.video_failures,
                 (unsigned long long)rf.snapshot_failures);
    if (c.display == boards::DisplayOutput::Kms && rcn)
      std::fprintf(stderr, "  display (KMS): %llu flips, %llu flip timeouts, %llu flip errors, %llu mode-set errors, %llu frames not presented\n",
                   (unsigned long long)rcn->display.flips, (unsigned long long)rcn->display.flip_timeouts,
                   (unsigned long long)rcn->display.flip_errors, (unsigned long long)rcn->display.mode_set_errors,
                   (unsigned long long)rcn->present_failures);
    if (c.contact_sheet_path)
      std::fprintf(stderr, "  contact sheet %s: %u frames\n", c.contact_sheet_path, b->contactSheetTiles());
  }
  const fw::rec::BlackBoxCounters bc = b->blackBoxCounters();
  const app::BlackBoxPlan& bp = b->blackBoxPlan();
  char last_dump[256] = {};
  if (c.blackbox_dir) b->lastBlackBoxDump(last_dump, sizeof last_dump);
  Counters black_box;
  black_box.u(Counters::kAll, "triggers", "%llu triggers", bc.triggers)
      .u(Counters::kAll, "coalesced", "(%llu coalesced", bc.coalesced, " ")
      .u(Counters::kText, nullptr, "%llu refused)", bc.refused)
      .u(Counters::kAll, "dumps", "%llu dumps", bc.dumps)
      .s(Counters::kRunJson | (last_dump[0] ? Counters::kText : 0), "last_dump", "last %s", last_dump)
      .u(Counters::kText, nullptr, "frames kept %llu", bc.history_frames, "; ")
      .u(Counters::kAll, "frames_dropped", "dropped %llu", bc.frames_dropped)
      .f(Counters::kRunJson, "seconds", nullptr, double(bp.seconds))
      .u(Counters::kRunJson, "history_bytes", nullptr, bp.history_bytes)
      .u(Counters::kRunJson, "prefix_bytes", nullptr, bp.prefix_bytes)
      .b(Counters::kRunJson, "capped", bp.capped);
  if (c.blackbox_dir) {
    std::fprintf(stderr, "  black box %s: ", c.blackbox_dir);
    black_box.writeText(stderr, Counters::kText);
    std::fputc('\n', stderr);
    std::fprintf(stderr, "  black box memory: %.1f s of %ux%u frames guaranteed (%.1f MiB history + %.1f MiB prefix%s)\n",
                 double(bp.seconds), hal.tof_width, hal.tof_height, bp.history_bytes / 1048576.0,
                 bp.prefix_bytes / 1048576.0, bp.capped ? ", cut to the memory cap" : "");
  }
  const rt::health::Supervisor& hs = b->supervisor();
  const rt::health::HealthCounters& hc = hs.counters();
  Counters health;
  health.s(Counters::kAll, "state", "%s", rt::health::stateName(b->lastHealth().state))
      .u(Counters::kAll, "checks", "checks %llu", hc.checks, "; ")
      .u(Counters::kAll, "kicks_withheld", "kicks withheld %llu", hc.kicks_withheld)
      .u(Counters::kAll, "systemd_kicks", "WATCHDOG=1 sent %llu", hc.systemd_kicks)
      .u(Counters::kAll, "watchdog_kicks", "hardware keepalives %llu", hc.watchdog_kicks)
      .u(Counters::kAll, "heartbeat_toggles", "heartbeat toggles %llu", hc.heartbeat_toggles)
      .u(Counters::kAll, "warnings", "warnings %llu", hc.warnings)
      .u(Counters::kAll, "fatals", "fatals %llu", hc.fatals)
      .u(Counters::kAll, "output_errors", "output errors %llu", hc.output_errors)
      .b(Counters::kRunJson, "previous_boot_watchdog_reset", hs.previousBootWasWatchdogReset());
  std::fputs("  health: ", stderr);
  health.writeText(stderr, Counters::kText);
  std::fputc('\n', stderr);
  if (hs.previousBootWasWatchdogReset()) std::fputs("  health: the previous boot ended in a watchdog reset\n", stderr);

  Json j(stdout);
  j.beginObject().kv("summary", true).kv("board", board_name).kv("paced", c.paced).kv("frames", k.frames).kv("wall_s", wall);
  j.kv("sched_fifo", b->realtime().fifo).kv("memory_locked", b->realtime().memory_locked);
  if (config_path) j.kv("config_source", fw::config::configSourceName(startup->source));
  j.kv("misses", k.misses).kv("overrun_frames", k.overrun_frames).kv("skipped_periods", k.skipped_periods);
  j.kv("stage_faults", k.stage_faults).kv("fault_frames", k.fault_frames);
  j.kv("no_sensor_frame", k.no_frame).kv("records", k.records).kv("records_dropped", k.records_dropped);
  j.kv("records_written", log ? log->counters().written : uint64_t{0});
  j.kv("sensor_frames", b->sensorFrames()).kv("sensor_dropped", b->sensorDropped()).kv("hand_frames", b->handFrames());
  char hash[24];
  std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(b->resultHash()));
  j.kv("result_hash", hash).kv("result_frames", b->resultFrames());
  j.beginObject("memory").kv("width", hal.tof_width).kv("height", hal.tof_height).kv("vm_rss_kb", mem.rss_kb);
  j.kv("vm_hwm_kb", mem.hwm_kb).endObject();
  if (c.record_path) recording.writeJson(j, Counters::kRunJson, "recording");
  const rt::PointBudget& pb = b->app().pointBudget();
  j.beginObject("point_budget").kv("adaptive", pb.params().adaptive).kv("max", pb.params().max_points);
  j.kv("min", pb.params().min_points).kv("last", pb.budget()).kv("lowest", pb.lowest());
  j.kv("lowered", pb.lowered()).kv("raised", pb.raised()).endObject();
  j.beginArray("stages");
  for (uint32_t s = 0; s < e.stageCount(); ++s) {
    const auto& h = e.stageStats(uint8_t(s)).time;
    j.beginObject().kv("name", e.stageName(uint8_t(s))).kv("budget_us", e.stageBudgetNs(uint8_t(s)) / 1000);
    j.kv("min_us", h.minNs() / 1e3).kv("median_us", h.quantileNs(0.5) / 1e3).kv("p99_us", h.quantileNs(0.99) / 1e3);
    j.kv("max_us", h.maxNs() / 1e3).kv("overruns", e.stageStats(uint8_t(s)).overruns);
    j.kv("faults", e.stageStats(uint8_t(s)).faults).endObject();
  }
  j.endArray();
  histJson(j, "frame_time", e.frameTime());
  histJson(j, "wake_latency", e.wakeLatency());
  histJson(j, "sensor_to_publish", e.latency());
  if (ph) physics.writeJson(j, Counters::kRunJson, "physics");
  camera_faults.writeJson(j, Counters::kRunJson, "camera_faults");
  if (b->hasWebcam()) webcam.writeJson(j, Counters::kRunJson, "webcam");
  if (c.video_path || c.snapshot_dir || c.contact_sheet_path || c.display != boards::DisplayOutput::None) {
    const render::RenderCounters* rcn = b->renderCounters();
    const uint64_t gl_errors = rcn ? rcn->gl_errors : 0;
    j.beginObject("render").kv("frames", b->framesRendered()).kv("median_ms", b->renderTime().quantileNs(0.5) / 1e6);
    j.kv("p99_ms", b->renderTime().quantileNs(0.99) / 1e6).kv("snapshots", b->snapshotsWritten());
    j.kv("contact_sheet_tiles", b->contactSheetTiles());
    j.kv("gl_errors", gl_errors).kv("gpu_timeouts", rcn ? rcn->gpu_timeouts : uint64_t{0}).kv("gpu_busy_drops", rcn ? rcn->gpu_busy_drops : uint64_t{0});
    const app::RenderFaults rf = b->renderFaults();
    j.kv("render_failures", rf.render_failures).kv("render_timeouts", rf.render_timeouts);
    j.kv("readback_failures", rf.readback_failures).kv("video_failures", rf.video_failures);
    j.kv("snapshot_failures", rf.snapshot_failures).endObject();
  }
  if (uvc_cam) uvc.writeJson(j, Counters::kRunJson, "uvc");
  if (k2_cam) k2.writeJson(j, Counters::kRunJson, "kinect2");
  if (c.tof == boards::BoardConfig::Tof::Usb) usb.writeJson(j, Counters::kRunJson, "usb");
  if (c.blackbox_dir) black_box.writeJson(j, Counters::kRunJson, "black_box");
  j.beginObject("health");
  health.writeJson(j, Counters::kRunJson);
  j.beginArray("threads");
  for (uint32_t t = 0; t < hs.threadCount(); ++t) {
    const rt::health::ThreadHealth th = hs.thread(static_cast<rt::health::ThreadId>(t));
    j.beginObject().kv("name", th.name).kv("level", rt::health::levelName(th.level)).kv("beats", th.beats);
    j.kv("warnings", th.warnings).kv("fatals", th.fatals).kv("hang_injected", th.hang_injected).endObject();
  }
  j.endArray().endObject();
  j.endObject();
  j.line();

  // A maintainer tool that did not do what was asked exits 1: a fixed-length run that ended early (a signal),
  // or output the run was asked to write that did not reach its file. An endless run (--frames 0) ends on a
  // signal by design.
  int rc = 0;
  if (frames > 0 && k.frames < frames) {
    const int sig = g_stop_signal.load();
    std::fprintf(stderr, "backreach run: %llu of the %u frames asked for ran (%s)\n", static_cast<unsigned long long>(k.frames),
                 frames, sig ? strsignal(sig) : "stopped early");
    rc = 1;
  }
  uint64_t failed_writes = 0;
  if (log) failed_writes += log->counters().write_errors + log->counters().summary_errors;
  if (c.record_path) failed_writes += b->recorderCounters().write_errors;
  if (c.blackbox_dir) failed_writes += b->blackBoxCounters().dump_failures;
  const app::RenderFaults render_faults = b->renderFaults();
  failed_writes += render_faults.video_failures + render_faults.snapshot_failures;
  if (failed_writes > 0) {
    std::fprintf(stderr, "backreach run: %llu writes failed (deadline log, recording, black box, video or snapshots: see above)\n",
                 static_cast<unsigned long long>(failed_writes));
    rc = 1;
  }
  return rc;
}

}  // namespace cli
