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
#include "firmware/config/toml_syntax.hpp"

#define TOML_HEADER_ONLY 1
#define TOML_EXCEPTIONS 0
#define TOML_ENABLE_FORMATTERS 0  // writeConfig prints its own TOML
#include <toml++/toml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "drivers/usb_tof/tof_protocol.hpp"
#include "rt_pipeline/worker_pool.hpp"

namespace fw::config {

// ---- LoadedConfig ----------------------------------------------------------------------------------------

LoadedConfig::LoadedConfig() {
  board.pipeline.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;  // as `backreach run` uses
  bind();
}

LoadedConfig::LoadedConfig(const LoadedConfig& o) : ConfigValues(o) { bind(); }

LoadedConfig& LoadedConfig::operator=(const LoadedConfig& o) {
  ConfigValues::operator=(o);
  bind();
  return *this;
}

void LoadedConfig::bind() {
  auto opt = [](const char* s) -> const char* { return s[0] ? s : nullptr; };
  board.log_path = opt(deadline_log);
  board.blackbox_dir = opt(blackbox_dir);
  board.webcam_device = opt(webcam_device);
  board.watchdog_device = opt(watchdog_device);
  board.gpio_chip = opt(gpio_chip);
  board.kms.device = drm_device;
  board.video_path = opt(video_path);
  board.snapshot_dir = opt(snapshot_dir);
  board.contact_sheet_path = opt(contact_sheet_path);
  board.record_path = opt(record_path);
  board.paced = paced;
  const bool kiosk = std::strcmp(board_name, "kiosk") == 0;
  board.tof = !kiosk ? boards::BoardConfig::Tof::Sim
              : std::strcmp(tof_driver, "uvc") == 0 ? boards::BoardConfig::Tof::Uvc
                                                     : boards::BoardConfig::Tof::Usb;
}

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
  double sol[2][3] = {{normDeg(a / kDeg), normDeg(b / kDeg), normDeg(c / kDeg)},
                      {normDeg(a / kDeg + 180), normDeg(180 - b / kDeg), normDeg(c / kDeg + 180)}};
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
  Errors(const char* name, ConfigError* out, uint32_t cap) : name_(name), out_(out), cap_(out ? cap : 0) {}

  void add(Pos p, const char* fmt, ...) __attribute__((format(printf, 3, 4))) {
    Entry e;
    e.pos = p;
    const size_t cap = sizeof e.text;
    int n = p.known() ? std::snprintf(e.text, cap, "%s:%u:%u: ", name_, p.line, p.col) : std::snprintf(e.text, cap, "%s: ", name_);
    if (n < 0) n = 0;
    if (static_cast<size_t>(n) < cap) {
      va_list ap;
      va_start(ap, fmt);
      std::vsnprintf(e.text + n, cap - static_cast<size_t>(n), fmt, ap);
      va_end(ap);
    }
    entries_.push_back(e);
  }
  //! Writes the errors out, sorted; when there are more than fit, the last slot says how many were left out.
  void finish(uint32_t* n_errors) {
    std::stable_sort(entries_.begin(), entries_.end(), [](const Entry& a, const Entry& b) {
      const uint64_t ka = a.pos.known() ? (uint64_t{a.pos.line} << 32 | a.pos.col) : ~uint64_t{0};
      const uint64_t kb = b.pos.known() ? (uint64_t{b.pos.line} << 32 | b.pos.col) : ~uint64_t{0};
      return ka < kb;
    });
    const uint32_t found = found_count();
    uint32_t stored = found < cap_ ? found : cap_;
    for (uint32_t i = 0; i < stored; ++i) std::memcpy(out_[i].text, entries_[i].text, sizeof(ConfigError::text));
    if (found > stored && stored > 0)
      std::snprintf(out_[stored - 1].text, sizeof(ConfigError::text), "%s: %u more errors not shown", name_,
                    found - stored + 1);
    if (n_errors) *n_errors = stored;
  }
  uint32_t found() const { return found_count(); }

 private:
  struct Entry {
    Pos pos;
    char text[sizeof(ConfigError::text)];
  };
  uint32_t found_count() const { return static_cast<uint32_t>(entries_.size()); }

  const char* name_;
  ConfigError* out_;
  uint32_t cap_;
  std::vector<Entry> entries_;  // start-up only
};

// ---- Schema ----------------------------------------------------------------------------------------------

constexpr const char* kSections[] = {"board",     "camera",    "camera.pose", "camera.intrinsics", "tof", "tof.uvc",
                                     "webcam",  "webcam.pose",
                                     "webcam.intrinsics", "display", "executive", "pipeline", "physics",
                                     "log",       "health",    "output"};

struct KeyDef {
  const char* section;
  const char* key;
};
constexpr KeyDef kKeys[] = {
    {"board", "name"}, {"board", "frames"}, {"board", "paced"},
    {"camera", "serial"},
    {"camera.pose", "position_m"}, {"camera.pose", "rotation_deg"},
    {"camera.intrinsics", "fx"}, {"camera.intrinsics", "fy"}, {"camera.intrinsics", "cx"}, {"camera.intrinsics", "cy"},
    {"tof", "driver"},
    {"tof.uvc", "vid"}, {"tof.uvc", "pid"}, {"tof.uvc", "serial"}, {"tof.uvc", "width"}, {"tof.uvc", "height"},
    {"tof.uvc", "fps"}, {"tof.uvc", "depth_unit_mm"}, {"tof.uvc", "infrared"},
    {"webcam", "device"},
    {"webcam.pose", "position_m"}, {"webcam.pose", "rotation_deg"},
    {"webcam.intrinsics", "width"}, {"webcam.intrinsics", "height"}, {"webcam.intrinsics", "fx"},
    {"webcam.intrinsics", "fy"}, {"webcam.intrinsics", "cx"}, {"webcam.intrinsics", "cy"},
    {"display", "width_m"}, {"display", "height_m"}, {"display", "output"}, {"display", "drm_device"},
    {"display", "anaglyph"},
    {"executive", "rt_priority"}, {"executive", "lock_memory"},
    {"pipeline", "amplitude_min"}, {"pipeline", "min_range_m"}, {"pipeline", "max_range_m"},
    {"pipeline", "background"}, {"pipeline", "background_frames"}, {"pipeline", "background_margin_m"},
    {"pipeline", "downsample"}, {"pipeline", "point_budget"}, {"pipeline", "k"}, {"pipeline", "k0"},
    {"pipeline", "alpha"}, {"pipeline", "cluster_tolerance_m"}, {"pipeline", "min_cluster_points"},
    {"pipeline", "rule"}, {"pipeline", "volume_min_m"}, {"pipeline", "volume_max_m"},
    {"pipeline", "min_hand_points"}, {"pipeline", "tracking"}, {"pipeline", "gate_m"},
    {"pipeline", "lost_after_frames"}, {"pipeline", "workers"}, {"pipeline", "adaptive_budget"},
    {"pipeline", "min_points"},
    {"physics", "enabled"},
    {"log", "deadline_log"}, {"log", "journal"}, {"log", "journal_interval_s"}, {"log", "blackbox_dir"},
    {"health", "watchdog_device"}, {"health", "watchdog_timeout_s"}, {"health", "gpio_chip"},
    {"health", "heartbeat_line"}, {"health", "led_line"},
    {"output", "video"}, {"output", "snapshots"}, {"output", "snapshot_every"}, {"output", "contact_sheet"},
    {"output", "record"},
};

constexpr const char* kBoardNames[] = {"sim", "kiosk"};
constexpr const char* kTofDrivers[] = {"usb", "uvc"};
constexpr const char* kInfraredNames[] = {"auto", "off"};  // drv::uvc::Infrared order
constexpr const char* kOutputNames[] = {"none", "headless", "kms"};  // boards::DisplayOutput order
constexpr const char* kAnaglyphNames[] = {"masks", "dubois", "left", "right"};  // render::AnaglyphMode order
constexpr const char* kDownsampleNames[] = {"none", "2x2", "adaptive"};       // rt::DownsampleMode order
constexpr const char* kRuleNames[] = {"largest", "nearest", "volume"};        // rt::ClusterRule order

bool isSection(std::string_view s) {
  for (const char* x : kSections)
    if (s == x) return true;
  return false;
}
bool isKey(std::string_view section, std::string_view key) {
  for (const KeyDef& k : kKeys)
    if (section == k.section && key == k.key) return true;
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
  for (const KeyDef& k : kKeys)
    if (section == k.section && nearMiss(key, k.key) && editDistance(key, k.key) < best_d)
      best = k.key, best_d = editDistance(key, k.key);
  if (best) return std::string(" (did you mean '") + best + "'?)";
  for (const KeyDef& k : kKeys)  // the right key in the wrong table
    if (key == k.key) return std::string(" (it belongs in [") + k.section + "])";
  return "";
}
std::string suggestSection(std::string_view path) {
  const char* best = nullptr;
  uint32_t best_d = 99;
  for (const char* s : kSections)
    if (nearMiss(path, s) && editDistance(path, s) < best_d) best = s, best_d = editDistance(path, s);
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
      if (const toml::table* sub = v.as_table())
        checkUnknown(*sub, child, e);
      else
        e.add(posOf(k.source()), "%s: must be a table ([%s]), not %s", child.c_str(), child.c_str(), typeName(v));
      continue;
    }
    if (!path.empty() && isKey(path, key)) continue;  // its value is checked by the readers
    if (v.is_table() || path.empty()) {
      if (path.empty() && !v.is_table())
        e.add(posOf(k.source()), "unknown top-level key '%s': keys go in a table%s", child.c_str(),
              suggestKey("", key).c_str());
      else
        e.add(posOf(k.source()), "unknown table [%s]%s", child.c_str(), suggestSection(child).c_str());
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
  template <size_t N>
  bool choice(const char* sec, const char* key, const char* const (&names)[N], uint32_t& out) {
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

// A pose table: either key may be given alone (the other keeps its current value); returns true when the
// pose was changed.
bool readPose(Reader& r, const char* sec, hal::Pose& pose) {
  PoseSpec s = specFromPose(pose);
  const bool hp = r.vec3(sec, "position_m", 100.0, s.position_m, "an array of 3 numbers [x, y, z]", "m");
  const bool hr = r.vec3(sec, "rotation_deg", 360.0, s.rotation_deg, "an array of 3 numbers [rx, ry, rz]", "degrees");
  if (!hp && !hr) return false;
  pose = poseFromSpec(s);
  return true;
}

void readAll(Reader& r, LoadedConfig& c) {
  boards::BoardConfig& b = c.board;
  uint32_t idx = 0;
  if (r.choice("board", "name", kBoardNames, idx)) std::snprintf(c.board_name, sizeof c.board_name, "%s", kBoardNames[idx]);
  r.uint("board", "frames", 0, 100'000'000, c.frames, "frames");
  r.boolean("board", "paced", c.paced);

  r.string("camera", "serial", b.usb.serial, drv::usbtof::kSerialBytes);
  readPose(r, "camera.pose", b.tof_to_display);
  hal::TofIntrinsics& ti = b.uvc.intrinsics;
  r.f32("camera.intrinsics", "fx", 0, 100'000, ti.fx, "pixels");  // 0: not given (the USB module reports its own)
  r.f32("camera.intrinsics", "fy", 0, 100'000, ti.fy, "pixels");
  r.f32("camera.intrinsics", "cx", 0, 8192, ti.cx, "pixels");
  r.f32("camera.intrinsics", "cy", 0, 8192, ti.cy, "pixels");

  if (r.choice("tof", "driver", kTofDrivers, idx)) std::snprintf(c.tof_driver, sizeof c.tof_driver, "%s", kTofDrivers[idx]);
  drv::uvc::UvcDepthConfig& u = b.uvc;
  uint32_t id = u.vid;
  if (r.uint("tof.uvc", "vid", 0, 0xffff, id)) u.vid = static_cast<uint16_t>(id);
  id = u.pid;
  if (r.uint("tof.uvc", "pid", 0, 0xffff, id)) u.pid = static_cast<uint16_t>(id);
  r.string("tof.uvc", "serial", u.serial, sizeof u.serial - 1);
  r.uint("tof.uvc", "width", 16, 8192, u.width, "pixels");
  r.uint("tof.uvc", "height", 16, 8192, u.height, "pixels");
  r.uint("tof.uvc", "fps", 1, 1000, u.fps, "fps");
  r.f32("tof.uvc", "depth_unit_mm", 0.001, 100.0, u.depth_unit_mm, "mm");
  if (r.choice("tof.uvc", "infrared", kInfraredNames, idx)) u.infrared = static_cast<drv::uvc::Infrared>(idx);

  r.path("webcam", "device", c.webcam_device);
  readPose(r, "webcam.pose", b.webcam.cam_to_display);
  rt::face::WebcamIntrinsics& k = b.webcam.intrinsics;
  r.uint("webcam.intrinsics", "width", 16, 8192, k.width, "pixels");
  r.uint("webcam.intrinsics", "height", 16, 8192, k.height, "pixels");
  r.f32("webcam.intrinsics", "fx", 1, 100'000, k.fx, "pixels");
  r.f32("webcam.intrinsics", "fy", 1, 100'000, k.fy, "pixels");
  r.f32("webcam.intrinsics", "cx", 0, 8192, k.cx, "pixels");
  r.f32("webcam.intrinsics", "cy", 0, 8192, k.cy, "pixels");

  r.f32("display", "width_m", 0.05, 3.0, b.display_width_m, "m");
  r.f32("display", "height_m", 0.05, 3.0, b.display_height_m, "m");
  if (r.choice("display", "output", kOutputNames, idx)) b.display = static_cast<boards::DisplayOutput>(idx);
  r.path("display", "drm_device", c.drm_device);
  if (r.choice("display", "anaglyph", kAnaglyphNames, idx)) b.render.anaglyph = static_cast<render::AnaglyphMode>(idx);

  r.uint("executive", "rt_priority", 0, 99, b.rt_priority);
  r.boolean("executive", "lock_memory", b.lock_memory);

  rt::PipelineParams& p = b.pipeline;
  r.uint("pipeline", "amplitude_min", 0, 65535, p.amplitude_min);
  r.f32("pipeline", "min_range_m", 0.0, 10.0, p.min_range_m, "m");
  r.f32("pipeline", "max_range_m", 0.1, 10.0, p.max_range_m, "m");
  r.boolean("pipeline", "background", p.background);
  r.uint("pipeline", "background_frames", 1, 1000, p.background_frames, "frames");
  r.f32("pipeline", "background_margin_m", 0.0, 1.0, p.background_margin_m, "m");
  if (r.choice("pipeline", "downsample", kDownsampleNames, idx)) p.downsample = static_cast<rt::DownsampleMode>(idx);
  r.uint("pipeline", "point_budget", 100, cfg::kMaxPointBudget, p.point_budget, "points");
  r.uint("pipeline", "k", 1, cfg::kMaxK, p.k);
  r.uint("pipeline", "k0", 0, cfg::kMaxK - 1, p.k0);
  r.f32("pipeline", "alpha", -10.0, 10.0, p.alpha);
  r.f32("pipeline", "cluster_tolerance_m", 0.001, 1.0, p.cluster_tolerance_m, "m");
  r.uint("pipeline", "min_cluster_points", 1, cfg::kMaxPointBudget, p.min_cluster_points, "points");
  if (r.choice("pipeline", "rule", kRuleNames, idx)) p.rule = static_cast<rt::ClusterRule>(idx);
  float v[3];
  if (r.vec3("pipeline", "volume_min_m", 10.0, v, "an array of 3 numbers [x, y, z]", "m")) p.volume.min = {v[0], v[1], v[2]};
  if (r.vec3("pipeline", "volume_max_m", 10.0, v, "an array of 3 numbers [x, y, z]", "m")) p.volume.max = {v[0], v[1], v[2]};
  r.uint("pipeline", "min_hand_points", 3, cfg::kMaxPointBudget, p.min_hand_points, "points");
  r.boolean("pipeline", "tracking", p.tracking);
  r.f32("pipeline", "gate_m", 0.001, 10.0, p.gate_m, "m");
  r.uint("pipeline", "lost_after_frames", 1, 1000, p.lost_after_frames, "frames");
  r.uint("pipeline", "workers", 0, rt::WorkerPool::kMaxWorkers, b.workers, "threads");
  r.boolean("pipeline", "adaptive_budget", b.point_budget.adaptive);
  r.uint("pipeline", "min_points", 100, cfg::kMaxPointBudget, b.point_budget.min_points, "points");

  r.boolean("physics", "enabled", b.physics);

  r.path("log", "deadline_log", c.deadline_log);
  r.boolean("log", "journal", b.journal);
  double s = 0;
  if (r.number("log", "journal_interval_s", 1.0, 86'400.0, s, "s")) b.journal_interval_ns = std::llround(s * 1e9);
  r.path("log", "blackbox_dir", c.blackbox_dir);

  r.path("health", "watchdog_device", c.watchdog_device);
  r.uint("health", "watchdog_timeout_s", 1, 600, b.watchdog_timeout_s, "s");
  r.path("health", "gpio_chip", c.gpio_chip);
  r.uint("health", "heartbeat_line", 0, 1023, b.heartbeat_offset);
  r.uint("health", "led_line", 0, 1023, b.led_offset);

  r.path("output", "video", c.video_path);
  r.path("output", "snapshots", c.snapshot_dir);
  r.uint("output", "snapshot_every", 1, 100'000, b.snapshot_every, "frames");
  r.path("output", "contact_sheet", c.contact_sheet_path);
  r.path("output", "record", c.record_path);
}

// Pass 4: what no single key can say. Values here are the effective ones (file over the base).
void crossCheck(Reader& r, const LoadedConfig& c) {
  Errors& e = r.errors();
  const boards::BoardConfig& b = c.board;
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
    const Need needs[] = {{"camera.pose", "position_m", "the ToF camera's position on the display"},
                          {"camera.pose", "rotation_deg", "the ToF camera's orientation"},
                          {"display", "width_m", "the display's visible width"},
                          {"display", "height_m", "the display's visible height"},
                          {"webcam.pose", "position_m", "the webcam's position on the display"},
                          {"webcam.pose", "rotation_deg", "the webcam's orientation"}};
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
  if (kiosk && b.tof == boards::BoardConfig::Tof::Uvc) {
    const char* const keys[] = {"fx", "fy", "cx", "cy"};
    for (const char* k : keys)
      if (!r.has("camera.intrinsics", k))
        e.add(r.where("camera.intrinsics", nullptr, r.where("tof", "driver", at_name)),
              "missing calibration: camera.intrinsics.%s is required with tof.driver = \"uvc\" (the depth stream's "
              "intrinsics at its mode; firmware/config/CONFIG.md says where to read them)", k);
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
  const PoseCheck poses[] = {{"camera.pose", &b.tof_to_display, "ToF camera"},
                             {"webcam.pose", &b.webcam.cam_to_display, "webcam"}};
  for (const PoseCheck& pc : poses) {
    if (!r.has(pc.sec, "position_m") && !r.has(pc.sec, "rotation_deg")) continue;
    const float d = hal::norm(pc.pose->t);
    if (!(d <= 5.0f))
      e.add(r.where(pc.sec, "position_m"), "%s.position_m: the %s is %.2f m from the display's centre; more than 5 m "
            "is not plausible (metres, not millimetres?)", pc.sec, pc.what, static_cast<double>(d));
  }

  // What SimBoard::init refuses, reported here with a position.
  if (kiosk && !c.paced)
    e.add(r.where("board", "paced", at_name), "board.paced: the kiosk's USB camera runs paced only");
  const bool file_outputs = c.video_path[0] || c.snapshot_dir[0] || c.contact_sheet_path[0];
  if (b.display == boards::DisplayOutput::Kms && file_outputs)
    e.add(r.where("display", "output"), "display.output: \"kms\" has no readback; [output] video, snapshots and "
          "contact_sheet need \"headless\" (or \"none\")");
  if (b.display == boards::DisplayOutput::Kms && !c.drm_device[0])
    e.add(r.where("display", "drm_device"), "display.drm_device: needed with output = \"kms\"");
  if (std::strlen(c.webcam_device) >= sizeof b.webcam_v4l2.device)
    e.add(r.where("webcam", "device"), "webcam.device: at most %zu characters", sizeof b.webcam_v4l2.device - 1);
  const rt::face::WebcamIntrinsics& k = b.webcam.intrinsics;
  if (!(k.cx <= static_cast<float>(k.width) && k.cy <= static_cast<float>(k.height)))
    e.add(r.where("webcam.intrinsics", "cx"), "webcam.intrinsics: the principal point (%g, %g) lies outside the "
          "%ux%u image", static_cast<double>(k.cx), static_cast<double>(k.cy), k.width, k.height);
  if (c.gpio_chip[0] && b.heartbeat_offset == b.led_offset)
    e.add(r.where("health", "led_line"), "health.led_line: the heartbeat and LED lines must differ (both %u)",
          b.led_offset);
  const char* what = nullptr;
  if (rt::validate(b.pipeline, &what) != fw::Status::Ok)
    e.add(r.where("pipeline", nullptr), "pipeline: %s", what ? what : "parameters out of range");
}

fw::Status parseText(std::string_view text, const char* name, LoadedConfig& out, ConfigError* errors,
                     uint32_t max_errors, uint32_t* n_errors) {
  Errors e(name ? name : "config", errors, max_errors);
  // toml++ 3.3.0 asserts (or, with NDEBUG, assumes) on some malformed input: only text that the strict
  // recogniser accepts reaches it (toml_syntax.hpp).
  TomlSyntaxError se;
  if (!checkTomlSyntax(text, se)) {
    e.add(Pos{se.line, se.col}, "syntax error: %s", se.what);
    e.finish(n_errors);
    return fw::Status::BadData;
  }
  toml::parse_result res = toml::parse(text, std::string_view(name ? name : "config"));
  if (!res) {
    const toml::parse_error& pe = res.error();
    e.add(posOf(pe.source()), "syntax error: %.*s", static_cast<int>(pe.description().size()), pe.description().data());
    e.finish(n_errors);
    return fw::Status::BadData;
  }
  const toml::table& root = res.table();
  checkUnknown(root, "", e);
  auto tmp = std::make_unique<LoadedConfig>(out);  // start-up only: the heap is fine here
  Reader r(root, e);
  readAll(r, *tmp);
  tmp->bind();
  crossCheck(r, *tmp);
  e.finish(n_errors);
  if (e.found() > 0) return fw::Status::InvalidArg;
  out = *tmp;
  return fw::Status::Ok;
}

}  // namespace

fw::Status parseConfig(const char* text, const char* name, LoadedConfig& out, ConfigError* errors,
                       uint32_t max_errors, uint32_t* n_errors) {
  if (n_errors) *n_errors = 0;
  if (!text) return fw::Status::InvalidArg;
  return parseText(std::string_view(text), name, out, errors, max_errors, n_errors);
}

fw::Status loadConfig(const char* path, LoadedConfig& out, ConfigError* errors, uint32_t max_errors,
                      uint32_t* n_errors) {
  if (n_errors) *n_errors = 0;
  Errors e(path ? path : "(null)", errors, max_errors);
  if (!path) {
    e.add(Pos{}, "no configuration file named");
    e.finish(n_errors);
    return fw::Status::InvalidArg;
  }
  constexpr long kMaxBytes = 1 << 20;  // a configuration is a few kB; refuse to slurp a wrong file
  FILE* f = std::fopen(path, "rb");
  if (!f) {
    const int err = errno;
    e.add(Pos{}, "cannot open: %s", std::strerror(err));
    e.finish(n_errors);
    return fw::Status::IoError;
  }
  std::string text;
  char buf[4096];
  size_t got = 0;
  bool too_big = false;
  while ((got = std::fread(buf, 1, sizeof buf, f)) > 0) {
    text.append(buf, got);
    if (text.size() > static_cast<size_t>(kMaxBytes)) {
      too_big = true;
      break;
    }
  }
  const bool read_error = std::ferror(f) != 0;
  const int err = errno;
  std::fclose(f);
  if (read_error) {
    e.add(Pos{}, "cannot read: %s", std::strerror(err));
    e.finish(n_errors);
    return fw::Status::IoError;
  }
  if (too_big) {
    e.add(Pos{}, "larger than %ld bytes: not a configuration file", kMaxBytes);
    e.finish(n_errors);
    return fw::Status::BadData;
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
void pose(FILE* f, const char* sec, const hal::Pose& p) {
  const PoseSpec s = specFromPose(p);
  std::fprintf(f, "\n[%s]\n", sec);
  kvVec(f, "position_m", s.position_m, true);
  kvVec(f, "rotation_deg", s.rotation_deg, true);
}
template <size_t N>
const char* nameOf(const char* const (&names)[N], uint32_t i) {
  return i < N ? names[i] : names[0];
}

}  // namespace

void writeConfig(const LoadedConfig& c, FILE* f) {
  const boards::BoardConfig& b = c.board;
  const rt::PipelineParams& p = b.pipeline;
  std::fputs("# backreach configuration (effective values; every key: firmware/config/CONFIG.md)\n", f);
  std::fputs("\n[board]\n", f);
  kvStr(f, "name", c.board_name);
  kvInt(f, "frames", c.frames);
  kvBool(f, "paced", c.paced);

  std::fputs("\n[camera]\n", f);
  char serial[sizeof b.usb.serial + 1] = {};  // the board's field need not be NUL-terminated
  std::memcpy(serial, b.usb.serial, sizeof b.usb.serial);
  kvStr(f, "serial", serial);
  pose(f, "camera.pose", b.tof_to_display);
  std::fputs("\n[camera.intrinsics]\n", f);
  kvFloat(f, "fx", static_cast<double>(b.uvc.intrinsics.fx));
  kvFloat(f, "fy", static_cast<double>(b.uvc.intrinsics.fy));
  kvFloat(f, "cx", static_cast<double>(b.uvc.intrinsics.cx));
  kvFloat(f, "cy", static_cast<double>(b.uvc.intrinsics.cy));

  std::fputs("\n[tof]\n", f);
  kvStr(f, "driver", c.tof_driver);
  std::fputs("\n[tof.uvc]\n", f);
  std::fprintf(f, "vid = 0x%04x\n", b.uvc.vid);
  std::fprintf(f, "pid = 0x%04x\n", b.uvc.pid);
  kvStr(f, "serial", b.uvc.serial);
  kvInt(f, "width", b.uvc.width);
  kvInt(f, "height", b.uvc.height);
  kvInt(f, "fps", b.uvc.fps);
  kvFloat(f, "depth_unit_mm", static_cast<double>(b.uvc.depth_unit_mm));
  kvStr(f, "infrared", nameOf(kInfraredNames, static_cast<uint32_t>(b.uvc.infrared)));

  std::fputs("\n[webcam]\n", f);
  kvStr(f, "device", c.webcam_device);
  pose(f, "webcam.pose", b.webcam.cam_to_display);
  const rt::face::WebcamIntrinsics& k = b.webcam.intrinsics;
  std::fputs("\n[webcam.intrinsics]\n", f);
  kvInt(f, "width", k.width);
  kvInt(f, "height", k.height);
  kvFloat(f, "fx", static_cast<double>(k.fx));
  kvFloat(f, "fy", static_cast<double>(k.fy));
  kvFloat(f, "cx", static_cast<double>(k.cx));
  kvFloat(f, "cy", static_cast<double>(k.cy));

  std::fputs("\n[display]\n", f);
  kvFloat(f, "width_m", static_cast<double>(b.display_width_m));
  kvFloat(f, "height_m", static_cast<double>(b.display_height_m));
  kvStr(f, "output", nameOf(kOutputNames, static_cast<uint32_t>(b.display)));
  kvStr(f, "drm_device", c.drm_device);
  kvStr(f, "anaglyph", nameOf(kAnaglyphNames, static_cast<uint32_t>(b.render.anaglyph)));

  std::fputs("\n[executive]\n", f);
  kvInt(f, "rt_priority", b.rt_priority);
  kvBool(f, "lock_memory", b.lock_memory);

  std::fputs("\n[pipeline]\n", f);
  kvInt(f, "amplitude_min", p.amplitude_min);
  kvFloat(f, "min_range_m", static_cast<double>(p.min_range_m));
  kvFloat(f, "max_range_m", static_cast<double>(p.max_range_m));
  kvBool(f, "background", p.background);
  kvInt(f, "background_frames", p.background_frames);
  kvFloat(f, "background_margin_m", static_cast<double>(p.background_margin_m));
  kvStr(f, "downsample", nameOf(kDownsampleNames, static_cast<uint32_t>(p.downsample)));
  kvInt(f, "point_budget", p.point_budget);
  kvInt(f, "k", p.k);
  kvInt(f, "k0", p.k0);
  kvFloat(f, "alpha", static_cast<double>(p.alpha));
  kvFloat(f, "cluster_tolerance_m", static_cast<double>(p.cluster_tolerance_m));
  kvInt(f, "min_cluster_points", p.min_cluster_points);
  kvStr(f, "rule", nameOf(kRuleNames, static_cast<uint32_t>(p.rule)));
  const float vmin[3] = {p.volume.min.x, p.volume.min.y, p.volume.min.z};
  const float vmax[3] = {p.volume.max.x, p.volume.max.y, p.volume.max.z};
  kvVec(f, "volume_min_m", vmin, false);
  kvVec(f, "volume_max_m", vmax, false);
  kvInt(f, "min_hand_points", p.min_hand_points);
  kvBool(f, "tracking", p.tracking);
  kvFloat(f, "gate_m", static_cast<double>(p.gate_m));
  kvInt(f, "lost_after_frames", p.lost_after_frames);
  kvInt(f, "workers", b.workers);
  kvBool(f, "adaptive_budget", b.point_budget.adaptive);
  kvInt(f, "min_points", b.point_budget.min_points);

  std::fputs("\n[physics]\n", f);
  kvBool(f, "enabled", b.physics);

  std::fputs("\n[log]\n", f);
  kvStr(f, "deadline_log", c.deadline_log);
  kvBool(f, "journal", b.journal);
  kvFloat(f, "journal_interval_s", static_cast<double>(b.journal_interval_ns) / 1e9);
  kvStr(f, "blackbox_dir", c.blackbox_dir);

  std::fputs("\n[health]\n", f);
  kvStr(f, "watchdog_device", c.watchdog_device);
  kvInt(f, "watchdog_timeout_s", b.watchdog_timeout_s);
  kvStr(f, "gpio_chip", c.gpio_chip);
  kvInt(f, "heartbeat_line", b.heartbeat_offset);
  kvInt(f, "led_line", b.led_offset);

  std::fputs("\n[output]\n", f);
  kvStr(f, "video", c.video_path);
  kvStr(f, "snapshots", c.snapshot_dir);
  kvInt(f, "snapshot_every", b.snapshot_every);
  kvStr(f, "contact_sheet", c.contact_sheet_path);
  kvStr(f, "record", c.record_path);
}

}  // namespace fw::config
