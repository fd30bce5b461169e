#include "firmware/record/codec.hpp"

#include <new>

#include "firmware/base/back_project.hpp"
#include "firmware/base/build_info.hpp"

#include <bit>
#include <cerrno>
#include <cstdarg>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace fw::rec {

static_assert(std::endian::native == std::endian::little, "plane bytes are copied as stored: little-endian hosts only");

const char* markReasonName(MarkReason r) {
  switch (r) {
    case MarkReason::Manual: return "manual";
    case MarkReason::DeadlineMiss: return "deadline_miss";
    case MarkReason::TrackingLost: return "tracking_lost";
  }
  return "unknown";
}

const char* stopReasonName(StopReason r) {
  switch (r) {
    case StopReason::Closed: return "closed";
    case StopReason::SizeCap: return "size_cap";
    case StopReason::WriteError: return "write_error";
  }
  return "unknown";
}

uint32_t crc32Of(const uint8_t* p, size_t n) {
  uLong c = ::crc32(0L, Z_NULL, 0);
  while (n > 0) {
    const uInt step = n > (1u << 30) ? (1u << 30) : uInt(n);
    c = ::crc32(c, p, step);
    p += step;
    n -= step;
  }
  return uint32_t(c);
}

namespace {
Status sizeIs(const char* what, uint32_t n, uint32_t want, fw::ErrorText* err) {
  if (n < want) return fw::fail(err, Status::BadData, "%s chunk: %u bytes, needs at least %u", what, n, want);
  return Status::Ok;
}
}  // namespace

// ---- info ---------------------------------------------------------------------------------------
void encodeInfo(const hal::TofDeviceInfo& info, uint8_t out[kInfoBytes]) {
  std::memset(out, 0, kInfoBytes);
  std::memcpy(out, info.serial, sizeof info.serial);
  out[31] = 0;
  std::memcpy(out + 32, info.firmware, sizeof info.firmware);
  out[47] = 0;
  put16(out + 48, info.width);
  put16(out + 50, info.height);
  putF32(out + 52, info.intrinsics.fx);
  putF32(out + 56, info.intrinsics.fy);
  putF32(out + 60, info.intrinsics.cx);
  putF32(out + 64, info.intrinsics.cy);
}

Status decodeInfo(const uint8_t* p, uint32_t n, hal::TofDeviceInfo& info, fw::ErrorText* err) {
  FW_TRY(sizeIs("INFO", n, kInfoBytes, err));
  info = {};
  std::memcpy(info.serial, p, sizeof info.serial);
  info.serial[sizeof info.serial - 1] = 0;
  std::memcpy(info.firmware, p + 32, sizeof info.firmware);
  info.firmware[sizeof info.firmware - 1] = 0;
  info.width = get16(p + 48);
  info.height = get16(p + 50);
  info.intrinsics = {getF32(p + 52), getF32(p + 56), getF32(p + 60), getF32(p + 64)};
  if (info.width == 0 || info.height == 0 || uint32_t{info.width} * info.height > cfg::kMaxFramePixels)
    return fw::fail(err, Status::BadData, "INFO chunk: resolution %ux%u outside 1..%u pixels", info.width, info.height,
                    cfg::kMaxFramePixels);
  return Status::Ok;
}

// ---- eyes, mark, end ----------------------------------------------------------------------------
void encodeEyes(const rt::EyePositions& e, uint8_t out[kEyesBytes]) {
  std::memset(out, 0, kEyesBytes);
  const float v[6] = {e.left.x, e.left.y, e.left.z, e.right.x, e.right.y, e.right.z};
  for (int i = 0; i < 6; ++i) putF32(out + 4 * i, v[i]);
  put64(out + 24, uint64_t(e.t_ns));
  out[32] = e.tracked;
}

Status decodeEyes(const uint8_t* p, uint32_t n, rt::EyePositions& e, fw::ErrorText* err) {
  FW_TRY(sizeIs("EYES", n, kEyesBytes, err));
  e.left = {getF32(p), getF32(p + 4), getF32(p + 8)};
  e.right = {getF32(p + 12), getF32(p + 16), getF32(p + 20)};
  e.t_ns = int64_t(get64(p + 24));
  e.tracked = p[32];
  return Status::Ok;
}

void encodeMark(const Mark& m, uint8_t out[kMarkBytes]) {
  put32(out, uint32_t(m.reason));
  put32(out + 4, m.seq);
  put64(out + 8, uint64_t(m.t_ns));
  put32(out + 16, m.pre_frames);
  put32(out + 20, m.post_frames);
}

Status decodeMark(const uint8_t* p, uint32_t n, Mark& m, fw::ErrorText* err) {
  FW_TRY(sizeIs("MARK", n, kMarkBytes, err));
  m.reason = MarkReason(get32(p));
  m.seq = get32(p + 4);
  m.t_ns = int64_t(get64(p + 8));
  m.pre_frames = get32(p + 16);
  m.post_frames = get32(p + 20);
  return Status::Ok;
}

void encodeEnd(const EndTotals& t, uint8_t out[kEndBytes]) {
  put32(out, t.frames);
  put32(out + 4, t.eyes);
  put32(out + 8, t.dropped);
  put32(out + 12, t.refused);
  put64(out + 16, t.bytes);
  put32(out + 24, uint32_t(t.stop));
  put32(out + 28, t.file_index);
  put32(out + 32, t.reserved);
  put32(out + 36, 0);
}

uint64_t configHash(const uint8_t* conf, uint32_t n) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (uint32_t i = 0; i < n; ++i) h = (h ^ conf[i]) * 0x100000001b3ull;
  return h;
}

BuildStamp ownBuildStamp(const uint8_t* conf, uint32_t conf_bytes) {
  BuildStamp b;
  const fw::BuildInfo& bi = fw::buildInfo();
  std::snprintf(b.firmware_version, sizeof b.firmware_version, "%s", bi.firmware_version);
  std::snprintf(b.arch, sizeof b.arch, "%s", bi.arch);
  std::snprintf(b.fp_rules, sizeof b.fp_rules, "%s", bi.fp_rules);
  b.config_hash = configHash(conf, conf_bytes);
  return b;
}

void encodeBuild(const BuildStamp& b, uint8_t out[kBuildBytes]) {
  std::memset(out, 0, kBuildBytes);
  std::memcpy(out, b.firmware_version, sizeof b.firmware_version - 1);
  std::memcpy(out + 16, b.arch, sizeof b.arch - 1);
  std::memcpy(out + 32, b.fp_rules, sizeof b.fp_rules - 1);
  put64(out + 96, b.config_hash);
}

Status decodeBuild(const uint8_t* p, uint32_t n, BuildStamp& b, fw::ErrorText* err) {
  if (n < kBuildBytes) return fw::fail(err, Status::BadData, "BILD: %u bytes, expected at least %u", n, kBuildBytes);
  b = {};
  if (p[15] != 0 || p[16 + 15] != 0 || p[32 + 63] != 0)
    return fw::fail(err, Status::BadData, "BILD: a text field is not NUL-terminated");
  std::memcpy(b.firmware_version, p, 16);
  std::memcpy(b.arch, p + 16, 16);
  std::memcpy(b.fp_rules, p + 32, 64);
  b.config_hash = get64(p + 96);
  return Status::Ok;
}

Status decodeEnd(const uint8_t* p, uint32_t n, EndTotals& t, fw::ErrorText* err) {
  FW_TRY(sizeIs("ENDS", n, kEndBytes, err));
  t.frames = get32(p);
  t.eyes = get32(p + 4);
  t.dropped = get32(p + 8);
  t.refused = get32(p + 12);
  t.bytes = get64(p + 16);
  t.stop = StopReason(get32(p + 24));
  t.file_index = get32(p + 28);
  t.reserved = get32(p + 32);
  return Status::Ok;
}

// ---- configuration ------------------------------------------------------------------------------
namespace {

//! Calls f(key, field) for every parameter, in the order they are written.
template <class P, class F>
void visitParams(P& p, F&& f) {
  f("amplitude_min", p.amplitude_min);
  f("min_range_m", p.min_range_m);
  f("max_range_m", p.max_range_m);
  f("background", p.background);
  f("background_frames", p.background_frames);
  f("background_margin_m", p.background_margin_m);
  f("downsample", p.downsample);
  f("point_budget", p.point_budget);
  f("k", p.k);
  f("outliers", p.outliers);
  f("k0", p.k0);
  f("alpha", p.alpha);
  f("cluster_tolerance_m", p.cluster_tolerance_m);
  f("min_cluster_points", p.min_cluster_points);
  f("rule", p.rule);
  f("volume.min.x", p.volume.min.x);
  f("volume.min.y", p.volume.min.y);
  f("volume.min.z", p.volume.min.z);
  f("volume.max.x", p.volume.max.x);
  f("volume.max.y", p.volume.max.y);
  f("volume.max.z", p.volume.max.z);
  f("min_hand_points", p.min_hand_points);
  f("min_hand_size_m", p.min_hand_size_m);
  f("tracking", p.tracking);
  f("gate_m", p.gate_m);
  f("lost_after_frames", p.lost_after_frames);
  f("smooth_min_cutoff_hz", p.smooth_min_cutoff_hz);
  f("smooth_beta", p.smooth_beta);
  f("smooth_dcutoff_hz", p.smooth_dcutoff_hz);
  static constexpr const char* kR[3][3] = {
      {"camera_to_display.r00", "camera_to_display.r01", "camera_to_display.r02"},
      {"camera_to_display.r10", "camera_to_display.r11", "camera_to_display.r12"},
      {"camera_to_display.r20", "camera_to_display.r21", "camera_to_display.r22"}
  };
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) f(kR[r][c], p.camera_to_display.r[r][c]);
  f("camera_to_display.tx", p.camera_to_display.t.x);
  f("camera_to_display.ty", p.camera_to_display.t.y);
  f("camera_to_display.tz", p.camera_to_display.t.z);
}
constexpr uint32_t kParamCount = 40;

struct TextOut {
  char* p;
  uint32_t cap;
  uint32_t n = 0;
  bool full = false;
  void line(const char* key, const char* fmt, ...) __attribute__((format(printf, 3, 4))) {
    if (full) return;
    char v[64];
    va_list a;
    va_start(a, fmt);
    std::vsnprintf(v, sizeof v, fmt, a);
    va_end(a);
    const int w = std::snprintf(p + n, cap - n, "%s=%s\n", key, v);
    if (w < 0 || uint32_t(w) >= cap - n) {
      full = true;
      return;
    }
    n += uint32_t(w);
  }
  void operator()(const char* k, const uint16_t& v) { line(k, "%u", unsigned{v}); }
  void operator()(const char* k, const uint32_t& v) { line(k, "%u", v); }
  void operator()(const char* k, const float& v) { line(k, "%.9g", double(v)); }
  void operator()(const char* k, const bool& v) { line(k, "%d", v ? 1 : 0); }
  void operator()(const char* k, const rt::DownsampleMode& v) { line(k, "%s", rt::downsampleName(v)); }
  void operator()(const char* k, const rt::ClusterRule& v) { line(k, "%s", rt::clusterRuleName(v)); }
};

//! Parses one value into the field whose key matches; `bad` set when the text does not fit its type.
struct ValueIn {
  const char* key;
  const char* value;  // NUL-terminated
  bool matched = false;
  bool bad = false;
  bool done(const char* k) {
    if (matched || std::strcmp(k, key) != 0) return false;
    matched = true;
    return true;
  }
  bool integer(uint64_t max, uint64_t& out) {
    if (*value < '0' || *value > '9') return false;
    char* end = nullptr;
    errno = 0;
    const unsigned long long u = std::strtoull(value, &end, 10);
    if (errno != 0 || *end != 0 || u > max) return false;
    out = u;
    return true;
  }
  void operator()(const char* k, uint16_t& v) {
    uint64_t u = 0;
    if (done(k)) bad = !integer(0xffff, u), v = bad ? v : uint16_t(u);
  }
  void operator()(const char* k, uint32_t& v) {
    uint64_t u = 0;
    if (done(k)) bad = !integer(0xffffffffu, u), v = bad ? v : uint32_t(u);
  }
  void operator()(const char* k, float& v) {
    if (!done(k)) return;
    char* end = nullptr;
    errno = 0;
    const float f = std::strtof(value, &end);
    bad = (end == value || *end != 0 || errno == ERANGE);
    if (!bad) v = f;
  }
  void operator()(const char* k, bool& v) {
    if (!done(k)) return;
    bad = !(value[0] == '0' || value[0] == '1') || value[1] != 0;
    if (!bad) v = value[0] == '1';
  }
  void operator()(const char* k, rt::DownsampleMode& v) {
    if (!done(k)) return;
    bad = true;
    for (auto m : {rt::DownsampleMode::None, rt::DownsampleMode::TwoByTwo, rt::DownsampleMode::Adaptive})
      if (!std::strcmp(value, rt::downsampleName(m))) v = m, bad = false;
  }
  void operator()(const char* k, rt::ClusterRule& v) {
    if (!done(k)) return;
    bad = true;
    for (auto r : {rt::ClusterRule::Largest, rt::ClusterRule::Nearest, rt::ClusterRule::InVolume})
      if (!std::strcmp(value, rt::clusterRuleName(r))) v = r, bad = false;
  }
};

}  // namespace

uint32_t encodeConfig(const rt::PipelineParams& p, uint8_t* out, uint32_t cap) {
  if (cap < 8) return 0;
  put16(out, kConfigVersion);
  put16(out + 2, 0);
  TextOut t{reinterpret_cast<char*>(out + 4), cap - 4};
  visitParams(p, t);
  return t.full ? 0 : 4 + t.n;
}

Status decodeConfig(const uint8_t* p, uint32_t n, rt::PipelineParams& out, uint32_t* missing, fw::ErrorText* err) {
  FW_TRY(sizeIs("CONF", n, 4, err));
  const uint16_t version = get16(p);
  if (version != kConfigVersion)
    return fw::fail(err, Status::BadData, "CONF chunk: config version %u, this build reads version %u", version,
                    kConfigVersion);
  if (n > kConfigMaxBytes) return fw::fail(err, Status::BadData, "CONF chunk: %u bytes, limit %u", n, kConfigMaxBytes);
  rt::PipelineParams q;
  bool seen[kParamCount] = {};
  uint32_t line = 0;
  uint32_t i = 4;
  while (i < n) {
    ++line;
    char buf[160];
    uint32_t len = 0;
    while (i < n && p[i] != '\n') {
      if (len + 1 >= sizeof buf)
        return fw::fail(err, Status::BadData, "CONF line %u: longer than %zu bytes", line, sizeof buf - 1);
      buf[len++] = char(p[i++]);
    }
    if (i >= n) return fw::fail(err, Status::BadData, "CONF line %u: not terminated by a newline", line);
    ++i;
    buf[len] = 0;
    if (len == 0) continue;
    char* eq = std::strchr(buf, '=');
    if (eq == nullptr) return fw::fail(err, Status::BadData, "CONF line %u: '%s' is not key=value", line, buf);
    *eq = 0;
    ValueIn v{buf, eq + 1};
    visitParams(q, v);
    if (!v.matched) return fw::fail(err, Status::BadData, "CONF line %u: unknown key '%s'", line, buf);
    if (v.bad) return fw::fail(err, Status::BadData, "CONF line %u: key '%s': bad value '%s'", line, buf, eq + 1);
    uint32_t idx = 0, hit = kParamCount;
    visitParams(q, [&](const char* k, auto&) {
      if (!std::strcmp(k, buf)) hit = idx;
      ++idx;
    });
    if (hit < kParamCount) {
      if (seen[hit]) return fw::fail(err, Status::BadData, "CONF line %u: key '%s' given twice", line, buf);
      seen[hit] = true;
    }
  }
  uint32_t absent = 0;
  for (bool s : seen) absent += !s;
  if (missing) *missing = absent;
  out = q;
  return Status::Ok;
}

// ---- frames -------------------------------------------------------------------------------------
uint32_t planeBytes(uint8_t mask, uint32_t pixels) {
  uint32_t b = 0;
  for (int i = 0; i < kPlaneCount; ++i)
    if (mask & (1u << i)) b += kPlaneBytes[i] * pixels;
  return b;
}

bool planeMaskValid(uint8_t m) {
  const bool depth = m & (1u << kPlaneDepth);
  if (depth ? (m & kPlanesDerived) != 0 : (m & kPlanesRequired) != kPlanesRequired) return false;
  return !((m & (1u << kPlaneAmplitude)) && (m & (1u << kPlaneAmplitude8)));
}

namespace {
//! The source values of plane i in a view (amplitude for both amplitude planes) and their size.
const void* planePtr(const hal::TofFrameView& f, int i) {
  switch (i) {
    case kPlaneAmplitude: return f.amplitude;
    case kPlaneDistance: return f.distance_m;
    case kPlaneX: return f.x;
    case kPlaneY: return f.y;
    case kPlaneZ: return f.z;
    case kPlaneGrey: return f.grey;
    case kPlaneDepth: return f.depth;
    case kPlaneAmplitude8: return f.amplitude;
  }
  return nullptr;
}
void* planePtr(hal::TofFrame& f, int i) {
  switch (i) {
    case kPlaneAmplitude: return f.amplitude.data();
    case kPlaneDistance: return f.distance_m.data();
    case kPlaneX: return f.x.data();
    case kPlaneY: return f.y.data();
    case kPlaneZ: return f.z.data();
    case kPlaneGrey: return f.grey.data();
    case kPlaneDepth: return f.depth.data();
    case kPlaneAmplitude8: return f.amplitude.data();
  }
  return nullptr;
}
//! Bytes of one value of plane i in memory (the u8 amplitude is held as u16).
uint32_t memBytes(int i) { return i == kPlaneAmplitude8 ? 2 : kPlaneBytes[i]; }

bool fitsInByte(const uint16_t* a, uint32_t n) {
  uint16_t m = 0;
  for (uint32_t k = 0; k < n; ++k) m |= a[k];
  return m < 256;
}
}  // namespace

uint8_t planesOf(const hal::TofFrameView& f) {
  if (f.depth != nullptr) {
    uint8_t m = uint8_t(1u << kPlaneDepth);
    if (f.amplitude) {
      const bool narrow = f.amplitude_bits == 8 && fitsInByte(f.amplitude, uint32_t{f.width} * f.height);
      m |= uint8_t(1u << (narrow ? kPlaneAmplitude8 : kPlaneAmplitude));
    }
    if (f.grey) m |= uint8_t(1u << kPlaneGrey);
    return m;
  }
  uint8_t m = 0;
  for (int i = 0; i < kPlaneDepth; ++i)
    if (planePtr(f, i) != nullptr) m |= uint8_t(1u << i);
  return m;
}

hal::TofFrameView viewOf(const hal::TofFrame& f, uint8_t planes) {
  hal::TofFrameView v = f.view();
  const bool depth = planes & (1u << kPlaneDepth);
  const bool amp = planes & ((1u << kPlaneAmplitude) | (1u << kPlaneAmplitude8));
  if (!depth && !(planes & (1u << kPlaneDistance))) v.distance_m = nullptr;  // a native frame derives it
  v.grey = (planes & (1u << kPlaneGrey)) ? f.grey.data() : nullptr;
  v.depth = depth ? f.depth.data() : nullptr;
  v.amplitude = amp ? f.amplitude.data() : nullptr;
  v.amplitude_bits = (planes & (1u << kPlaneAmplitude8)) ? 8 : f.amplitude_bits;
  return v;
}

namespace {
Status reserveShuffle(uint32_t max_pixels, std::unique_ptr<uint8_t[]>& buf, uint32_t& have) {
  if (max_pixels == 0 || max_pixels > cfg::kMaxFramePixels) return Status::InvalidArg;
  buf.reset(new (std::nothrow) uint8_t[rawFrameBytes(max_pixels)]);
  have = buf ? max_pixels : 0;
  return buf ? Status::Ok : Status::NoSpace;
}
}  // namespace

Status FrameEncoder::reserve(uint32_t max_pixels) { return reserveShuffle(max_pixels, shuffled_, max_pixels_); }
Status FrameDecoder::reserve(uint32_t max_pixels) { return reserveShuffle(max_pixels, shuffled_, max_pixels_); }

FrameEncoder::FrameEncoder(int level, Codec codec) : codec_(codec == kCodecDeflate ? kCodecDeflate : kCodecZstd) {
  const int top = codec_ == kCodecDeflate ? 9 : ZSTD_maxCLevel();
  level_ = level < 0 ? 0 : (level > top ? top : level);
  if (level_ == 0) {
    ok_ = true;
  } else if (codec_ == kCodecDeflate) {
    // windowBits 15, memLevel 8: zlib's defaults. The state is allocated here, once.
    ok_ = deflateInit2(&zs_, level_, Z_DEFLATED, 15, 8, Z_DEFAULT_STRATEGY) == Z_OK;
  } else {
    // A static context: its workspace (the largest this level needs for any input) is allocated here and
    // zstd never grows or shrinks it, so compressing makes no allocation.
    const size_t ws = ZSTD_estimateCCtxSize(level_);
    zc_mem_.reset(new (std::nothrow) uint8_t[ws]);
    zc_ = zc_mem_ ? ZSTD_initStaticCCtx(zc_mem_.get(), ws) : nullptr;
    ok_ = zc_ != nullptr && !ZSTD_isError(ZSTD_CCtx_setParameter(zc_, ZSTD_c_compressionLevel, level_)) &&
          !ZSTD_isError(ZSTD_CCtx_setParameter(zc_, ZSTD_c_checksumFlag, 1));  // self-checking, as zlib's adler32
  }
}

FrameEncoder::~FrameEncoder() {
  if (level_ > 0 && codec_ == kCodecDeflate && ok_) deflateEnd(&zs_);
}

namespace {
void writeFrameHeader(const hal::TofFrameView& f, int64_t t_receive_ns, uint8_t planes, uint8_t codec, uint32_t raw,
                      uint32_t coded, uint8_t* out) {
  put32(out, f.seq);
  if (planes & (1u << kPlaneDepth)) putF32(out + 4, f.depth_unit_mm);
  else put32(out + 4, 0);
  put64(out + 8, uint64_t(f.t_capture_ns));
  put64(out + 16, uint64_t(t_receive_ns));
  put16(out + 24, f.width);
  put16(out + 26, f.height);
  out[28] = planes;
  out[29] = codec;
  put16(out + 30, 0);
  putF32(out + 32, f.intrinsics.fx);
  putF32(out + 36, f.intrinsics.fy);
  putF32(out + 40, f.intrinsics.cx);
  putF32(out + 44, f.intrinsics.cy);
  put32(out + 48, raw);
  put32(out + 52, coded);
}
}  // namespace

uint32_t FrameEncoder::compress(uint32_t raw, uint8_t* data) {
  // Anything not smaller than raw is stored raw instead: the output is capped at raw - 1 bytes.
  if (codec_ == kCodecDeflate) {
    deflateReset(&zs_);
    zs_.next_in = shuffled_.get();
    zs_.avail_in = raw;
    zs_.next_out = data;
    zs_.avail_out = raw;
    const int r = deflate(&zs_, Z_FINISH);
    return r == Z_STREAM_END && zs_.total_out < raw ? uint32_t(zs_.total_out) : 0;
  }
  const size_t r = ZSTD_compress2(zc_, data, raw - 1, shuffled_.get(), raw);
  return ZSTD_isError(r) ? 0 : uint32_t(r);
}

uint32_t FrameEncoder::encode(const hal::TofFrameView& f, int64_t t_receive_ns, uint8_t* out, uint32_t cap) {
  const uint32_t pixels = uint32_t{f.width} * f.height;
  const uint8_t planes = planesOf(f);
  if (!ok_ || pixels == 0 || pixels > max_pixels_ || !planeMaskValid(planes)) return 0;
  const uint32_t raw = planeBytes(planes, pixels);
  if (cap < kFrameHeaderBytes + raw) return 0;
  uint8_t* data = out + kFrameHeaderBytes;
  if (level_ > 0 && raw > 1) {
    // Byte-shuffle: floats of a smooth depth map share their high bytes, which the compressor then finds.
    uint8_t* s = shuffled_.get();
    for (int i = 0; i < kPlaneCount; ++i) {
      if (!(planes & (1u << i))) continue;
      const uint8_t* src = static_cast<const uint8_t*>(planePtr(f, i));
      const uint32_t eb = kPlaneBytes[i], mb = memBytes(i);
      for (uint32_t b = 0; b < eb; ++b)
        for (uint32_t k = 0; k < pixels; ++k) *s++ = src[k * mb + b];
    }
    const uint32_t coded = compress(raw, data);
    if (coded > 0) {
      writeFrameHeader(f, t_receive_ns, planes, codec_, raw, coded, out);
      return kFrameHeaderBytes + coded;
    }
  }
  for (int i = 0; i < kPlaneCount; ++i) {
    if (!(planes & (1u << i))) continue;
    const uint32_t nb = kPlaneBytes[i] * pixels;
    if (i == kPlaneAmplitude8) {
      for (uint32_t k = 0; k < pixels; ++k) data[k] = uint8_t(f.amplitude[k]);
    } else {
      std::memcpy(data, planePtr(f, i), nb);
    }
    data += nb;
  }
  writeFrameHeader(f, t_receive_ns, planes, kCodecRaw, raw, raw, out);
  return kFrameHeaderBytes + raw;
}

FrameDecoder::FrameDecoder() {
  ok_ = inflateInit(&zs_) == Z_OK;
  const size_t ws = ZSTD_estimateDCtxSize();
  zd_mem_.reset(new (std::nothrow) uint8_t[ws]);
  zd_ = zd_mem_ ? ZSTD_initStaticDCtx(zd_mem_.get(), ws) : nullptr;
  if (zd_ == nullptr) {
    if (ok_) inflateEnd(&zs_);
    ok_ = false;
  }
}

FrameDecoder::~FrameDecoder() {
  if (ok_) inflateEnd(&zs_);
}

Status FrameDecoder::decode(const uint8_t* p, uint32_t n, hal::TofFrame& out, FrameMeta& m, fw::ErrorText* err) {
  if (!ok_) return fw::fail(err, Status::NoSpace, "FRAM chunk: zlib or zstd could not be initialised");
  FW_TRY(sizeIs("FRAM", n, kFrameHeaderBytes, err));
  m.seq = get32(p);
  m.t_capture_ns = int64_t(get64(p + 8));
  m.t_receive_ns = int64_t(get64(p + 16));
  m.width = get16(p + 24);
  m.height = get16(p + 26);
  m.planes = p[28];
  m.codec = p[29];
  m.intrinsics = {getF32(p + 32), getF32(p + 36), getF32(p + 40), getF32(p + 44)};
  m.raw_bytes = get32(p + 48);
  m.coded_bytes = get32(p + 52);
  const bool native = m.planes & (1u << kPlaneDepth);
  m.depth_unit_mm = native ? getF32(p + 4) : 0.0f;
  const uint32_t pixels = uint32_t{m.width} * m.height;
  const uint32_t room = max_pixels_ < out.capacity() ? max_pixels_ : out.capacity();
  if (pixels == 0 || pixels > room)
    return fw::fail(err, Status::BadData, "FRAM seq %u: resolution %ux%u outside 1..%u pixels (the recording's mode)",
                    m.seq, m.width, m.height, room);
  if (!planeMaskValid(m.planes))
    return fw::fail(err, Status::BadData,
                    "FRAM seq %u: plane mask 0x%02x is neither x/y/z nor depth counts (or has two amplitudes)", m.seq,
                    m.planes);
  if (native && !(m.depth_unit_mm > 0.0f && m.depth_unit_mm <= 100.0f))
    return fw::fail(err, Status::BadData, "FRAM seq %u: depth unit %g mm outside (0, 100]", m.seq,
                    double(m.depth_unit_mm));
  const uint32_t raw = planeBytes(m.planes, pixels);
  if (m.raw_bytes != raw)
    return fw::fail(err, Status::BadData, "FRAM seq %u: %u plane bytes declared, %ux%u with mask 0x%02x needs %u",
                    m.seq, m.raw_bytes, m.width, m.height, m.planes, raw);
  if (m.coded_bytes != n - kFrameHeaderBytes)
    return fw::fail(err, Status::BadData, "FRAM seq %u: %u coded bytes declared, chunk holds %u", m.seq, m.coded_bytes,
                    n - kFrameHeaderBytes);
  const uint8_t* data = p + kFrameHeaderBytes;
  if (m.codec == kCodecRaw) {
    if (m.coded_bytes != raw)
      return fw::fail(err, Status::BadData, "FRAM seq %u: raw frame of %u bytes, needs %u", m.seq, m.coded_bytes, raw);
  } else if (m.codec == kCodecDeflate) {
    inflateReset(&zs_);
    zs_.next_in = const_cast<uint8_t*>(data);
    zs_.avail_in = m.coded_bytes;
    zs_.next_out = shuffled_.get();
    zs_.avail_out = raw;
    const int r = inflate(&zs_, Z_FINISH);
    if (r != Z_STREAM_END || zs_.total_out != raw || zs_.avail_in != 0)
      return fw::fail(err, Status::BadData, "FRAM seq %u: zlib stream does not inflate to %u bytes (%s)", m.seq, raw,
                      zs_.msg ? zs_.msg : (r == Z_STREAM_END ? "size mismatch" : "incomplete"));
  } else if (m.codec == kCodecZstd) {
    const size_t r = ZSTD_decompressDCtx(zd_, shuffled_.get(), raw, data, m.coded_bytes);
    if (ZSTD_isError(r) || r != raw)
      return fw::fail(err, Status::BadData, "FRAM seq %u: zstd frame does not decompress to %u bytes (%s)", m.seq, raw,
                      ZSTD_isError(r) ? ZSTD_getErrorName(r) : "size mismatch");
  } else {
    return fw::fail(err, Status::BadData, "FRAM seq %u: unknown codec %u", m.seq, m.codec);
  }
  out.width = m.width;
  out.height = m.height;
  out.seq = m.seq;
  out.t_capture_ns = m.t_capture_ns;
  out.intrinsics = m.intrinsics;
  out.has_depth = native;
  out.depth_unit_mm = m.depth_unit_mm;
  out.amplitude_bits = (m.planes & (1u << kPlaneAmplitude8)) ? 8 : 16;
  out.has_amplitude = m.planes & ((1u << kPlaneAmplitude) | (1u << kPlaneAmplitude8));
  out.has_grey = m.planes & (1u << kPlaneGrey);
  const uint8_t* s = m.codec == kCodecRaw ? data : shuffled_.get();
  const bool amp8 = m.planes & (1u << kPlaneAmplitude8);
  for (int i = 0; i < kPlaneCount; ++i) {
    if (i == kPlaneAmplitude8 && !amp8) continue;          // the amplitude's storage is zeroed by plane 0
    if (i == kPlaneAmplitude && amp8) continue;            // filled by plane 7
    if (native && ((kPlanesDerived >> i) & 1u)) continue;  // made below
    uint8_t* dst = static_cast<uint8_t*>(planePtr(out, i));
    const uint32_t eb = kPlaneBytes[i], mb = memBytes(i);
    if (!(m.planes & (1u << i))) {
      std::memset(dst, 0, mb * pixels);
      continue;
    }
    if (i == kPlaneAmplitude8) {
      uint16_t* a = out.amplitude.data();
      for (uint32_t k = 0; k < pixels; ++k) a[k] = s[k];
    } else if (m.codec == kCodecRaw) {
      std::memcpy(dst, s, eb * pixels);
    } else {
      for (uint32_t b = 0; b < eb; ++b)
        for (uint32_t k = 0; k < pixels; ++k) dst[k * eb + b] = s[b * pixels + k];
    }
    s += eb * pixels;
  }
  if (native) {
    // The driver's own conversion (drivers/uvc_depth): the same function, so the same bits.
    const hal::TofIntrinsics& k = m.intrinsics;
    fw::backProjectImage(out.depth.data(), m.width, m.height, k.fx, k.fy, k.cx, k.cy, m.depth_unit_mm, out.x.data(),
                         out.y.data(), out.z.data(), out.distance_m.data());
  }
  return Status::Ok;
}

}  // namespace fw::rec
