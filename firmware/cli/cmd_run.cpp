// backreach run --board sim: the firmware's frame path on a board, paced at 45 ms (or unpaced), with the
// deadline-miss log, fault injection, progress on stderr, and the per-stage statistics at exit (a table on
// stderr and one JSON object on stdout).
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <deque>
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
drv::v4l2::V4l2Io* g_uvc_io = nullptr;                          // setRunUvcIo()
void (*g_calibration_target)(void*, int, hal::Vec3) = nullptr;  // setRunCalibrationTarget()
void* g_calibration_target_ctx = nullptr;
std::atomic<int> g_stop_signal{0};          // the signal that ended the run (0: none)
std::atomic<bool> g_stop_requested{false};  // requestRunStop()
std::atomic<uint64_t> g_frames_done{0};     // runFramesDone()
std::atomic<uint64_t> g_hand_frames{0};     // runHandFrames()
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
  if (std::snprintf(spec, sizeof spec, "%s", full_spec) >= static_cast<int>(sizeof spec))
    return a.fail("fault too long: '%s'", full_spec);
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
    if (std::sscanf(rest, "%15[a-z_]:%lf@%llu%n", stage, &ms, &frame, &n) != 3)
      return a.fail("bad stall fault '%s' (stall:STAGE:MS@FRAME[xN])", spec);
    if (rest[n] == 'x' && std::sscanf(rest + n + 1, "%u", &rep) != 1) return a.fail("bad repeat in '%s'", spec);
    if (ms < 0 || ms > 10'000 || rep == 0 || nstalls >= 8)
      return a.fail("stall fault out of range (0-10000 ms, at most 8): '%s'", spec);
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
    if (std::sscanf(rest, "%15[a-z_0-9]@%llu", thread, &frame) != 2)
      return a.fail("bad hang fault '%s' (hang:THREAD@FRAME)", spec);
    if (c.hang_count >= 4) return a.fail("at most 4 hang faults");
    boards::ThreadHang& h = c.hangs[c.hang_count++];
    std::snprintf(h.thread, sizeof h.thread, "%s", thread);
    h.frame = frame;
    return true;
  }
  if (c.sensor_fault_count >= boards::kMaxSensorFaults)
    return a.fail("at most %u sensor faults", boards::kMaxSensorFaults);
  boards::SensorFault& f = c.sensor_faults[c.sensor_fault_count];
  if (!std::strcmp(kind, "drop")) {
    unsigned n = 0;
    if (std::sscanf(rest, "%u@%llu", &n, &frame) != 2 || n == 0)
      return a.fail("bad drop fault '%s' (drop:N@FRAME)", spec);
    f = {boards::SensorFault::kDrop, frame, n, 0};
  } else if (!std::strcmp(kind, "delay")) {
    int n = 0;
    if (std::sscanf(rest, "%lf@%llu%n", &ms, &frame, &n) != 2)
      return a.fail("bad delay fault '%s' (delay:MS@FRAME[xN])", spec);
    if (rest[n] == 'x' && std::sscanf(rest + n + 1, "%u", &rep) != 1) return a.fail("bad repeat in '%s'", spec);
    if (ms < 0 || ms > 10'000 || rep == 0) return a.fail("delay fault out of range: '%s'", spec);
    f = {boards::SensorFault::kDelay, frame, rep, static_cast<int64_t>(ms * 1e6)};
  } else if (!std::strcmp(kind, "unplug") || !std::strcmp(kind, "bad") || !std::strcmp(kind, "face")) {
    unsigned n = 0;
    if (std::sscanf(rest, "%u@%llu", &n, &frame) != 2 || n == 0)
      return a.fail("bad %s fault '%s' (%s:N@FRAME)", kind, spec, kind);
    const boards::SensorFault::Kind k = kind[0] == 'u'   ? boards::SensorFault::kUnplug
                                        : kind[0] == 'b' ? boards::SensorFault::kBad
                                                         : boards::SensorFault::kFaceLost;
    f = {k, frame, n, 0};
  } else {
    return a.fail("unknown fault kind '%s' (stall, drop, delay, hang, unplug, bad, face)", kind);
  }
  f.every = every;
  if (every && every < f.count) return a.fail("the period must be at least the fault's frame count: '%s'", full_spec);
  ++c.sensor_fault_count;
  return true;
}

// A camera's counters, one line (progress lines and the exit summary): "NAME camera: " and its table's text.
void printCamera(const char* name, const Counters& t, uint8_t view) {
  std::fprintf(stderr, "%s camera: ", name);
  t.writeText(stderr, view);
}

Counters uvcTable(const drv::uvc::UvcDepthCamera& cam) {
  return uvcCounters(cam.counters(), drv::uvc::uvcStateName(cam.state()), cam.hasInfrared());
}

// The hash the deadline log's identity records carry: FNV-1a 64 of the effective configuration as
// `backreach config show` would print it (the paths are the file's; they do not change behaviour).
uint64_t configHash(const fw::config::LoadedConfig& file, const boards::BoardConfig& c, uint32_t frames,
                    const char* board_name) {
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
unsigned long long runHandFrames() { return g_hand_frames.load(); }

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

namespace {

// What a run needs once its options are read: the configuration file it loaded (the board configuration's
// paths point into it), where its state is kept, the board configuration and the faults to inject.
struct RunSetup {
  std::unique_ptr<fw::config::LoadedConfig> file = std::make_unique<fw::config::LoadedConfig>();
  // A file that does not load starts the last good configuration instead (last_good.hpp); the notice
  // lives as long as the board (STATUS= and the overlay point at it).
  std::unique_ptr<fw::config::StartupConfig> startup = std::make_unique<fw::config::StartupConfig>();
  const char* config_path = nullptr;
  const char* state_dir = nullptr;
  boards::BoardConfig c;
  const char* board_name = nullptr;
  uint32_t frames = 0;
  bool quiet = false;
  Stall stalls[8];
  uint32_t nstalls = 0;
};

// The configuration file first (wherever --config stands); the other options override it.
void loadRunConfig(int argc, char** argv, RunSetup& s) {
  const char* state_dir_opt = nullptr;
  for (int i = 0; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--config")) s.config_path = argv[i + 1];
    if (!std::strcmp(argv[i], "--state-dir")) state_dir_opt = argv[i + 1];
  }
  s.state_dir = fw::config::stateDir(state_dir_opt);
  if (!s.config_path) {
    s.file->board.pipeline.amplitude_min = fw::config::kSimAmplitudeThreshold;
    return;
  }
  fw::config::StartupConfig& st = *s.startup;
  (void)fw::config::loadForStartup(s.config_path, s.state_dir, fw::config::packagedConfig(), st);
  *s.file = st.config;
  if (st.source == fw::config::ConfigSource::File) return;
  for (uint32_t i = 0; i < st.n_errors; ++i) std::fprintf(stderr, "%s\n", st.errors[i].text);
  std::fprintf(stderr,
               "backreach run: %s: %u error%s (check it with: backreach config check FILE); starting on the %s%s%s\n",
               s.config_path, st.n_errors, st.n_errors == 1 ? "" : "s", fw::config::configSourceName(st.source),
               st.used_path[0] ? " " : "", st.used_path);
}

// `run`'s own options (the common and the pipeline's are parseOptions'): 1 consumed, 0 not one, -1 bad.
int parseRunOption(Args& a, const char* o, RunSetup& s, const char*& tof_driver, uint32_t& prio) {
  boards::BoardConfig& c = s.c;
  bool ok = true;
  const char* v = nullptr;
  if (!std::strcmp(o, "--state-dir")) ok = a.str(o, v);  // read before the file (loadRunConfig)
  // The app's setting (0: the board's cores less I/O and rendering), before the pipeline's --workers.
  else if (!std::strcmp(o, "--workers")) ok = a.u32(o, c.workers, 0, rt::WorkerPool::kMaxWorkers);
  else if (!std::strcmp(o, "--tof-driver")) ok = a.str(o, tof_driver);
  else if (!std::strcmp(o, "--log")) ok = a.str(o, c.log_path);
  else if (!std::strcmp(o, "--no-log")) c.log_path = nullptr;
  else if (!std::strcmp(o, "--no-journal")) c.journal = false;
  else if (!std::strcmp(o, "--kiosk-serial")) ok = a.str(o, c.kiosk_serial);
  else if (!std::strcmp(o, "--rt-priority")) ok = a.u32(o, prio, 0, 99);
  else if (!std::strcmp(o, "--no-mlock")) c.lock_memory = false;
  else if (!std::strcmp(o, "--fault")) ok = a.str(o, v) && parseFault(a, v, c, s.stalls, s.nstalls);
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
}

// The options over the file's settings, then the board and its camera. -1 when the run may start, else
// the exit status (0 after --help, 2 on a usage error).
int parseRunOptions(int argc, char** argv, RunSetup& s) {
  Args a("run", argc, argv);
  boards::BoardConfig& c = s.c;
  c = boards::boardConfigOf(*s.file);  // its paths point into *s.file, which lives until the run ends
  const char* tof_driver = nullptr;    // --tof-driver: overrides the file's tof.driver
  uint32_t prio = static_cast<uint32_t>(c.rt_priority);
  CommonOptions opt;
  opt.accepts = CommonOptions::kFrames | CommonOptions::kSeed | CommonOptions::kUnpaced | CommonOptions::kQuiet |
                CommonOptions::kBoard | CommonOptions::kConfig;
  opt.frames = s.file->frames;
  opt.frames_min = 0;
  opt.frames_max = 1'000'000'000;
  opt.seed = static_cast<uint32_t>(c.sim.seed);
  opt.paced = c.paced;
  opt.board = s.file->board_name;
  const int prc = parseOptions(a, opt, &c.pipeline, kUsage,
                               [&](const char* o) { return parseRunOption(a, o, s, tof_driver, prio); });
  if (prc >= 0) return prc;
  s.board_name = opt.board;
  s.frames = opt.frames;
  s.quiet = opt.quiet;
  c.paced = opt.paced;
  if (tof_driver && std::strcmp(tof_driver, "usb") && std::strcmp(tof_driver, "uvc") &&
      std::strcmp(tof_driver, "kinect2")) {
    std::fprintf(stderr, "backreach run: unknown ToF driver '%s' (usb, uvc, kinect2)\n", tof_driver);
    return 2;
  }
  if (!std::strcmp(s.board_name, "kiosk")) {
    using Tof = boards::BoardConfig::Tof;
    if (tof_driver)
      c.tof = !std::strcmp(tof_driver, "uvc")       ? Tof::Uvc
              : !std::strcmp(tof_driver, "kinect2") ? Tof::Kinect2
                                                    : Tof::Usb;
    else if (c.tof == Tof::Sim) c.tof = Tof::Usb;  // the file named the sim board: the kiosk's default camera
  } else if (!std::strcmp(s.board_name, "sim")) {
    c.tof = boards::BoardConfig::Tof::Sim;
  } else {
    std::fprintf(stderr, "backreach run: unknown board '%s' (sim, kiosk)\n", s.board_name);
    return 2;
  }
  c.sim.seed = opt.seed;
  c.rt_priority = static_cast<int>(prio);
  if (g_uvc_io) c.uvc_io = g_uvc_io;
  c.calibration_target = g_calibration_target;
  c.calibration_target_ctx = g_calibration_target_ctx;
  c.config_hash = configHash(*s.file, c, s.frames, s.board_name);
  if (s.startup->notice[0]) c.status_notice = c.render.notice = s.startup->notice;
  return -1;
}

// The board up: its start, the installer's calibration when asked, the last good configuration kept, why this
// start, the stall faults placed. -1 when it may run, else the exit status.
int startBoard(const RunSetup& s, boards::System& b) {
  fw::ErrorText what;
  const fw::Status st = b.init(s.c, &what);
  if (st != fw::Status::Ok) {
    std::fprintf(stderr, "backreach run: %s (%s); nothing started\n", what.text, fw::statusName(st));
    return 1;
  }
  // [calibration] on_start: the installer's calibration on the board's camera before the game (the game
  // keeps the configured pose).
  (void)b.startupCalibration(*s.file, s.c, s.config_path);
  if (s.config_path && s.startup->source == fw::config::ConfigSource::File && s.state_dir) {
    fw::ErrorText why;
    if (fw::config::saveLastGood(s.config_path, s.state_dir, &why) != fw::Status::Ok)
      std::fprintf(stderr, "backreach run: warning: the last good configuration is not kept: %s\n", why.text);
  }
  // Why this start (the previous run's end, the hardware watchdogs' boot status): one line for the journal.
  fw::config::StartCause cause;
  if (fw::config::recordStart(s.state_dir, static_cast<uint32_t>(getpid()), cause) != fw::Status::Ok)
    std::fprintf(stderr, "backreach run: warning: the run state is not recorded in %s\n", s.state_dir);
  std::fprintf(stderr, "backreach run: %s\n", cause.text);
  for (uint32_t i = 0; i < s.nstalls; ++i) {
    const Stall& t = s.stalls[i];
    if (b.injectStall(t.stage, t.frame, t.ns, t.repeat, t.every) == fw::Status::Ok) continue;
    std::fprintf(stderr, "backreach run: unknown stage '%s' in a stall fault; stages:", t.stage);
    for (uint32_t k = 0; k < b.executive().stageCount(); ++k)
      std::fprintf(stderr, " %s", b.executive().stageName(uint8_t(k)));
    std::fputc('\n', stderr);
    return 2;
  }
  return -1;
}

// One progress line: frames, hands, the camera's counters.
void printProgress(const RunSetup& s, boards::System& b, uint64_t done) {
  std::fprintf(stderr, "  frame %llu/%u, hand in %llu", static_cast<unsigned long long>(done), s.frames,
               static_cast<unsigned long long>(b.handFrames()));
  if (const drv::uvc::UvcDepthCamera* cam = b.uvcCamera()) {
    std::fputs("; ", stderr);
    printCamera("uvc", uvcTable(*cam), Counters::kText);
  }
  if (const kinect2::Kinect2Camera* cam = b.kinect2Camera()) {
    std::fputs("; ", stderr);
    const hal::TofDeviceInfo info = cam->info();
    printCamera("kinect2", kinect2Counters(cam->counters(), kinect2::cameraStateName(cam->state()), info),
                Counters::kText);
  }
  if (s.c.tof == boards::BoardConfig::Tof::Usb) {
    std::fputs("; ", stderr);
    printCamera("usb", usbCounters(b.usbCounters()), Counters::kProgress);
  }
  std::fputc('\n', stderr);
}

// The run itself: the board's threads run it; this thread watches (signals, progress lines) until it ends.
// `wall`: its length in seconds.
fw::Status watchRun(const RunSetup& s, boards::System& b, double& wall) {
  g_board.store(&b);
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  g_stop_requested.store(false);  // one left from before this run is not for it
  timespec w0{}, w1{};
  clock_gettime(CLOCK_MONOTONIC, &w0);
  if (!s.quiet)
    std::fprintf(stderr, "backreach run: board %s%s%s, %u frames %s, deadline log %s\n", s.board_name,
                 s.config_path ? ", configuration " : "", s.config_path ? s.config_path : "", s.frames,
                 s.c.paced ? "paced at 45 ms" : "unpaced", s.c.log_path ? s.c.log_path : "(none)");
  std::atomic<bool> finished{false};
  fw::Status run_status = fw::Status::Ok;
  std::thread runner([&] {
    run_status = b.run(s.frames);
    finished.store(true);
  });
  uint64_t last_shown = 0;
  bool rt_reported = false;
  timespec last{};
  clock_gettime(CLOCK_MONOTONIC, &last);
  for (;;) {
    timespec ts{0, 100'000'000};
    nanosleep(&ts, nullptr);
    if (g_stop_requested.exchange(false)) b.requestStop();
    const uint64_t done = b.framesDone();
    g_frames_done.store(done);
    g_hand_frames.store(done > 0 ? b.handFrames() : 0);  // done > 0: the application is there
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    // Every 2 s on a fixed-length run; once a minute on an endless one (a service: stderr is the journal).
    if (!s.quiet && now.tv_sec - last.tv_sec >= (s.frames ? 2 : 60) && done != last_shown) {
      printProgress(s, b, done);
      last_shown = done;
      last = now;
    }
    if (!rt_reported && done > 0) {
      char d[256];
      rt::exec::describe(b.realtime(), d, sizeof d);
      std::fprintf(stderr, "backreach run: executive thread: %s\n", d);
      rt_reported = true;
    }
    if (finished.load()) break;
  }
  runner.join();
  g_board.store(nullptr);
  g_frames_done.store(0);
  g_hand_frames.store(0);
  if (fw::config::recordCleanStop(s.state_dir) != fw::Status::Ok)
    std::fprintf(stderr, "backreach run: warning: the clean stop is not recorded in %s\n", s.state_dir);
  clock_gettime(CLOCK_MONOTONIC, &w1);
  wall = double(w1.tv_sec - w0.tv_sec) + double(w1.tv_nsec - w0.tv_nsec) / 1e9;
  return run_status;
}

// The views of the run's own summary tables: its JSON object and its text lines.
constexpr uint8_t R = Counters::kRunJson, T = Counters::kText;

// A row of the stage table (a stage, `stage` true: in the JSON's "stages"; else a time histogram).
Counters timeRow(const char* name, bool stage, bool has_budget, int64_t budget_ns, const rt::exec::TimeHistogram& h,
                 uint64_t overruns, uint64_t faults, char (&budget)[24], char (&over)[24]) {
  std::snprintf(budget, sizeof budget, "-");
  std::snprintf(over, sizeof over, "-");
  if (has_budget) {
    std::snprintf(budget, sizeof budget, "%lld", static_cast<long long>(budget_ns / 1000));
    std::snprintf(over, sizeof over, "%llu", static_cast<unsigned long long>(overruns));
  }
  const uint8_t S = stage ? R : 0;  // the stages' own keys
  Counters t;
  t.s(stage ? R | T : T, "name", "%-22s", name, "")
      .u(S, "budget_us", nullptr, static_cast<uint64_t>(budget_ns / 1000))
      .s(T, nullptr, "%9s", budget, " ")
      .f(R | T, "min_us", "%9.0f", h.minNs() / 1e3, " ")
      .f(R | T, "median_us", "%9.0f", h.quantileNs(0.5) / 1e3, " ")
      .f(R | T, "p99_us", "%9.0f", h.quantileNs(0.99) / 1e3, " ")
      .f(R | T, "max_us", "%9.0f", h.maxNs() / 1e3, " ")
      .s(T, nullptr, "%9s", over, " ")
      .u(S, "overruns", nullptr, overruns)
      .u(S, "faults", nullptr, faults)
      .u(stage ? 0 : R, "count", nullptr, h.count());
  return t;
}

// The strings a summary's tables point at, alive until the summary is written.
struct SummaryText {
  char rtdesc[256];
  char result_hash[24];
  char ph_hash[24];
  char last_dump[256];
  char budgets[rt::exec::kMaxStages + 3][24];
  char overs[rt::exec::kMaxStages + 3][24];
  char video[300];
  char snapshots[300];
};

// The run, its stage table, deadline misses, point budget and stage faults.
void addTimingParts(Summary& sum, SummaryText& txt, const RunSetup& s, boards::System& b, double wall) {
  const boards::BoardConfig& c = s.c;
  const rt::exec::Executive& e = b.executive();
  const rt::exec::ExecutiveCounters& k = e.counters();
  {
    rt::exec::describe(b.realtime(), txt.rtdesc, sizeof txt.rtdesc);
    SummaryPart& p = sum.add();
    std::snprintf(p.lead, sizeof p.lead, "backreach run: ");
    p.rows.b(R, "summary", true)
        .s(R, "board", nullptr, s.board_name)
        .u(R | T, "frames", "%llu frames", k.frames)
        .f(R | T, "wall_s", "in %.1f s", wall, " ")
        .b(R, "paced", c.paced)
        .s(T, nullptr, "(%s)", c.paced ? "paced, 45 ms period" : "unpaced", " ")
        .s(T, nullptr, "%s", txt.rtdesc, "; ")
        .b(R, "sched_fifo", b.realtime().fifo)
        .b(R, "memory_locked", b.realtime().memory_locked)
        .s(s.config_path ? R : 0, "config_source", nullptr, fw::config::configSourceName(s.startup->source));
  }
  {
    SummaryPart& head = sum.add();
    head.json = false;
    std::snprintf(head.lead, sizeof head.lead, "  %-22s %9s %9s %9s %9s %9s %9s", "stage (us)", "budget", "min",
                  "median", "p99", "max", "overruns");
    uint32_t row = 0;
    for (uint32_t st = 0; st < e.stageCount(); ++st, ++row) {
      const rt::exec::StageStats& ss = e.stageStats(uint8_t(st));
      sum.add(SummaryPart::kArrayItem, "stages").rows =
          timeRow(e.stageName(uint8_t(st)), true, true, e.stageBudgetNs(uint8_t(st)), ss.time, ss.overruns, ss.faults,
                  txt.budgets[row], txt.overs[row]);
    }
    sum.add(SummaryPart::kObject, "frame_time").rows =
        timeRow("frame (release->end)", false, true, e.config().period_ns, e.frameTime(), k.misses, 0, txt.budgets[row],
                txt.overs[row]);
    ++row;
    sum.add(SummaryPart::kObject, "wake_latency").rows =
        timeRow("wake-up latency", false, false, 0, e.wakeLatency(), 0, 0, txt.budgets[row], txt.overs[row]);
    ++row;
    sum.add(SummaryPart::kObject, "sensor_to_publish").rows =
        timeRow("sensor->publish", false, false, 0, e.latency(), 0, 0, txt.budgets[row], txt.overs[row]);
  }
  sum.add()
      .rows.u(R | T, "misses", "deadline misses %llu", k.misses)
      .u(R | T, "overrun_frames", "frames with a stage over budget %llu", k.overrun_frames)
      .u(R | T, "skipped_periods", "periods skipped %llu", k.skipped_periods)
      .u(R | T, "no_sensor_frame", "frames without a new sensor frame %llu", k.no_frame);
  {
    const rt::PointBudget& pb = b.app().pointBudget();
    SummaryPart& p = sum.add(SummaryPart::kObject, "point_budget");
    std::snprintf(p.lead, sizeof p.lead, "  point budget ");
    p.rows.s(T, nullptr, "(%s):", pb.params().adaptive ? "adaptive" : "fixed")
        .b(R, "adaptive", pb.params().adaptive)
        .u(R | T, "last", "last %llu", pb.budget(), " ")
        .u(R | T, "lowest", "lowest %llu", pb.lowest())
        .u(R | T, "lowered", "lowered %llu times", pb.lowered())
        .u(R | T, "raised", "raised %llu times", pb.raised())
        .u(R | T, "min", "(limits %llu", pb.params().min_points, " ")
        .u(R | T, "max", "..%llu)", pb.params().max_points, "");
  }
  {
    SummaryPart& p = sum.add();
    p.rows.u(R | T, "stage_faults", "stage faults %llu", k.stage_faults)
        .u(R | T, "fault_frames", "in %llu frames", k.fault_frames, " ");
    // Which stages faulted: the stage rows' "faults" in the JSON.
    size_t n = 0;
    const char* sep = ":";
    for (uint32_t st = 0; st < e.stageCount() && n < sizeof p.tail; ++st) {
      const rt::exec::StageStats& ss = e.stageStats(uint8_t(st));
      if (!ss.faults) continue;
      n += size_t(std::snprintf(p.tail + n, sizeof p.tail - n, "%s %s %llu (last %s)", sep, e.stageName(uint8_t(st)),
                                static_cast<unsigned long long>(ss.faults), fw::statusName(ss.last_fault)));
      sep = ",";
    }
  }
}

// Memory, sensor frames and the result, the deadline log, the physics.
void addResultParts(Summary& sum, SummaryText& txt, boards::System& b) {
  const rt::exec::ExecutiveCounters& k = b.executive().counters();
  const Resident mem = residentMemory();
  const app::Hal& hal = b.board().hal();
  sum.add(SummaryPart::kObject, "memory")
      .rows.scaled(R | T, "vm_rss_kb", "resident memory at exit %.1f MiB", mem.rss_kb, 1 / 1024.0)
      .scaled(R | T, "vm_hwm_kb", "peak %.1f MiB", mem.hwm_kb, 1 / 1024.0)
      .u(R | T, "width", "(frames reserved for %llu", hal.tof_width, " ")
      .u(R | T, "height", "x%llu)", hal.tof_height, "");
  std::snprintf(txt.result_hash, sizeof txt.result_hash, "%016llx", static_cast<unsigned long long>(b.resultHash()));
  sum.add()
      .rows.u(R | T, "sensor_frames", "sensor frames %llu", b.sensorFrames())
      .u(R | T, "sensor_dropped", "(dropped by faults %llu)", b.sensorDropped(), " ")
      .u(R | T, "hand_frames", "hand in %llu frames", b.handFrames(), "; ")
      .s(R | T, "result_hash", "result hash %s", txt.result_hash, "; ")
      .u(R, "result_frames", nullptr, b.resultFrames());
  {
    const fw::log::MissLogWriter* log = b.log();
    SummaryPart& p = sum.add();
    p.text = log != nullptr;
    if (log) {
      std::snprintf(p.lead, sizeof p.lead, "  deadline log %s: ", log->path());
      std::snprintf(p.tail, sizeof p.tail, "; review: backreach log %s", log->path());
    }
    p.rows.u(R, "records", nullptr, k.records)
        .u(R | T, "records_written", "%llu records written", log ? log->counters().written : uint64_t{0})
        .u(R | T, "records_dropped", "%llu dropped (ring full)", k.records_dropped)
        .u(T, nullptr, "%llu write errors", log ? log->counters().write_errors : uint64_t{0});
  }
  if (const rt::phys::PhysicsStage* ph = b.physics()) {
    std::snprintf(txt.ph_hash, sizeof txt.ph_hash, "%016llx", (unsigned long long)ph->stateHash());
    SummaryPart& p = sum.add(SummaryPart::kObject, "physics");
    std::snprintf(p.lead, sizeof p.lead, "  physics: ");
    p.rows.u(R | T, "dice", "%llu dice", ph->dieCount())
        .u(R | T, "moved", "%llu moved", ph->movedCount())
        .u(R | T, "fallen", "%llu fallen", ph->fallenCount())
        .u(R | T, "rebuilds_idle", "%llu idle rebuilds", ph->counters().rebuilds_idle, "; ")
        .u(R | T, "arena_exhausted", "%llu arena exhaustions", ph->counters().arena_exhausted)
        .u(R | T, "step_errors", "%llu step errors", b.physicsErrors())
        .s(R | T, "state_hash", "state hash %s", txt.ph_hash, "; ");
  }
}

// The cameras (depth, faults injected, webcam).
void addDeviceParts(Summary& sum, const RunSetup& s, boards::System& b) {
  const boards::BoardConfig& c = s.c;
  if (const drv::uvc::UvcDepthCamera* cam = b.uvcCamera()) {
    SummaryPart& p = sum.add(SummaryPart::kObject, "uvc");
    char rep[512];
    cam->report(rep, sizeof rep);
    std::snprintf(p.lead, sizeof p.lead, "  uvc camera: %s\n  uvc camera: ", rep);
    p.rows = uvcTable(*cam);
  }
  if (const kinect2::Kinect2Camera* cam = b.kinect2Camera()) {
    const hal::TofDeviceInfo info = cam->info();
    SummaryPart& p = sum.add(SummaryPart::kObject, "kinect2");
    std::snprintf(p.lead, sizeof p.lead,
                  "  kinect2 camera: serial %s, firmware %s, %ux%u\n  kinect2 camera: ", info.serial, info.firmware,
                  info.width, info.height);
    p.rows = kinect2Counters(cam->counters(), kinect2::cameraStateName(cam->state()), info);
  }
  if (c.tof == boards::BoardConfig::Tof::Usb) {
    SummaryPart& p = sum.add(SummaryPart::kObject, "usb");
    std::snprintf(p.lead, sizeof p.lead, "  usb camera: ");
    p.rows = usbCounters(b.usbCounters());
  }
  {
    const boards::SimCameraCounters cc = b.cameraCounters();
    SummaryPart& p = sum.add(SummaryPart::kObject, "camera_faults");
    p.text = cc.disconnects || cc.bad_frames || cc.rejected_frames || cc.face_lost_frames;
    std::snprintf(p.lead, sizeof p.lead, "  camera faults: ");
    p.rows.u(R | T, "unplugs", "%llu unplugs", cc.disconnects)
        .u(R | T, "unplugged_frames", "(%llu frames lost)", cc.unplugged_frames, " ")
        .u(R | T, "reconnects", "%llu reconnects (background relearned)", cc.reconnects)
        .u(R | T, "bad_frames", "%llu bad frames handed over", cc.bad_frames, "; ")
        .u(R | T, "rejected_frames", "%llu rejected by acquire", cc.rejected_frames)
        .u(R | T, "face_lost_frames", "%llu rendered frames with the face lost", cc.face_lost_frames, "; ");
  }
  if (b.hasWebcam()) {
    const hal::VideoCameraCounters wc = b.webcamCounters();
    const rt::face::FaceServiceStats fs = b.faceStats();
    SummaryPart& p = sum.add(SummaryPart::kObject, "webcam");
    std::snprintf(p.lead, sizeof p.lead, "  webcam %s: ", c.webcam_device);
    p.rows.u(R | T, "frames", "%llu frames", wc.frames)
        .u(R | T, "faces", "%llu faces", fs.faces)
        .u(T, nullptr, "%llu full-frame searches", fs.full_frame)
        .u(R | T, "timeouts", "%llu timeouts", fs.timeouts)
        .u(R | T, "camera_errors", "%llu camera errors", fs.camera_errors)
        .u(R | T, "disconnects", "%llu disconnects", wc.disconnects)
        .u(R | T, "reconnects", "%llu reconnects", wc.reconnects)
        .u(R | T, "open_failures", "%llu failed opens", b.webcamOpenFailures());
  }
}

// What the run wrote: the recording, the rendered frames, the black box.
void addOutputParts(Summary& sum, SummaryText& txt, const RunSetup& s, boards::System& b) {
  const boards::BoardConfig& c = s.c;
  const app::Hal& hal = b.board().hal();
  if (c.record_path) {
    const fw::rec::RecorderCounters rec = b.recorderCounters();
    SummaryPart& p = sum.add(SummaryPart::kObject, "recording");
    std::snprintf(p.lead, sizeof p.lead, "  recording %s: ", c.record_path);
    std::snprintf(p.tail, sizeof p.tail, "; replay: backreach replay %s", c.record_path);
    p.rows.u(R | T, "frames_written", "%llu frames written", rec.frames_written)
        .u(R | T, "frames_dropped", "%llu dropped (ring full)", rec.frames_dropped)
        .u(R | T, "frames_refused", "%llu refused (cap)", rec.frames_refused)
        .scaled(R | T, "bytes", "%.1f MB", rec.bytes_written, 1e-6);
  }
  if (c.video_path || c.snapshot_dir || c.contact_sheet_path || c.display != boards::DisplayOutput::None) {
    const rt::exec::TimeHistogram& rh = b.renderTime();
    const render::RenderCounters* rcn = b.renderCounters();
    const render::RenderCounters none{};
    const render::RenderCounters& rc = rcn ? *rcn : none;
    std::snprintf(txt.video, sizeof txt.video, "%s%s", c.video_path ? "; video " : "",
                  c.video_path ? c.video_path : "");
    std::snprintf(txt.snapshots, sizeof txt.snapshots, "%s%s", c.snapshot_dir ? " in " : "",
                  c.snapshot_dir ? c.snapshot_dir : "");
    SummaryPart& p = sum.add(SummaryPart::kObject, "render");
    std::snprintf(p.lead, sizeof p.lead, "  render: ");
    p.rows.u(R | T, "frames", "%llu frames rendered", b.framesRendered())
        .f(R | T, "median_ms", "(median %.1f ms", rh.quantileNs(0.5) / 1e6, " ")
        .f(R | T, "p99_ms", "p99 %.1f ms", rh.quantileNs(0.99) / 1e6)
        .s(T, nullptr, "%s)", c.video_path || c.snapshot_dir || c.contact_sheet_path ? " incl. readback" : "", "")
        .u(R | T, "gl_errors", "GL errors %llu", rc.gl_errors)
        .u(R | T, "gpu_timeouts", "GPU waits timed out %llu", rc.gpu_timeouts)
        .u(R | T, "gpu_busy_drops", "(frames dropped while the GPU was busy %llu)", rc.gpu_busy_drops, " ")
        .s(T, nullptr, "%s", txt.video, "")
        .u(R | T, "snapshots", "%llu snapshots", b.snapshotsWritten(), "; ")
        .s(T, nullptr, "%s", txt.snapshots, "");
    const app::RenderFaults rf = b.renderFaults();
    SummaryPart& f = sum.add(SummaryPart::kObject, "render");
    std::snprintf(f.lead, sizeof f.lead, "  render faults: ");
    f.rows.u(R | T, "render_failures", "%llu frames failed (GL errors or the display's present)", rf.render_failures)
        .u(R | T, "render_timeouts", "%llu late (bounded waits ran out)", rf.render_timeouts)
        .u(R | T, "readback_failures", "%llu readbacks", rf.readback_failures, "; ")
        .u(R | T, "video_failures", "%llu video frames", rf.video_failures)
        .u(R | T, "snapshot_failures", "%llu snapshots failed", rf.snapshot_failures);
    if (c.display == boards::DisplayOutput::Kms && rcn) {
      SummaryPart& d = sum.add(SummaryPart::kObject, "render");
      d.json = false;  // the display's counters are the text's only
      std::snprintf(d.lead, sizeof d.lead, "  display (KMS): ");
      d.rows.u(T, nullptr, "%llu flips", rc.display.flips)
          .u(T, nullptr, "%llu flip timeouts", rc.display.flip_timeouts)
          .u(T, nullptr, "%llu flip errors", rc.display.flip_errors)
          .u(T, nullptr, "%llu mode-set errors", rc.display.mode_set_errors)
          .u(T, nullptr, "%llu frames not presented", rc.present_failures);
    }
    SummaryPart& sheet = sum.add(SummaryPart::kObject, "render");
    sheet.text = c.contact_sheet_path != nullptr;
    if (c.contact_sheet_path)
      std::snprintf(sheet.lead, sizeof sheet.lead, "  contact sheet %s: ", c.contact_sheet_path);
    sheet.rows.u(R | T, "contact_sheet_tiles", "%llu frames", b.contactSheetTiles());
  }
  if (c.blackbox_dir) {
    const fw::rec::BlackBoxCounters bc = b.blackBoxCounters();
    const app::BlackBoxPlan& bp = b.blackBoxPlan();
    b.lastBlackBoxDump(txt.last_dump, sizeof txt.last_dump);
    SummaryPart& p = sum.add(SummaryPart::kObject, "black_box");
    std::snprintf(p.lead, sizeof p.lead, "  black box %s: ", c.blackbox_dir);
    p.rows.u(R | T, "triggers", "%llu triggers", bc.triggers)
        .u(R | T, "coalesced", "(%llu coalesced", bc.coalesced, " ")
        .u(T, nullptr, "%llu refused)", bc.refused)
        .u(R | T, "dumps", "%llu dumps", bc.dumps)
        .s(R | (txt.last_dump[0] ? T : 0), "last_dump", "last %s", txt.last_dump)
        .u(T, nullptr, "frames kept %llu", bc.history_frames, "; ")
        .u(R | T, "frames_dropped", "dropped %llu", bc.frames_dropped);
    SummaryPart& m = sum.add(SummaryPart::kObject, "black_box");
    std::snprintf(m.lead, sizeof m.lead, "  black box memory: ");
    m.rows.f(R | T, "seconds", "%.1f s", double(bp.seconds))
        .u(T, nullptr, "of %llu", hal.tof_width, " ")
        .u(T, nullptr, "x%llu frames guaranteed", hal.tof_height, "")
        .scaled(R | T, "history_bytes", "(%.1f MiB history", bp.history_bytes, 1 / 1048576.0, " ")
        .scaled(R | T, "prefix_bytes", "+ %.1f MiB prefix", bp.prefix_bytes, 1 / 1048576.0, " ")
        .s(T, nullptr, "%s)", bp.capped ? ", cut to the memory cap" : "", "")
        .b(R, "capped", bp.capped);
  }
}

// The exit summary: each counter named once, in one table per text line; the text on stderr and the same
// tables, in the same order, as one JSON object on stdout.
void reportRun(const RunSetup& s, boards::System& b, double wall) {
  auto txt = std::make_unique<SummaryText>();
  Summary sum;
  addTimingParts(sum, *txt, s, b, wall);
  addResultParts(sum, *txt, b);
  addDeviceParts(sum, s, b);
  addOutputParts(sum, *txt, s, b);
  // The health last: its JSON object also lists the threads.
  const rt::health::Supervisor& hs = b.supervisor();
  const rt::health::HealthCounters& hc = hs.counters();
  SummaryPart& health = sum.add(SummaryPart::kObject, "health");
  health.json = false;  // written below, with the threads
  std::snprintf(health.lead, sizeof health.lead, "  health: ");
  health.rows.s(R | T, "state", "%s", rt::health::stateName(b.lastHealth().state))
      .u(R | T, "checks", "checks %llu", hc.checks, "; ")
      .u(R | T, "kicks_withheld", "kicks withheld %llu", hc.kicks_withheld)
      .u(R | T, "systemd_kicks", "WATCHDOG=1 sent %llu", hc.systemd_kicks)
      .u(R | T, "watchdog_kicks", "hardware keepalives %llu", hc.watchdog_kicks)
      .u(R | T, "heartbeat_toggles", "heartbeat toggles %llu", hc.heartbeat_toggles)
      .u(R | T, "warnings", "warnings %llu", hc.warnings)
      .u(R | T, "fatals", "fatals %llu", hc.fatals)
      .u(R | T, "output_errors", "output errors %llu", hc.output_errors)
      .b(R, "previous_boot_watchdog_reset", hs.previousBootWasWatchdogReset());

  sum.writeText(stderr);
  if (hs.previousBootWasWatchdogReset()) std::fputs("  health: the previous boot ended in a watchdog reset\n", stderr);
  Json j(stdout);
  j.beginObject();
  sum.writeJson(j);
  j.beginObject("health");
  health.rows.writeJson(j, R);
  j.beginArray("threads");
  for (uint32_t t = 0; t < hs.threadCount(); ++t) {
    const rt::health::ThreadHealth th = hs.thread(static_cast<rt::health::ThreadId>(t));
    j.beginObject().kv("name", th.name).kv("level", rt::health::levelName(th.level)).kv("beats", th.beats);
    j.kv("warnings", th.warnings).kv("fatals", th.fatals).kv("hang_injected", th.hang_injected).endObject();
  }
  j.endArray().endObject();
  j.endObject();
  j.line();
}

// A maintainer tool that did not do what was asked exits 1: a fixed-length run that ended early (a signal),
// or output the run was asked to write that did not reach its file. An endless run (--frames 0) ends on a
// signal by design.
int runExitCode(const RunSetup& s, boards::System& b) {
  int rc = 0;
  const uint64_t ran = b.executive().counters().frames;
  if (s.frames > 0 && ran < s.frames) {
    const int sig = g_stop_signal.load();
    std::fprintf(stderr, "backreach run: %llu of the %u frames asked for ran (%s)\n",
                 static_cast<unsigned long long>(ran), s.frames, sig ? strsignal(sig) : "stopped early");
    rc = 1;
  }
  uint64_t failed_writes = 0;
  if (const fw::log::MissLogWriter* log = b.log())
    failed_writes += log->counters().write_errors + log->counters().summary_errors;
  if (s.c.record_path) failed_writes += b.recorderCounters().write_errors;
  if (s.c.blackbox_dir) failed_writes += b.blackBoxCounters().dump_failures;
  const app::RenderFaults render_faults = b.renderFaults();
  failed_writes += render_faults.video_failures + render_faults.snapshot_failures;
  if (failed_writes > 0) {
    std::fprintf(
        stderr,
        "backreach run: %llu writes failed (deadline log, recording, black box, video or snapshots: see above)\n",
        static_cast<unsigned long long>(failed_writes));
    rc = 1;
  }
  return rc;
}

}  // namespace

int cmdRun(int argc, char** argv) {
  auto s = std::make_unique<RunSetup>();
  loadRunConfig(argc, argv, *s);
  const int prc = parseRunOptions(argc, argv, *s);
  if (prc >= 0) return prc;
  auto b = std::make_unique<boards::System>();
  const int src = startBoard(*s, *b);
  if (src >= 0) return src;
  double wall = 0;
  if (watchRun(*s, *b, wall) != fw::Status::Ok) {
    if (b->renderError()[0]) std::fprintf(stderr, "backreach run: %s\n", b->renderError());
    else std::fprintf(stderr, "backreach run: recording: %s\n", b->recorderError());
    return 1;
  }
  reportRun(*s, *b, wall);
  return runExitCode(*s, *b);
}

}  // namespace cli
