// The TOML configuration loader (config_file.hpp; every key in CONFIG.md).
//
// toml++ is used header-only with exceptions off, in this translation unit only: nothing else in the
// firmware sees its headers, and its parser (which allocates) runs at start-up only. With
// TOML_EXCEPTIONS=0 toml::parse returns a parse_result holding either the table or the error with its
// source position, which is exactly what the firmware's no-exception rule needs.
//
// The file is checked in passes that each collect every error they find: (1) the syntax check, first by
// our strict recogniser (toml_syntax.hpp: toml++ 3.3.0 aborts on some malformed files), then by toml++
// (each stops at the first syntax error, so there is at most one); (2) a walk over the document against the
// schema below, reporting unknown tables and keys with a "did you mean"; (3) the typed readers, one per
// key, with ranges; (4) cross checks (calibration the kiosk cannot run without, implausible poses, what
// SimBoard::init would refuse). All passes work on a copy of the output; it is copied back only when no
// error was found.
#include "firmware/config/config_file.hpp"
#include "firmware/config/last_good.hpp"
#include "firmware/config/schema.hpp"
#include "firmware/config/toml_syntax.hpp"

#define TOML_HEADER_ONLY 1
#define TOML_EXCEPTIONS 0
#define TOML_ENABLE_FORMATTERS 0  // writeConfig prints its own TOML
#include <toml++/toml.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "rt_pipeline/params.hpp"
#include "rt_pipeline/worker_pool.hpp"

namespace fw::config {

// ---- Poses -----------------------------------------------------------------------------------------------

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// Q = Rz(c) * Ry(b) * Rx(a), row-major, in double.
void rotZYX(double a, double b, double c, double q[3][3]) {
  const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b), cc = std::cos(c),
               sc = std::sin(c);
  q[0][0] = cc * cb, q[0][1] = cc * sb * sa - sc * ca, q[0][2] = cc * sb * ca + sc * sa;
  q[1][0] = sc * cb, q[1][1] = sc * sb * sa + cc * ca, q[1][2] = sc * sb * ca - cc * sa;
  q[2][0] = -sb, q[2][1] = cb * sa, q[2][2] = cb * ca;
}

// Angle in degrees, normalised to (-180, 180], with tiny values and -0 written as 0.
double normDeg(double d) {
  while (d > 180.0) d -= 360.0;
  while (d <= -180.0) d += 360.0;
  if (std::fabs(d) < 1e-9) d = 0.0;
  return d;
}

}  // namespace

hal::Pose poseFromSpec(const PoseSpec& s) {
  double q[3][3];
  rotZYX(s.rotation_deg[0] * kDeg, s.rotation_deg[1] * kDeg, s.rotation_deg[2] * kDeg, q);
  hal::Pose p;
  for (int i = 0; i < 3; ++i) {  // R = Q * diag(1, -1, 1): the camera's y (down) becomes the upright frame's -y
    p.r[i][0] = static_cast<float>(q[i][0]);
    p.r[i][1] = static_cast<float>(-q[i][1]);
    p.r[i][2] = static_cast<float>(q[i][2]);
  }
  p.t = hal::Vec3{s.position_m[0], s.position_m[1], s.position_m[2]};
  return p;
}

PoseSpec specFromPose(const hal::Pose& p) {
  double q[3][3];
  for (int i = 0; i < 3; ++i) {
    q[i][0] = p.r[i][0];
    q[i][1] = -static_cast<double>(p.r[i][1]);
    q[i][2] = p.r[i][2];
  }
  // Z-Y-X Euler angles. Two solutions exist (b and 180 - b); the one with the smaller angles is written, so
  // a webcam looking at the viewer reads [0, 180, 0] rather than the equal [180, 0, 180].
  double a, b, c;
  const double s = std::fmax(-1.0, std::fmin(1.0, -q[2][0]));
  if (std::fabs(s) > 0.9999995) {  // gimbal lock: only a - c (or a + c) is defined; take c = 0
    b = s > 0 ? kPi / 2 : -kPi / 2;
    c = 0;
    a = std::atan2(-q[1][2], q[1][1]);
  } else {
    b = std::asin(s);
    a = std::atan2(q[2][1], q[2][2]);
    c = std::atan2(q[1][0], q[0][0]);
  }
  double sol[2][3] = {
      {normDeg(a / kDeg),       normDeg(b / kDeg),       normDeg(c / kDeg)      },
      {normDeg(a / kDeg + 180), normDeg(180 - b / kDeg), normDeg(c / kDeg + 180)}
  };
  auto cost = [](const double* v) { return std::fabs(v[0]) + std::fabs(v[1]) + std::fabs(v[2]); };
  const double* best = cost(sol[1]) + 1e-6 < cost(sol[0]) ? sol[1] : sol[0];
  PoseSpec out;
  for (int i = 0; i < 3; ++i) out.rotation_deg[i] = static_cast<float>(best[i]);
  out.position_m[0] = p.t.x, out.position_m[1] = p.t.y, out.position_m[2] = p.t.z;
  return out;
}

namespace {

// ---- Errors ----------------------------------------------------------------------------------------------

struct Pos {
  uint32_t line = 0, col = 0;
  bool known() const { return line > 0; }
};
Pos posOf(const toml::source_region& r) { return {r.begin.line, r.begin.column}; }

// Collects every error, then hands them out sorted by position (errors without one last), so a maintainer
// reads them top to bottom; the passes find them in another order (toml++ keeps a table's keys sorted).
class Errors {
 public:
  Errors(const char* name, fw::ErrorText* out, uint32_t cap) : name_(name), out_(out), cap_(out ? cap : 0) {}

  void add(Pos p, const char* fmt, ...) __attribute__((format(printf, 3, 4))) {
    Entry e;
    e.pos = p;
    if (p.known()) e.error.append("%s:%u:%u: ", name_, p.line, p.col);
    else e.error.append("%s: ", name_);
    va_list ap;
    va_start(ap, fmt);
    e.error.vappend(fmt, ap);
    va_end(ap);
    entries_.push_back(e);
  }
  //! Writes the errors out, sorted, each with the load's Status `s`, and returns `s`; when there are more
  //! than fit, the last slot says how many were left out.
  fw::Status finish(fw::Status s, uint32_t* n_errors) {
    std::stable_sort(entries_.begin(), entries_.end(), [](const Entry& a, const Entry& b) {
      const uint64_t ka = a.pos.known() ? (uint64_t{a.pos.line} << 32 | a.pos.col) : ~uint64_t{0};
      const uint64_t kb = b.pos.known() ? (uint64_t{b.pos.line} << 32 | b.pos.col) : ~uint64_t{0};
      return ka < kb;
    });
    const uint32_t found = found_count();
    uint32_t stored = found < cap_ ? found : cap_;
    for (uint32_t i = 0; i < stored; ++i) {
      out_[i] = entries_[i].error;
      out_[i].status = s;
    }
    if (found > stored && stored > 0)
      (void)out_[stored - 1].set(s, "%s: %u more errors not shown", name_, found - stored + 1);
    if (n_errors) *n_errors = stored;
    return s;
  }
  uint32_t found() const { return found_count(); }

 private:
  struct Entry {
    Pos pos;
    fw::ErrorText error;
  };
  uint32_t found_count() const { return static_cast<uint32_t>(entries_.size()); }

  const char* name_;
  fw::ErrorText* out_;
  uint32_t cap_;
  std::vector<Entry> entries_;  // start-up only
};

// ---- Schema ----------------------------------------------------------------------------------------------

constexpr const char* kBoardNames[] = {"sim", "kiosk"};
constexpr const char* kTofDrivers[] = {"usb", "uvc", "kinect2"};
constexpr const char* kInfraredNames[] = {"auto", "off"};                       // BoardSettings::Uvc::Infrared order
constexpr const char* kOutputNames[] = {"none", "headless", "kms"};             // BoardSettings::Display order
constexpr const char* kAnaglyphNames[] = {"masks", "dubois", "left", "right"};  // BoardSettings::Render::Anaglyph order
constexpr const char* kDownsampleNames[] = {"none", "2x2", "adaptive"};         // rt::DownsampleMode order
constexpr const char* kRuleNames[] = {"largest", "nearest", "volume"};          // rt::ClusterRule order

// How a key's field is held: the reader and writer convert through this.
enum class Store : uint8_t { Bool, Int, F32, Chars, Vec3, Pose };
struct Storage {
  Store kind;
  uint8_t bytes_int;  // Int: 1, 2, 4 or 8 bytes
  bool is_signed;     // Int
  uint32_t bytes;     // Chars: the buffer's capacity
};
template <typename T>
constexpr Storage storageOf() {
  using U = std::remove_cv_t<T>;
  if constexpr (std::is_same_v<U, bool>) return {Store::Bool, 0, false, 0};
  else if constexpr (std::is_same_v<U, float>) return {Store::F32, 0, false, 0};
  else if constexpr (std::is_enum_v<U>) {
    using I = std::underlying_type_t<U>;
    return {Store::Int, sizeof(I), std::is_signed_v<I>, 0};
  } else if constexpr (std::is_integral_v<U>) return {Store::Int, sizeof(U), std::is_signed_v<U>, 0};
  else if constexpr (std::is_array_v<U> && std::is_same_v<std::remove_extent_t<U>, char>)
    return {Store::Chars, 0, false, static_cast<uint32_t>(std::extent_v<U>)};
  else if constexpr (std::is_same_v<U, hal::Vec3>) return {Store::Vec3, 0, false, 0};
  else {
    static_assert(std::is_same_v<U, hal::Pose>, "a configuration field of a type the schema does not hold");
    return {Store::Pose, 0, false, 0};
  }
}

struct Names {
  const char* const* names;
  uint32_t n;
};
template <size_t N>
constexpr Names namesOf(const char* const (&a)[N]) {
  return {a, static_cast<uint32_t>(N)};
}
constexpr Names namesOf(std::nullptr_t) { return {nullptr, 0}; }

struct Key {
  KeyInfo info;
  Storage store;
  void* (*field)(ConfigValues&);
  const void* fieldOf(const ConfigValues& c) const { return field(const_cast<ConfigValues&>(c)); }
};

// One key: section, key, type, lo, hi, unit (as the errors say it), allowed names (Choice; else nullptr), the
// field of ConfigValues that holds it, one line of documentation (CONFIG.md has the full text).
#define FW_KEY(SEC, KEY, TYPE, LO, HI, UNIT, NAMES, FIELD, DOC)                                                  \
  Key {                                                                                                          \
    KeyInfo{SEC, KEY, KeyType::TYPE, double(LO), double(HI), UNIT, namesOf(NAMES).names, namesOf(NAMES).n, DOC}, \
        storageOf<std::remove_reference_t<decltype(std::declval<ConfigValues&>().FIELD)>>(),                     \
        [](ConfigValues& c) -> void* { return &c.FIELD; }                                                        \
  }

// Every key, in file order (the order `config show` prints them). Keep one key a line.
// clang-format off
const Key kSchema[] = {
  FW_KEY("board", "name", Choice, 0, 0, "", kBoardNames, board_name, "sim: the simulated ToF camera; kiosk: the camera tof.driver names"),
  FW_KEY("board", "frames", Int, 0, 100'000'000, "frames", nullptr, frames, "executive frames to run; 0: until SIGTERM/SIGINT"),
  FW_KEY("board", "paced", Bool, 0, 0, "", nullptr, paced, "every 45 ms; false: as fast as possible (sim only)"),
  FW_KEY("camera", "serial", String, 0, kUsbSerialChars, "", nullptr, board.usb.serial, "the USB ToF module to open; \"\": the first one found"),
  FW_KEY("camera.pose", "position_m", PosePosition, 0, 100, "m", nullptr, board.tof_to_display, "the ToF camera's optical centre in display coordinates"),
  FW_KEY("camera.pose", "rotation_deg", PoseRotation, 0, 360, "degrees", nullptr, board.tof_to_display, "the ToF camera's orientation (x, then y, then z)"),
  FW_KEY("camera.intrinsics", "fx", Number, 0, 100'000, "pixels", nullptr, board.uvc.intrinsics.fx, "depth stream focal length x; 0: not given (the USB module reports its own)"),
  FW_KEY("camera.intrinsics", "fy", Number, 0, 100'000, "pixels", nullptr, board.uvc.intrinsics.fy, "depth stream focal length y"),
  FW_KEY("camera.intrinsics", "cx", Number, 0, 8192, "pixels", nullptr, board.uvc.intrinsics.cx, "depth stream principal point x"),
  FW_KEY("camera.intrinsics", "cy", Number, 0, 8192, "pixels", nullptr, board.uvc.intrinsics.cy, "depth stream principal point y"),
  FW_KEY("tof", "driver", Choice, 0, 0, "", kTofDrivers, tof_driver, "the kiosk's ToF camera: the USB ToF module, a UVC depth camera or a Kinect v2"),
  FW_KEY("tof.uvc", "vid", Hex, 0, 0xffff, "", nullptr, board.uvc.vid, "the UVC camera's USB vendor id"),
  FW_KEY("tof.uvc", "pid", Hex, 0, 0xffff, "", nullptr, board.uvc.pid, "the UVC camera's USB product id"),
  FW_KEY("tof.uvc", "serial", String, 0, sizeof(BoardSettings::Uvc::serial) - 1, "", nullptr, board.uvc.serial, "the UVC camera's USB serial; \"\": the first matching camera"),
  FW_KEY("tof.uvc", "width", Int, 16, 8192, "pixels", nullptr, board.uvc.width, "wanted depth mode width (the nearest offered is used)"),
  FW_KEY("tof.uvc", "height", Int, 16, 8192, "pixels", nullptr, board.uvc.height, "wanted depth mode height"),
  FW_KEY("tof.uvc", "fps", Int, 1, 1000, "fps", nullptr, board.uvc.fps, "wanted frame rate (the nearest offered)"),
  FW_KEY("tof.uvc", "depth_unit_mm", Number, 0.001, 100.0, "mm", nullptr, board.uvc.depth_unit_mm, "one Z16 count in millimetres"),
  FW_KEY("tof.uvc", "infrared", Choice, 0, 0, "", kInfraredNames, board.uvc.infrared, "the camera's infrared stream as the amplitude plane"),
  FW_KEY("tof.kinect2", "decimate", Bool, 0, 0, "", nullptr, board.kinect2.decimate, "decode every second row and column (256x212 instead of 512x424)"),
  FW_KEY("webcam", "device", Path, 0, 0, "", nullptr, webcam_device, "the viewer-facing V4L2 webcam; \"\": none"),
  FW_KEY("webcam.pose", "position_m", PosePosition, 0, 100, "m", nullptr, board.webcam.cam_to_display, "the webcam's optical centre in display coordinates"),
  FW_KEY("webcam.pose", "rotation_deg", PoseRotation, 0, 360, "degrees", nullptr, board.webcam.cam_to_display, "the webcam's orientation"),
  FW_KEY("webcam.intrinsics", "width", Int, 16, 8192, "pixels", nullptr, board.webcam.intrinsics.width, "the webcam intrinsics' image width"),
  FW_KEY("webcam.intrinsics", "height", Int, 16, 8192, "pixels", nullptr, board.webcam.intrinsics.height, "the webcam intrinsics' image height"),
  FW_KEY("webcam.intrinsics", "fx", Number, 1, 100'000, "pixels", nullptr, board.webcam.intrinsics.fx, "webcam focal length x"),
  FW_KEY("webcam.intrinsics", "fy", Number, 1, 100'000, "pixels", nullptr, board.webcam.intrinsics.fy, "webcam focal length y"),
  FW_KEY("webcam.intrinsics", "cx", Number, 0, 8192, "pixels", nullptr, board.webcam.intrinsics.cx, "webcam principal point x"),
  FW_KEY("webcam.intrinsics", "cy", Number, 0, 8192, "pixels", nullptr, board.webcam.intrinsics.cy, "webcam principal point y"),
  FW_KEY("display", "width_m", Number, 0.05, 3.0, "m", nullptr, board.display_width_m, "the display's visible width"),
  FW_KEY("display", "height_m", Number, 0.05, 3.0, "m", nullptr, board.display_height_m, "the display's visible height"),
  FW_KEY("display", "output", Choice, 0, 0, "", kOutputNames, board.display, "where rendered frames go"),
  FW_KEY("display", "drm_device", Path, 0, 0, "", nullptr, drm_device, "the DRM card for output = \"kms\""),
  FW_KEY("display", "anaglyph", Choice, 0, 0, "", kAnaglyphNames, board.render.anaglyph, "red/cyan colour masks or Dubois' matrices"),
  FW_KEY("executive", "rt_priority", Int, 0, 99, "", nullptr, board.rt_priority, "SCHED_FIFO priority of the executive; 0: normal scheduling"),
  FW_KEY("executive", "lock_memory", Bool, 0, 0, "", nullptr, board.lock_memory, "mlockall at start"),
  FW_KEY("executive", "start_timeout_s", Seconds, 10.0, 3'600.0, "s", nullptr, board.start_timeout_ns, "start-up (the renderer's first frame, the executive's) must end within this"),
  FW_KEY("pipeline", "amplitude_min", Int, 0, 65535, "", nullptr, board.pipeline.amplitude_min, "weak-pixel threshold"),
  FW_KEY("pipeline", "min_range_m", Number, 0.0, 10.0, "m", nullptr, board.pipeline.min_range_m, "range gate on z: nearest"),
  FW_KEY("pipeline", "max_range_m", Number, 0.1, 10.0, "m", nullptr, board.pipeline.max_range_m, "range gate on z: farthest"),
  FW_KEY("pipeline", "background", Bool, 0, 0, "", nullptr, board.pipeline.background, "z-test against the learned static background"),
  FW_KEY("pipeline", "background_frames", Int, 1, 1000, "frames", nullptr, board.pipeline.background_frames, "frames accumulated for the background"),
  FW_KEY("pipeline", "background_margin_m", Number, 0.0, 1.0, "m", nullptr, board.pipeline.background_margin_m, "foreground iff z < background - margin"),
  FW_KEY("pipeline", "downsample", Choice, 0, 0, "", kDownsampleNames, board.pipeline.downsample, "down-sampling of the pixel stage"),
  FW_KEY("pipeline", "point_budget", Int, 100, cfg::kMaxPointBudget, "points", nullptr, board.pipeline.point_budget, "most points handed to the neighbour search"),
  FW_KEY("pipeline", "k", Int, 1, cfg::kMaxK, "", nullptr, board.pipeline.k, "neighbours per point"),
  FW_KEY("pipeline", "k0", Int, 0, cfg::kMaxK - 1, "", nullptr, board.pipeline.k0, "nearest neighbours ignored by the outlier removal"),
  FW_KEY("pipeline", "alpha", Number, -10.0, 10.0, "", nullptr, board.pipeline.alpha, "discard if D_i > mean(D) + alpha * std(D)"),
  FW_KEY("pipeline", "cluster_tolerance_m", Number, 0.001, 1.0, "m", nullptr, board.pipeline.cluster_tolerance_m, "clustering distance"),
  FW_KEY("pipeline", "min_cluster_points", Int, 1, cfg::kMaxPointBudget, "points", nullptr, board.pipeline.min_cluster_points, "smaller clusters are counted, not reported"),
  FW_KEY("pipeline", "rule", Choice, 0, 0, "", kRuleNames, board.pipeline.rule, "which cluster is the hand"),
  FW_KEY("pipeline", "volume_min_m", Vec3, 0, 10.0, "m", nullptr, board.pipeline.volume.min, "the interaction volume's low corner (display coordinates)"),
  FW_KEY("pipeline", "volume_max_m", Vec3, 0, 10.0, "m", nullptr, board.pipeline.volume.max, "the interaction volume's high corner"),
  FW_KEY("pipeline", "min_hand_points", Int, 3, cfg::kMaxPointBudget, "points", nullptr, board.pipeline.min_hand_points, "fewer: no hand"),
  FW_KEY("pipeline", "min_hand_size_m", Number, 0.0, 1.0, "m", nullptr, board.pipeline.min_hand_size_m, "a smaller cluster (bounding-box diagonal) is not a hand"),
  FW_KEY("pipeline", "tracking", Bool, 0, 0, "", nullptr, board.pipeline.tracking, "tracking by detection"),
  FW_KEY("pipeline", "gate_m", Number, 0.001, 10.0, "m", nullptr, board.pipeline.gate_m, "clusters this far from the last hand are not preferred"),
  FW_KEY("pipeline", "lost_after_frames", Int, 1, 1000, "frames", nullptr, board.pipeline.lost_after_frames, "frames without a detection before the track is lost"),
  FW_KEY("pipeline", "workers", Int, 0, rt::WorkerPool::kMaxWorkers, "threads", nullptr, board.workers, "detection worker threads; 0: the board's cores minus I/O and rendering"),
  FW_KEY("pipeline", "adaptive_budget", Bool, 0, 0, "", nullptr, board.point_budget.adaptive, "the point budget follows the detection's measured time"),
  FW_KEY("pipeline", "min_points", Int, 100, cfg::kMaxPointBudget, "points", nullptr, board.point_budget.min_points, "the adaptive budget's floor"),
  FW_KEY("physics", "enabled", Bool, 0, 0, "", nullptr, board.physics, "the wall of dice"),
  FW_KEY("log", "deadline_log", Path, 0, 0, "", nullptr, deadline_log, "deadline-miss records; \"\": none"),
  FW_KEY("log", "journal", Bool, 0, 0, "", nullptr, board.journal, "aggregated summaries to the journal"),
  FW_KEY("log", "journal_interval_s", Seconds, 1.0, 86'400.0, "s", nullptr, board.journal_interval_ns, "between journal summaries"),
  FW_KEY("log", "blackbox_dir", Path, 0, 0, "", nullptr, blackbox_dir, "the black box's folder; \"\": off"),
  FW_KEY("log", "blackbox_memory_mb", Int, 16, 65'536, "MiB", nullptr, board.blackbox_memory_mb, "the black box's memory cap; the seconds kept follow the camera's mode"),
  FW_KEY("health", "watchdog_device", Path, 0, 0, "", nullptr, watchdog_device, "the hardware watchdog to kick; \"\": none"),
  FW_KEY("health", "watchdog_timeout_s", Int, 1, 600, "s", nullptr, board.watchdog_timeout_s, "the hardware watchdog's timeout"),
  FW_KEY("health", "gpio_chip", Path, 0, 0, "", nullptr, gpio_chip, "the GPIO chip of the heartbeat and LED lines; \"\": none"),
  FW_KEY("health", "heartbeat_line", Int, 0, 1023, "", nullptr, board.heartbeat_offset, "toggled after every healthy frame"),
  FW_KEY("health", "led_line", Int, 0, 1023, "", nullptr, board.led_offset, "the status LED"),
  FW_KEY("health", "executive_fatal_ms", Int, 100, 60'000, "ms", nullptr, board.executive_fatal_ms, "the frame executive's heartbeat older than this: hung"),
  FW_KEY("health", "min_fatal_ms", Int, 0, 60'000, "ms", nullptr, board.min_fatal_ms, "every supervised thread's fatal threshold at least this; 0: their own"),
  FW_KEY("output", "video", Path, 0, 0, "", nullptr, video_path, "Y4M of every rendered frame"),
  FW_KEY("output", "snapshots", Path, 0, 0, "", nullptr, snapshot_dir, "PNG snapshots folder"),
  FW_KEY("output", "snapshot_every", Int, 1, 100'000, "frames", nullptr, board.snapshot_every, "one snapshot every N frames"),
  FW_KEY("output", "contact_sheet", Path, 0, 0, "", nullptr, contact_sheet_path, "a PNG grid of the snapshot frames"),
  FW_KEY("output", "record", Path, 0, 0, "", nullptr, record_path, "record every sensor frame for backreach replay"),
  FW_KEY("calibration", "on_start", Bool, 0, 0, "", nullptr, board.calibration.on_start, "calibrate the ToF camera's pose before the game (touched targets)"),
  FW_KEY("calibration", "output", Path, 0, 0, "", nullptr, calibration_output, "the calibrated configuration's file; \"\": FILE.calibrated"),
  FW_KEY("calibration", "columns", Int, 2, 8, "", nullptr, board.calibration.columns, "targets per depth: columns"),
  FW_KEY("calibration", "rows", Int, 2, 8, "", nullptr, board.calibration.rows, "targets per depth: rows"),
  FW_KEY("calibration", "depth_near_m", Number, 0.0, 3.0, "m", nullptr, board.calibration.depth_near_m, "a depth guide's near depth; 0 (both): targets on the glass"),
  FW_KEY("calibration", "depth_far_m", Number, 0.0, 3.0, "m", nullptr, board.calibration.depth_far_m, "a depth guide's far depth"),
  FW_KEY("calibration", "hold_s", Number, 0.1, 10.0, "s", nullptr, board.calibration.hold_s, "a fingertip held still this long is taken"),
  FW_KEY("calibration", "width_m", Number, 0.0, 5.0, "m", nullptr, board.calibration.width_m, "the targets' area; 0: the display's width"),
  FW_KEY("calibration", "height_m", Number, 0.0, 5.0, "m", nullptr, board.calibration.height_m, "the targets' area; 0: the display's height"),
  FW_KEY("calibration", "strays", Int, 0, 8, "frames", nullptr, board.calibration.strays, "frames in a row whose fingertip jumps away, dropped without starting the hold over"),
  FW_KEY("calibration", "finger_radius_mm", Number, 4.0, 30.0, "mm", nullptr, board.calibration.finger_radius_mm, "the fingertip's radius (its end is fitted as a sphere of it)"),
};
// clang-format on
#undef FW_KEY

// A section is a table that holds keys, or one that holds such a table ("camera" for "camera.pose").
bool isSection(std::string_view s) {
  for (const Key& k : kSchema) {
    const std::string_view sec = k.info.section;
    if (sec == s || (sec.size() > s.size() && sec.substr(0, s.size()) == s && sec[s.size()] == '.')) return true;
  }
  return false;
}
bool isKey(std::string_view section, std::string_view key) {
  for (const Key& k : kSchema)
    if (section == k.info.section && key == k.info.key) return true;
  return false;
}

// Levenshtein distance, capped (names are short).
uint32_t editDistance(std::string_view a, std::string_view b) {
  if (a.size() > 40 || b.size() > 40) return 99;
  uint32_t prev[41], cur[41];
  for (uint32_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (uint32_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (uint32_t j = 1; j <= b.size(); ++j) {
      const uint32_t sub = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0u : 1u);
      cur[j] = std::min(std::min(prev[j] + 1, cur[j - 1] + 1), sub);
    }
    std::memcpy(prev, cur, sizeof(uint32_t) * (b.size() + 1));
  }
  return prev[b.size()];
}
bool nearMiss(std::string_view typo, std::string_view name) {
  const uint32_t d = editDistance(typo, name);
  return d <= (name.size() <= 4 ? 1u : 2u);
}

// " (did you mean 'x'?)" or "".
std::string suggestKey(std::string_view section, std::string_view key) {
  const char* best = nullptr;
  uint32_t best_d = 99;
  for (const Key& sk : kSchema) {
    const KeyInfo& k = sk.info;
    if (section == k.section && nearMiss(key, k.key) && editDistance(key, k.key) < best_d)
      best = k.key, best_d = editDistance(key, k.key);
  }
  if (best) return std::string(" (did you mean '") + best + "'?)";
  for (const Key& sk : kSchema)  // the right key in the wrong table
    if (const KeyInfo& k = sk.info; key == k.key) return std::string(" (it belongs in [") + k.section + "])";
  return "";
}
std::string suggestSection(std::string_view path) {
  const char* best = nullptr;
  uint32_t best_d = 99;
  for (const Key& k : kSchema) {  // each section once, at its first key
    const char* s = k.info.section;
    if (&k != kSchema && !std::strcmp(s, (&k - 1)->info.section)) continue;
    if (nearMiss(path, s) && editDistance(path, s) < best_d) best = s, best_d = editDistance(path, s);
  }
  return best ? std::string(" (did you mean [") + best + "]?)" : std::string();
}

const char* typeName(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a float";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::date: return "a date";
    case toml::node_type::time: return "a time";
    case toml::node_type::date_time: return "a date-time";
    case toml::node_type::none: break;
  }
  return "nothing";
}

// Pass 2: every table and key of the document must be in the schema.
void checkUnknown(const toml::table& t, const std::string& path, Errors& e) {
  for (auto&& [k, v] : t) {
    const std::string_view key = k.str();
    const std::string child = path.empty() ? std::string(key) : path + "." + std::string(key);
    if (isSection(child)) {
      if (const toml::table* sub = v.as_table()) checkUnknown(*sub, child, e);
      else e.add(posOf(k.source()), "%s: must be a table ([%s]), not %s", child.c_str(), child.c_str(), typeName(v));
      continue;
    }
    if (!path.empty() && isKey(path, key)) continue;  // its value is checked by the readers
    if (v.is_table() || path.empty()) {
      if (path.empty() && !v.is_table())
        e.add(posOf(k.source()), "unknown top-level key '%s': keys go in a table%s", child.c_str(),
              suggestKey("", key).c_str());
      else e.add(posOf(k.source()), "unknown table [%s]%s", child.c_str(), suggestSection(child).c_str());
    } else {
      e.add(posOf(k.source()), "unknown key '%s' in [%s]%s", std::string(key).c_str(), path.c_str(),
            suggestKey(path, key).c_str());
    }
  }
}

// ---- Typed readers (pass 3) ------------------------------------------------------------------------------

class Reader {
 public:
  Reader(const toml::table& root, Errors& e) : root_(root), e_(e) {}

  const toml::table* section(const char* sec) const { return root_.at_path(sec).as_table(); }
  const toml::node* node(const char* sec, const char* key) const {
    const toml::table* t = section(sec);
    return t ? t->get(key) : nullptr;
  }
  bool has(const char* sec, const char* key) const { return node(sec, key) != nullptr; }
  //! Where to point an error about `sec.key`: the value, else its table, else `fallback`.
  Pos where(const char* sec, const char* key, Pos fallback = {}) const {
    if (const toml::node* n = key ? node(sec, key) : nullptr) return posOf(n->source());
    if (const toml::table* t = section(sec)) {
      const Pos p = posOf(t->source());
      if (p.known()) return p;
    }
    return fallback;
  }

  bool boolean(const char* sec, const char* key, bool& out) {
    const toml::node* n = node(sec, key);
    if (!n) return false;
    if (const auto* b = n->as_boolean()) {
      out = b->get();
      return true;
    }
    return typeError(n, sec, key, "true or false");
  }

  bool integer(const char* sec, const char* key, int64_t lo, int64_t hi, int64_t& out, const char* unit = "") {
    const toml::node* n = node(sec, key);
    if (!n) return false;
    const auto* i = n->as_integer();
    if (!i) return typeError(n, sec, key, "an integer");
    const int64_t v = i->get();
    if (v < lo || v > hi) {
      e_.add(posOf(n->source()), "%s.%s: %lld is out of range %lld..%lld%s%s", sec, key, static_cast<long long>(v),
             static_cast<long long>(lo), static_cast<long long>(hi), unit[0] ? " " : "", unit);
      return false;
    }
    out = v;
    return true;
  }
  template <typename T>
  bool uint(const char* sec, const char* key, int64_t lo, int64_t hi, T& out, const char* unit = "") {
    int64_t v = 0;
    if (!integer(sec, key, lo, hi, v, unit)) return false;
    out = static_cast<T>(v);
    return true;
  }

  //! A number (integer or float) in [lo, hi].
  bool number(const char* sec, const char* key, double lo, double hi, double& out, const char* unit = "") {
    const toml::node* n = node(sec, key);
    if (!n) return false;
    double v = 0;
    if (!asNumber(*n, v)) return typeError(n, sec, key, "a number");
    if (!(v >= lo && v <= hi)) {
      e_.add(posOf(n->source()), "%s.%s: %g is out of range %g..%g%s%s", sec, key, v, lo, hi, unit[0] ? " " : "", unit);
      return false;
    }
    out = v;
    return true;
  }
  bool f32(const char* sec, const char* key, double lo, double hi, float& out, const char* unit = "") {
    double v = 0;
    if (!number(sec, key, lo, hi, v, unit)) return false;
    out = static_cast<float>(v);
    return true;
  }

  //! A string of at most max_len characters (no NUL) into buf.
  bool string(const char* sec, const char* key, char* buf, size_t max_len) {
    const toml::node* n = node(sec, key);
    if (!n) return false;
    const auto* s = n->as_string();
    if (!s) return typeError(n, sec, key, "a string");
    const std::string& v = s->get();
    if (v.find('\0') != std::string::npos) {
      e_.add(posOf(n->source()), "%s.%s: contains a NUL character", sec, key);
      return false;
    }
    if (v.size() > max_len) {
      e_.add(posOf(n->source()), "%s.%s: %zu characters, at most %zu", sec, key, v.size(), max_len);
      return false;
    }
    std::memcpy(buf, v.data(), v.size());
    buf[v.size()] = 0;
    return true;
  }
  template <size_t N>
  bool path(const char* sec, const char* key, char (&buf)[N]) {
    return string(sec, key, buf, N - 1);
  }

  //! One of `names`; out gets its index.
  bool choice(const char* sec, const char* key, const char* const* names, size_t N, uint32_t& out) {
    const toml::node* n = node(sec, key);
    if (!n) return false;
    const auto* s = n->as_string();
    std::string list;
    for (size_t i = 0; i < N; ++i) list += std::string(i ? ", " : "") + "\"" + names[i] + "\"";
    if (!s) {
      e_.add(posOf(n->source()), "%s.%s: expected one of %s, got %s", sec, key, list.c_str(), typeName(*n));
      return false;
    }
    const std::string& v = s->get();
    for (size_t i = 0; i < N; ++i)
      if (v == names[i]) {
        out = static_cast<uint32_t>(i);
        return true;
      }
    const char* near = nullptr;
    for (size_t i = 0; i < N && !near; ++i)
      if (nearMiss(v, names[i])) near = names[i];
    e_.add(posOf(n->source()), "%s.%s: \"%s\" is not one of %s%s%s%s", sec, key, v.c_str(), list.c_str(),
           near ? " (did you mean \"" : "", near ? near : "", near ? "\"?)" : "");
    return false;
  }

  //! An array of exactly three finite numbers, each in [-lim, lim].
  bool vec3(const char* sec, const char* key, double lim, float out[3], const char* what, const char* unit) {
    const toml::node* n = node(sec, key);
    if (!n) return false;
    const toml::array* a = n->as_array();
    if (!a) return typeError(n, sec, key, what);
    if (a->size() != 3) {
      e_.add(posOf(n->source()), "%s.%s: expected %s, got %zu element%s", sec, key, what, a->size(),
             a->size() == 1 ? "" : "s");
      return false;
    }
    float v[3];
    bool ok = true;
    for (size_t i = 0; i < 3; ++i) {
      const toml::node* elp = a->get(i);
      if (!elp) return false;  // cannot happen: i < size()
      const toml::node& el = *elp;
      double d = 0;
      if (!asNumber(el, d)) {
        e_.add(posOf(el.source()), "%s.%s: element %zu is %s, expected a number", sec, key, i + 1, typeName(el));
        ok = false;
      } else if (!std::isfinite(d)) {
        e_.add(posOf(el.source()), "%s.%s: element %zu is not finite (%g)", sec, key, i + 1, d);
        ok = false;
      } else if (std::fabs(d) > lim) {
        e_.add(posOf(el.source()), "%s.%s: element %zu = %g is out of range -%g..%g %s", sec, key, i + 1, d, lim, lim,
               unit);
        ok = false;
      } else {
        v[i] = static_cast<float>(d);
      }
    }
    if (!ok) return false;
    for (int i = 0; i < 3; ++i) out[i] = v[i];
    return true;
  }

  Errors& errors() { return e_; }

 private:
  static bool asNumber(const toml::node& n, double& out) {
    if (const auto* i = n.as_integer()) {
      out = static_cast<double>(i->get());
      return true;
    }
    if (const auto* f = n.as_floating_point()) {
      out = f->get();
      return true;
    }
    return false;
  }
  bool typeError(const toml::node* n, const char* sec, const char* key, const char* want) {
    e_.add(posOf(n->source()), "%s.%s: expected %s, got %s", sec, key, want, typeName(*n));
    return false;
  }

  const toml::table& root_;
  Errors& e_;
};

// A field's integer, whatever its width and signedness.
int64_t getInt(const Storage& st, const void* f) {
  switch (st.bytes_int) {
    case 1: return st.is_signed ? int64_t{*static_cast<const int8_t*>(f)} : int64_t{*static_cast<const uint8_t*>(f)};
    case 2: return st.is_signed ? int64_t{*static_cast<const int16_t*>(f)} : int64_t{*static_cast<const uint16_t*>(f)};
    case 4: return st.is_signed ? int64_t{*static_cast<const int32_t*>(f)} : int64_t{*static_cast<const uint32_t*>(f)};
    default: return *static_cast<const int64_t*>(f);
  }
}
void setInt(const Storage& st, void* f, int64_t v) {
  switch (st.bytes_int) {
    case 1:
      st.is_signed ? void(*static_cast<int8_t*>(f) = static_cast<int8_t>(v))
                   : void(*static_cast<uint8_t*>(f) = static_cast<uint8_t>(v));
      break;
    case 2:
      st.is_signed ? void(*static_cast<int16_t*>(f) = static_cast<int16_t>(v))
                   : void(*static_cast<uint16_t*>(f) = static_cast<uint16_t>(v));
      break;
    case 4:
      st.is_signed ? void(*static_cast<int32_t*>(f) = static_cast<int32_t>(v))
                   : void(*static_cast<uint32_t*>(f) = static_cast<uint32_t>(v));
      break;
    default: *static_cast<int64_t*>(f) = v; break;
  }
}

// The file's value of one key, checked against its schema entry, into its field (left as it was when the
// key is absent or wrong). A pose's position_m and rotation_deg are each read over the pose's current
// value, so a table that gives one keeps the other.
void readKey(Reader& r, const Key& k, ConfigValues& c) {
  const KeyInfo& i = k.info;
  const char* sec = i.section;
  const char* key = i.key;
  void* f = k.field(c);
  switch (i.type) {
    case KeyType::Bool: r.boolean(sec, key, *static_cast<bool*>(f)); break;
    case KeyType::Int:
    case KeyType::Hex: {
      int64_t v = 0;
      if (r.integer(sec, key, static_cast<int64_t>(i.lo), static_cast<int64_t>(i.hi), v, i.unit)) setInt(k.store, f, v);
      break;
    }
    case KeyType::Number: r.f32(sec, key, i.lo, i.hi, *static_cast<float*>(f), i.unit); break;
    case KeyType::Seconds: {
      double s = 0;
      if (r.number(sec, key, i.lo, i.hi, s, i.unit)) *static_cast<int64_t*>(f) = std::llround(s * 1e9);
      break;
    }
    case KeyType::String: r.string(sec, key, static_cast<char*>(f), static_cast<size_t>(i.hi)); break;
    case KeyType::Path: r.string(sec, key, static_cast<char*>(f), k.store.bytes - 1); break;
    case KeyType::Choice: {
      uint32_t idx = 0;
      if (!r.choice(sec, key, i.names, i.n_names, idx)) break;
      if (k.store.kind == Store::Chars) std::snprintf(static_cast<char*>(f), k.store.bytes, "%s", i.names[idx]);
      else setInt(k.store, f, idx);
      break;
    }
    case KeyType::Vec3: {
      float v[3];
      if (r.vec3(sec, key, i.hi, v, "an array of 3 numbers [x, y, z]", i.unit))
        *static_cast<hal::Vec3*>(f) = hal::Vec3{v[0], v[1], v[2]};
      break;
    }
    case KeyType::PosePosition:
    case KeyType::PoseRotation: {
      hal::Pose& pose = *static_cast<hal::Pose*>(f);
      PoseSpec s = specFromPose(pose);
      const bool position = i.type == KeyType::PosePosition;
      if (r.vec3(sec, key, i.hi, position ? s.position_m : s.rotation_deg,
                 position ? "an array of 3 numbers [x, y, z]" : "an array of 3 numbers [rx, ry, rz]", i.unit))
        pose = poseFromSpec(s);
      break;
    }
  }
}

void readAll(Reader& r, LoadedConfig& c) {
  for (const Key& k : kSchema) readKey(r, k, c);
}

// Pass 4: what no single key can say. Values here are the effective ones (file over the base).
void crossCheck(Reader& r, const LoadedConfig& c) {
  Errors& e = r.errors();
  const BoardSettings& b = c.board;
  const bool kiosk = std::strcmp(c.board_name, "kiosk") == 0;
  const Pos at_name = r.where("board", "name");

  // Calibration the kiosk cannot run without: the defaults describe the simulated kiosk, not this one.
  if (kiosk) {
    struct Need {
      const char* sec;
      const char* key;
      const char* what;
    };
    const bool webcam = c.webcam_device[0] != 0;
    const Need needs[] = {
        {"camera.pose", "position_m",   "the ToF camera's position on the display"},
        {"camera.pose", "rotation_deg", "the ToF camera's orientation"            },
        {"display",     "width_m",      "the display's visible width"             },
        {"display",     "height_m",     "the display's visible height"            },
        {"webcam.pose", "position_m",   "the webcam's position on the display"    },
        {"webcam.pose", "rotation_deg", "the webcam's orientation"                }
    };
    for (const Need& n : needs) {
      if (!webcam && !std::strcmp(n.sec, "webcam.pose")) continue;
      if (r.has(n.sec, n.key)) continue;
      e.add(r.where(n.sec, nullptr, at_name),
            "missing calibration: %s.%s (%s) is required with board.name = \"kiosk\"%s; an installer measures it "
            "(firmware/config/CONFIG.md)",
            n.sec, n.key, n.what, !std::strcmp(n.sec, "webcam.pose") ? " and a webcam device" : "");
    }
  }

  // A UVC depth camera streams depth only: its intrinsics and depth unit come from the installer.
  if (kiosk && std::strcmp(c.tof_driver, "uvc") == 0) {
    const char* const keys[] = {"fx", "fy", "cx", "cy"};
    for (const char* k : keys)
      if (!r.has("camera.intrinsics", k))
        e.add(r.where("camera.intrinsics", nullptr, r.where("tof", "driver", at_name)),
              "missing calibration: camera.intrinsics.%s is required with tof.driver = \"uvc\" (the depth stream's "
              "intrinsics at its mode; firmware/config/CONFIG.md says where to read them)",
              k);
    if (!r.has("tof.uvc", "depth_unit_mm"))
      e.add(r.where("tof.uvc", nullptr, r.where("tof", "driver", at_name)),
            "missing calibration: tof.uvc.depth_unit_mm is required with tof.driver = \"uvc\" (1 for RealSense "
            "D4xx, 0.125 for SR30x)");
  }
  if (std::strcmp(c.tof_driver, "uvc") == 0 && !(b.uvc.intrinsics.fx > 0 && b.uvc.intrinsics.fy > 0) &&
      (r.has("camera.intrinsics", "fx") || r.has("camera.intrinsics", "fy")))
    e.add(r.where("camera.intrinsics", "fx"), "camera.intrinsics: fx and fy must be > 0 with tof.driver = \"uvc\"");

  // Poses: finite (checked per element) and plausibly close to the display.
  struct PoseCheck {
    const char* sec;
    const hal::Pose* pose;
    const char* what;
  };
  const PoseCheck poses[] = {
      {"camera.pose", &b.tof_to_display,        "ToF camera"},
      {"webcam.pose", &b.webcam.cam_to_display, "webcam"    }
  };
  for (const PoseCheck& pc : poses) {
    if (!r.has(pc.sec, "position_m") && !r.has(pc.sec, "rotation_deg")) continue;
    const float d = hal::norm(pc.pose->t);
    if (!(d <= 5.0f))
      e.add(r.where(pc.sec, "position_m"),
            "%s.position_m: the %s is %.2f m from the display's centre; more than 5 m "
            "is not plausible (metres, not millimetres?)",
            pc.sec, pc.what, static_cast<double>(d));
  }

  // What SimBoard::init refuses, reported here with a position.
  if (kiosk && !c.paced)
    e.add(r.where("board", "paced", at_name), "board.paced: the kiosk's USB camera runs paced only");
  const bool file_outputs = c.video_path[0] || c.snapshot_dir[0] || c.contact_sheet_path[0];
  if (b.display == BoardSettings::Display::Kms && file_outputs)
    e.add(r.where("display", "output"),
          "display.output: \"kms\" has no readback; [output] video, snapshots and "
          "contact_sheet need \"headless\" (or \"none\")");
  if (b.display == BoardSettings::Display::Kms && !c.drm_device[0])
    e.add(r.where("display", "drm_device"), "display.drm_device: needed with output = \"kms\"");
  if (std::strlen(c.webcam_device) > kMaxWebcamDeviceChars)
    e.add(r.where("webcam", "device"), "webcam.device: at most %u characters", kMaxWebcamDeviceChars);
  const BoardSettings::Webcam::Intrinsics& k = b.webcam.intrinsics;
  if (!(k.cx <= static_cast<float>(k.width) && k.cy <= static_cast<float>(k.height)))
    e.add(r.where("webcam.intrinsics", "cx"),
          "webcam.intrinsics: the principal point (%g, %g) lies outside the "
          "%ux%u image",
          static_cast<double>(k.cx), static_cast<double>(k.cy), k.width, k.height);
  if (c.gpio_chip[0] && b.heartbeat_offset == b.led_offset)
    e.add(r.where("health", "led_line"), "health.led_line: the heartbeat and LED lines must differ (both %u)",
          b.led_offset);
  const BoardSettings::Calibration& cal = b.calibration;
  if ((cal.depth_near_m > 0 || cal.depth_far_m > 0) && !(cal.depth_near_m > 0 && cal.depth_far_m > cal.depth_near_m))
    e.add(r.where("calibration", "depth_far_m"),
          "calibration: a depth guide needs 0 < depth_near_m < depth_far_m "
          "(both 0: targets on the glass)");
  fw::ErrorText what;
  if (rt::validate(b.pipeline, &what) != fw::Status::Ok)
    e.add(r.where("pipeline", nullptr), "pipeline: %s", !what.empty() ? what.text : "parameters out of range");
}

fw::Status parseText(std::string_view text, const char* name, LoadedConfig& out, fw::ErrorText* errors,
                     uint32_t max_errors, uint32_t* n_errors) {
  Errors e(name ? name : "config", errors, max_errors);
  // toml++ 3.3.0 asserts (or, with NDEBUG, assumes) on some malformed input: only text that the strict
  // recogniser accepts reaches it (toml_syntax.hpp).
  TomlSyntaxError se;
  if (!checkTomlSyntax(text, se)) {
    e.add(Pos{se.line, se.col}, "syntax error: %s", se.what);
    return e.finish(fw::Status::BadData, n_errors);
  }
  toml::parse_result res = toml::parse(text, std::string_view(name ? name : "config"));
  if (!res) {
    const toml::parse_error& pe = res.error();
    e.add(posOf(pe.source()), "syntax error: %.*s", static_cast<int>(pe.description().size()), pe.description().data());
    return e.finish(fw::Status::BadData, n_errors);
  }
  const toml::table& root = res.table();
  checkUnknown(root, "", e);
  auto tmp = std::make_unique<LoadedConfig>(out);  // start-up only: the heap is fine here
  Reader r(root, e);
  readAll(r, *tmp);
  crossCheck(r, *tmp);
  if (e.found() > 0) return e.finish(fw::Status::InvalidArg, n_errors);
  (void)e.finish(fw::Status::Ok, n_errors);
  out = *tmp;
  return fw::Status::Ok;
}

}  // namespace

fw::Status parseConfig(const char* text, const char* name, LoadedConfig& out, fw::ErrorText* errors,
                       uint32_t max_errors, uint32_t* n_errors) {
  if (n_errors) *n_errors = 0;
  if (!text) return fw::Status::InvalidArg;
  return parseText(std::string_view(text), name, out, errors, max_errors, n_errors);
}

namespace {
constexpr long kMaxConfigBytes = 1 << 20;  // a configuration is a few kB; refuse to slurp a wrong file
}  // namespace

fw::Status loadConfig(const char* path, LoadedConfig& out, fw::ErrorText* errors, uint32_t max_errors,
                      uint32_t* n_errors) {
  if (n_errors) *n_errors = 0;
  Errors e(path ? path : "(null)", errors, max_errors);
  if (!path) {
    e.add(Pos{}, "no configuration file named");
    return e.finish(fw::Status::InvalidArg, n_errors);
  }
  FILE* f = std::fopen(path, "rb");
  if (!f) {
    const int err = errno;
    e.add(Pos{}, "cannot open: %s", std::strerror(err));
    return e.finish(fw::Status::IoError, n_errors);
  }
  std::string text;
  char buf[4096];
  size_t got = 0;
  bool too_big = false;
  while ((got = std::fread(buf, 1, sizeof buf, f)) > 0) {
    text.append(buf, got);
    if (text.size() > static_cast<size_t>(kMaxConfigBytes)) {
      too_big = true;
      break;
    }
  }
  const bool read_error = std::ferror(f) != 0;
  const int err = errno;
  std::fclose(f);
  if (read_error) {
    e.add(Pos{}, "cannot read: %s", std::strerror(err));
    return e.finish(fw::Status::IoError, n_errors);
  }
  if (too_big) {
    e.add(Pos{}, "larger than %ld bytes: not a configuration file", kMaxConfigBytes);
    return e.finish(fw::Status::BadData, n_errors);
  }
  return parseText(text, path, out, errors, max_errors, n_errors);
}

// ---- writeConfig -----------------------------------------------------------------------------------------

namespace {

// The shortest decimal that reads back as the same float, always with a '.' or an exponent (a TOML float).
void putFloat(FILE* f, double v) {
  char s[40];
  for (int prec = 6; prec <= 9; ++prec) {
    std::snprintf(s, sizeof s, "%.*g", prec, v);
    if (static_cast<float>(std::strtod(s, nullptr)) == static_cast<float>(v)) break;
  }
  if (!std::strpbrk(s, ".eEn")) std::strcat(s, ".0");
  std::fputs(s, f);
}
// Pose values: six significant digits (1e-6 relative: well inside the 1e-5 the matrices are held to).
void putPoseNumber(FILE* f, float v) {
  char s[40];
  std::snprintf(s, sizeof s, "%.6g", static_cast<double>(v));
  if (!std::strcmp(s, "-0")) std::strcpy(s, "0");
  if (!std::strpbrk(s, ".eEn")) std::strcat(s, ".0");
  std::fputs(s, f);
}
void putString(FILE* f, const char* s) {
  std::fputc('"', f);
  for (const unsigned char* p = reinterpret_cast<const unsigned char*>(s); *p; ++p) {
    if (*p == '"' || *p == '\\') std::fprintf(f, "\\%c", *p);
    else if (*p < 0x20 || *p == 0x7f) std::fprintf(f, "\\u%04x", *p);
    else std::fputc(*p, f);
  }
  std::fputc('"', f);
}
void kvStr(FILE* f, const char* k, const char* v) {
  std::fprintf(f, "%s = ", k);
  putString(f, v);
  std::fputc('\n', f);
}
void kvBool(FILE* f, const char* k, bool v) { std::fprintf(f, "%s = %s\n", k, v ? "true" : "false"); }
void kvInt(FILE* f, const char* k, long long v) { std::fprintf(f, "%s = %lld\n", k, v); }
void kvFloat(FILE* f, const char* k, double v) {
  std::fprintf(f, "%s = ", k);
  putFloat(f, v);
  std::fputc('\n', f);
}
void kvVec(FILE* f, const char* k, const float* v, bool pose) {
  std::fprintf(f, "%s = [", k);
  for (int i = 0; i < 3; ++i) {
    if (i) std::fputs(", ", f);
    if (pose) putPoseNumber(f, v[i]);
    else putFloat(f, static_cast<double>(v[i]));
  }
  std::fputs("]\n", f);
}
const char* nameOf(const KeyInfo& i, int64_t idx) {
  return idx >= 0 && idx < static_cast<int64_t>(i.n_names) ? i.names[idx] : i.names[0];
}

void writeKey(FILE* f, const Key& k, const ConfigValues& c) {
  const KeyInfo& i = k.info;
  const void* v = k.fieldOf(c);
  switch (i.type) {
    case KeyType::Bool: kvBool(f, i.key, *static_cast<const bool*>(v)); break;
    case KeyType::Int: kvInt(f, i.key, getInt(k.store, v)); break;
    case KeyType::Hex:
      std::fprintf(f, "%s = 0x%04llx\n", i.key, static_cast<unsigned long long>(getInt(k.store, v)));
      break;
    case KeyType::Number: kvFloat(f, i.key, static_cast<double>(*static_cast<const float*>(v))); break;
    case KeyType::Seconds: kvFloat(f, i.key, static_cast<double>(*static_cast<const int64_t*>(v)) / 1e9); break;
    case KeyType::String:
    case KeyType::Path: {  // a field need not be NUL-terminated (the USB module's serial)
      std::string s(static_cast<const char*>(v), strnlen(static_cast<const char*>(v), k.store.bytes));
      kvStr(f, i.key, s.c_str());
      break;
    }
    case KeyType::Choice:
      kvStr(f, i.key, k.store.kind == Store::Chars ? static_cast<const char*>(v) : nameOf(i, getInt(k.store, v)));
      break;
    case KeyType::Vec3: {
      const hal::Vec3& p = *static_cast<const hal::Vec3*>(v);
      const float a[3] = {p.x, p.y, p.z};
      kvVec(f, i.key, a, false);
      break;
    }
    case KeyType::PosePosition:
    case KeyType::PoseRotation: {
      const PoseSpec s = specFromPose(*static_cast<const hal::Pose*>(v));
      kvVec(f, i.key, i.type == KeyType::PosePosition ? s.position_m : s.rotation_deg, true);
      break;
    }
  }
}

}  // namespace

void writeConfig(const LoadedConfig& c, FILE* f) {
  std::fputs("# backreach configuration (effective values; every key: firmware/config/CONFIG.md)\n", f);
  const char* section = "";
  for (const Key& k : kSchema) {
    if (std::strcmp(section, k.info.section) != 0) std::fprintf(f, "\n[%s]\n", section = k.info.section);
    writeKey(f, k, c);
  }
}

const char* keyTypeName(KeyType t) {
  switch (t) {
    case KeyType::Bool: return "bool";
    case KeyType::Int: return "integer";
    case KeyType::Hex: return "integer (hex)";
    case KeyType::Number: return "number";
    case KeyType::Seconds: return "number (seconds)";
    case KeyType::String: return "string";
    case KeyType::Path: return "string (path)";
    case KeyType::Choice: return "string (one of)";
    case KeyType::Vec3: return "[x, y, z]";
    case KeyType::PosePosition: return "[x, y, z]";
    case KeyType::PoseRotation: return "[rx, ry, rz]";
  }
  return "?";
}

bool writeConfigAtomically(const LoadedConfig& c, const char* path, const char* header, char* why, size_t why_chars) {
  // The text in memory first: it must load as the kiosk would load it (what `backreach config check` does)
  // before it takes the name, so a replaced file is never worse than the one it replaced.
  char* text = nullptr;
  size_t n = 0;
  FILE* f = open_memstream(&text, &n);
  if (f == nullptr) return std::snprintf(why, why_chars, "%s: cannot serialise: %s", path, std::strerror(errno)), false;
  if (header != nullptr) std::fprintf(f, "# %s\n", header);
  writeConfig(c, f);
  const bool serialised = std::fclose(f) == 0 && text != nullptr;
  const std::unique_ptr<char, void (*)(void*)> owned(text, std::free);
  if (!serialised) return std::snprintf(why, why_chars, "%s: cannot serialise the configuration", path), false;
  {
    auto check = std::make_unique<LoadedConfig>();
    fw::ErrorText errs[2];
    uint32_t n_err = 0;
    if (n > static_cast<size_t>(kMaxConfigBytes) ||
        parseText(std::string_view(text, n), path, *check, errs, 2, &n_err) != fw::Status::Ok) {
      return std::snprintf(why, why_chars, "the new configuration does not load back: %s",
                           n_err ? errs[0].text : "too large"),
             false;
    }
  }
  // PATH.tmp written, flushed and synced, then renamed over `path` (the state directory's writer).
  if (!writeFileAtomically(path, text, n))
    return std::snprintf(why, why_chars, "%s: cannot write: %s", path, std::strerror(errno)), false;
  return true;
}

uint32_t schemaKeyCount() { return static_cast<uint32_t>(sizeof kSchema / sizeof kSchema[0]); }
const KeyInfo& schemaKey(uint32_t i) { return kSchema[i < schemaKeyCount() ? i : 0].info; }

}  // namespace fw::config
