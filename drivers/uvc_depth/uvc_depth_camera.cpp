#include "drivers/uvc_depth/uvc_depth_camera.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>

#include <algorithm>
#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstring>

#include "firmware/base/back_project.hpp"

namespace drv::uvc {
namespace {

// Bytes per pixel of one row (INZI: of one of its two planes).
uint32_t bytesPerPixel(uint32_t f) { return f == V4L2_PIX_FMT_GREY ? 1 : 2; }

int64_t timestampNs(const v4l2_buffer& b) {
  return int64_t{b.timestamp.tv_sec} * 1'000'000'000 + int64_t{b.timestamp.tv_usec} * 1000;
}

}  // namespace

fw::Status validateConfig(const UvcDepthConfig& c, fw::ErrorText* why) {
  const char* w = nullptr;
  if (c.width == 0 || c.height == 0 || c.width > 8192 || c.height > 8192) w = "width and height must be 1..8192";
  else if (c.fps == 0 || c.fps > 1000) w = "fps must be 1..1000";
  else if (!(c.depth_unit_mm > 0.0f && c.depth_unit_mm <= 100.0f)) w = "depth_unit_mm must be > 0 and at most 100";
  else if (!(c.intrinsics.fx > 0.0f) || !(c.intrinsics.fy > 0.0f)) w = "the depth intrinsics need fx, fy > 0";
  else if (!(c.intrinsics.cx >= 0.0f && c.intrinsics.cy >= 0.0f)) w = "the depth intrinsics need cx, cy >= 0";
  else if (uint64_t{c.width} * c.height > cfg::kMaxFramePixels) w = "width x height above the frame ceiling (1280x720)";
  else if (c.buffers < 2 || c.buffers > kMaxBuffers) w = "buffers must be 2..4";
  else if (c.stall_timeout_ns <= 0 || c.backoff_initial_ns <= 0 || c.backoff_max_ns < c.backoff_initial_ns)
    w = "stall timeout and backoff must be positive (backoff_max >= backoff_initial)";
  else if (c.pump_timeout_ms == 0 || c.pump_timeout_ms > 1000 || c.ir_wait_ms > 1000) w = "pump/ir waits out of range";
  else if (c.serial[sizeof c.serial - 1] != 0 || c.sysfs_root[sizeof c.sysfs_root - 1] != 0 ||
           c.dev_root[sizeof c.dev_root - 1] != 0)
    w = "serial or paths not terminated";
  if (w != nullptr) return fw::fail(why, fw::Status::InvalidArg, "%s", w);
  return fw::Status::Ok;
}

const char* uvcStateName(UvcState s) {
  switch (s) {
    case UvcState::Idle: return "idle";
    case UvcState::Connecting: return "connecting";
    case UvcState::Streaming: return "streaming";
    case UvcState::Backoff: return "backoff";
    case UvcState::Stopped: return "stopped";
  }
  return "unknown";
}

UvcDepthStreamer::UvcDepthStreamer(v4l2::V4l2Io& io, hal::Clock& clock, const UvcDepthConfig& config)
    : io_(io),
      clock_(clock),
      cfg_(config),
      slot_(std::make_unique<fw::LatestSlot<hal::TofFrame>>()),
      modes_(std::make_unique<v4l2::ModeList>()) {
  FW_ASSERT(validateConfig(cfg_, nullptr) == fw::Status::Ok);
  // Every frame is reserved here for the configured mode; the camera's mode is the nearest that fits.
  max_pixels_ = cfg_.width * cfg_.height;
  reserved_ = slot_->forEachBuffer([&](hal::TofFrame& f) {
    return f.reserve(static_cast<uint16_t>(cfg_.width), static_cast<uint16_t>(cfg_.height));
  });
  ir_stage_ = std::make_unique<uint16_t[]>(max_pixels_);
  backoff_ns_ = cfg_.backoff_initial_ns;
}

UvcDepthStreamer::~UvcDepthStreamer() { shutdown(); }

UvcCounters UvcDepthStreamer::counters() const {
  auto ld = [](const std::atomic<uint64_t>& a) { return a.load(std::memory_order_relaxed); };
  UvcCounters s;
  s.frames = ld(c_.frames);
  s.seq_gaps = ld(c_.seq_gaps);
  s.error_buffers = ld(c_.error_buffers);
  s.short_buffers = ld(c_.short_buffers);
  s.stalls = ld(c_.stalls);
  s.disconnects = ld(c_.disconnects);
  s.reconnects = ld(c_.reconnects);
  s.open_failures = ld(c_.open_failures);
  s.ioctl_errors = ld(c_.ioctl_errors);
  s.non_monotonic = ld(c_.non_monotonic);
  s.ir_frames = ld(c_.ir_frames);
  s.ir_unmatched = ld(c_.ir_unmatched);
  s.ir_bad_buffers = ld(c_.ir_bad_buffers);
  return s;
}

hal::TofDeviceInfo UvcDepthStreamer::info() const {
  std::lock_guard<std::mutex> lock(info_mutex_);
  return info_;
}

void UvcDepthStreamer::report(char* out, uint32_t cap) const {
  if (cap == 0) return;
  std::lock_guard<std::mutex> lock(info_mutex_);
  std::snprintf(out, cap, "%s", report_);
}

void UvcDepthStreamer::setError(const char* fmt, ...) {
  std::lock_guard<std::mutex> lock(info_mutex_);
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(report_, sizeof report_, fmt, ap);
  va_end(ap);
}

fw::Status UvcDepthStreamer::setupStream(Stream& s, uint32_t fourcc, uint32_t w, uint32_t h, uint32_t fps) {
  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  f.fmt.pix.width = w;
  f.fmt.pix.height = h;
  f.fmt.pix.pixelformat = fourcc;
  f.fmt.pix.field = V4L2_FIELD_NONE;
  int r = io_.ioctl(s.fd, VIDIOC_S_FMT, &f);
  if (r == -ENODEV) return fw::Status::Disconnected;
  if (r < 0) return inc(c_.ioctl_errors), fw::Status::IoError;
  if (f.fmt.pix.width != w || f.fmt.pix.height != h || f.fmt.pix.pixelformat != fourcc) return fw::Status::Unsupported;
  s.fourcc = fourcc;
  s.width = w;
  s.height = h;
  s.bytesperline = std::max(f.fmt.pix.bytesperline, w * bytesPerPixel(fourcc));
  s.sizeimage = std::max(f.fmt.pix.sizeimage, s.bytesperline * h);
  // INZI: the infrared plane (Y10 in 16-bit cells) and then the Z16 plane, each w x h, contiguous.
  s.min_bytes = fourcc == V4L2_PIX_FMT_INZI ? w * h * 4 : s.bytesperline * h;
  s.sizeimage = std::max(s.sizeimage, s.min_bytes);
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  parm.parm.capture.timeperframe.numerator = 1;
  parm.parm.capture.timeperframe.denominator = fps;
  r = io_.ioctl(s.fd, VIDIOC_S_PARM, &parm);
  if (r == -ENODEV) return fw::Status::Disconnected;
  const v4l2_fract& tpf = parm.parm.capture.timeperframe;
  s.fps = (r == 0 && tpf.numerator) ? (tpf.denominator + tpf.numerator / 2) / tpf.numerator : 0;
  v4l2_requestbuffers rb{};
  rb.count = cfg_.buffers;
  rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  rb.memory = V4L2_MEMORY_MMAP;
  r = io_.ioctl(s.fd, VIDIOC_REQBUFS, &rb);
  if (r == -ENODEV) return fw::Status::Disconnected;
  if (r < 0) return inc(c_.ioctl_errors), fw::Status::IoError;
  if (rb.count < 2) return fw::Status::NoSpace;
  s.nbuf = std::min<uint32_t>(rb.count, kMaxBuffers);
  for (uint32_t i = 0; i < s.nbuf; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    r = io_.ioctl(s.fd, VIDIOC_QUERYBUF, &b);
    if (r == -ENODEV) return fw::Status::Disconnected;
    if (r < 0) return inc(c_.ioctl_errors), fw::Status::IoError;
    if (b.length < s.sizeimage) return fw::Status::BadData;
    void* p = io_.mmap(b.length, s.fd, static_cast<off_t>(b.m.offset));
    if (!p) return fw::Status::IoError;
    s.map[i] = p;
    s.map_len[i] = b.length;
  }
  return fw::Status::Ok;
}

fw::Status UvcDepthStreamer::streamOn(Stream& s) {
  for (uint32_t i = 0; i < s.nbuf; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    const int r = io_.ioctl(s.fd, VIDIOC_QBUF, &b);
    if (r == -ENODEV) return fw::Status::Disconnected;
    if (r < 0) return inc(c_.ioctl_errors), fw::Status::IoError;
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  const int r = io_.ioctl(s.fd, VIDIOC_STREAMON, &type);
  if (r == -ENODEV) return fw::Status::Disconnected;
  if (r < 0) return inc(c_.ioctl_errors), fw::Status::IoError;
  s.have_seq = false;
  return fw::Status::Ok;
}

void UvcDepthStreamer::closeStream(Stream& s) {
  if (s.fd >= 0) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    (void)io_.ioctl(s.fd, VIDIOC_STREAMOFF, &type);
  }
  for (uint32_t i = 0; i < kMaxBuffers; ++i) {
    if (s.map[i]) io_.munmap(s.map[i], s.map_len[i]);
    s.map[i] = nullptr;
    s.map_len[i] = 0;
  }
  if (s.fd >= 0) io_.close(s.fd);
  s = Stream{};
}

void UvcDepthStreamer::teardown() {
  closeStream(depth_);
  closeStream(ir_);
  ir_valid_ = false;
}

fw::Status UvcDepthStreamer::connectOnce() {
  teardown();
  VideoNode nodes[kMaxNodes];
  const uint32_t n = findNodes(cfg_.sysfs_root, cfg_.vid, cfg_.pid, cfg_.serial, nodes, kMaxNodes);
  if (n == 0) {
    setError("no video node of USB device %04x:%04x%s%s under %s/class/video4linux", cfg_.vid, cfg_.pid,
             cfg_.serial[0] ? " with serial " : "", cfg_.serial, cfg_.sysfs_root);
    return fw::Status::NotReady;
  }
  // The first camera (by USB path) that matched; its nodes only.
  const char* usb = nodes[0].usb_path;
  char offered[400] = {};
  size_t off_n = 0;
  int ir_index = -1;
  for (uint32_t i = 0; i < n; ++i) {
    if (std::strcmp(nodes[i].usb_path, usb) != 0) continue;
    char path[96];
    std::snprintf(path, sizeof path, "%s/%s", cfg_.dev_root, nodes[i].name);
    const int fd = io_.open(path, O_RDWR | O_NONBLOCK);
    if (fd < 0) continue;  // gone meanwhile, or no permission: the others may do
    v4l2_capability cap{};
    const uint32_t need = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
    bool keep = false;
    if (io_.ioctl(fd, VIDIOC_QUERYCAP, &cap) == 0) {
      const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
      if ((caps & need) == need && v4l2::listModes(io_, fd, *modes_) == 0) {
        char desc[200];
        v4l2::describeModes(*modes_, desc, sizeof desc);
        if (off_n + 8 < sizeof offered)
          off_n += static_cast<size_t>(std::snprintf(offered + off_n, sizeof offered - off_n, "%s%s: %s",
                                                     off_n ? "; " : "", nodes[i].name, desc));
        off_n = std::min(off_n, sizeof offered - 1);
        const bool z16 = modes_->hasFormat(V4L2_PIX_FMT_Z16), inzi = modes_->hasFormat(V4L2_PIX_FMT_INZI);
        if (depth_.fd < 0 && (z16 || inzi)) {
          const uint32_t fmt = z16 ? V4L2_PIX_FMT_Z16 : V4L2_PIX_FMT_INZI;
          uint32_t w = 0, h = 0, f = 0;
          if (!v4l2::nearestMode(*modes_, fmt, cfg_.width, cfg_.height, cfg_.fps, max_pixels_, &w, &h, &f)) {
            io_.close(fd);
            setError(
                "%s: every %s mode is larger than the configured %ux%u (the frames are reserved for it); it "
                "offers %s",
                nodes[i].name, z16 ? "Z16" : "INZI", cfg_.width, cfg_.height, desc);
            return fw::Status::NoSpace;
          }
          depth_.fd = fd;
          depth_.fourcc = fmt;
          std::snprintf(depth_.name, sizeof depth_.name, "%s", nodes[i].name);
          depth_.width = w, depth_.height = h, depth_.fps = f;
          keep = true;
        } else if (ir_index < 0 && cfg_.infrared == Infrared::Auto && !z16 && !inzi &&
                   (modes_->hasFormat(V4L2_PIX_FMT_Y16) || modes_->hasFormat(V4L2_PIX_FMT_GREY) ||
                    modes_->hasFormat(V4L2_PIX_FMT_Y8I))) {
          ir_index = static_cast<int>(i);  // its format is chosen once the depth mode is known (below)
        }
      }
    }
    if (!keep) io_.close(fd);
  }
  if (depth_.fd < 0) {
    setError("%04x:%04x: no Z16 depth mode (nor INZI); it offers %s", cfg_.vid, cfg_.pid,
             off_n ? offered : "no capture node");
    return fw::Status::Unsupported;
  }
  const uint32_t w = depth_.width, h = depth_.height, fps = depth_.fps;
  const bool inzi = depth_.fourcc == V4L2_PIX_FMT_INZI;
  char depth_fmt[5];
  v4l2::fourccName(depth_.fourcc, depth_fmt);
  fw::Status s = setupStream(depth_, depth_.fourcc, w, h, fps);
  if (s != fw::Status::Ok) {
    setError("%s: %s %ux%u@%u refused (%s)", depth_.name, depth_fmt, w, h, fps, fw::statusName(s));
    teardown();
    return s == fw::Status::Unsupported ? fw::Status::IoError : s;
  }
  // The infrared node: the same size as the depth stream, else none (with the reason in the report).
  char ir_note[96] = "no infrared stream: amplitude absent, the pipeline's amplitude threshold is off";
  if (cfg_.infrared == Infrared::Off) std::snprintf(ir_note, sizeof ir_note, "infrared off (configured)");
  else if (inzi) std::snprintf(ir_note, sizeof ir_note, "infrared in the depth buffer (INZI, 10-bit)");
  if (ir_index >= 0 && !inzi) {
    char path[96];
    std::snprintf(path, sizeof path, "%s/%s", cfg_.dev_root, nodes[ir_index].name);
    const int fd = io_.open(path, O_RDWR | O_NONBLOCK);
    // The first infrared format the node offers at exactly the depth stream's size.
    uint32_t ir_fourcc = 0;
    if (fd >= 0 && v4l2::listModes(io_, fd, *modes_) == 0) {
      const uint32_t prefs[3] = {V4L2_PIX_FMT_Y16, V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_Y8I};
      for (uint32_t p : prefs)
        for (uint32_t m = 0; m < modes_->count && !ir_fourcc; ++m)
          if (modes_->modes[m].fourcc == p && modes_->modes[m].width == w && modes_->modes[m].height == h)
            ir_fourcc = p;
    }
    if (fd >= 0) {
      ir_.fd = fd;
      std::snprintf(ir_.name, sizeof ir_.name, "%s", nodes[ir_index].name);
      const fw::Status is = ir_fourcc ? setupStream(ir_, ir_fourcc, w, h, fps) : fw::Status::Unsupported;
      if (is != fw::Status::Ok || streamOn(ir_) != fw::Status::Ok) {
        std::snprintf(ir_note, sizeof ir_note, "infrared %s refused %ux%u: amplitude absent, threshold off", ir_.name,
                      w, h);
        closeStream(ir_);
        if (is == fw::Status::Disconnected) {
          teardown();
          return fw::Status::Disconnected;
        }
      } else {
        char name[5];
        v4l2::fourccName(ir_fourcc, name);
        std::snprintf(ir_note, sizeof ir_note, "infrared %s %s", ir_.name, name);
      }
    }
  }
  s = streamOn(depth_);
  if (s != fw::Status::Ok) {
    setError("%s: stream on failed (%s)", depth_.name, fw::statusName(s));
    teardown();
    return s;
  }
  has_ir_.store(ir_.fd >= 0 || (inzi && cfg_.infrared == Infrared::Auto), std::memory_order_relaxed);
  {
    std::lock_guard<std::mutex> lock(info_mutex_);
    info_ = hal::TofDeviceInfo{};
    std::snprintf(info_.serial, sizeof info_.serial, "%s", nodes[0].serial);
    std::snprintf(info_.firmware, sizeof info_.firmware, "uvc");
    info_.width = static_cast<uint16_t>(w);
    info_.height = static_cast<uint16_t>(h);
    info_.intrinsics = cfg_.intrinsics;
    std::snprintf(report_, sizeof report_, "%s %s %ux%u@%u (asked %ux%u@%u), %s", depth_.name, depth_fmt, w, h,
                  depth_.fps, cfg_.width, cfg_.height, cfg_.fps, ir_note);
  }
  last_frame_ns_ = clock_.nowNs();
  return fw::Status::Ok;
}

fw::Status UvcDepthStreamer::start() {
  const UvcState st = state();
  if (st == UvcState::Streaming || st == UvcState::Backoff || st == UvcState::Connecting) return fw::Status::Ok;
  if (reserved_ != fw::Status::Ok) {
    setError("no memory for %ux%u frames", cfg_.width, cfg_.height);
    return reserved_;
  }
  setState(UvcState::Connecting);
  const fw::Status r = connectOnce();
  if (r != fw::Status::Ok) {
    inc(c_.open_failures);
    failedAttempt();
    return r;
  }
  ever_connected_.store(true, std::memory_order_relaxed);
  backoff_ns_ = cfg_.backoff_initial_ns;
  setState(UvcState::Streaming);
  return fw::Status::Ok;
}

void UvcDepthStreamer::failedAttempt() {
  next_attempt_ns_ = clock_.nowNs() + backoff_ns_;
  backoff_ns_ = (backoff_ns_ > cfg_.backoff_max_ns / 2) ? cfg_.backoff_max_ns : backoff_ns_ * 2;
  setState(UvcState::Backoff);
}

void UvcDepthStreamer::lose() {
  inc(c_.disconnects);
  teardown();
  backoff_ns_ = cfg_.backoff_initial_ns;
  failedAttempt();
}

fw::Status UvcDepthStreamer::restart() {
  inc(c_.stalls);
  for (Stream* s : {&depth_, &ir_}) {
    if (s->fd < 0) continue;
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (io_.ioctl(s->fd, VIDIOC_STREAMOFF, &type) == -ENODEV) return fw::Status::Disconnected;
    FW_TRY(streamOn(*s));
  }
  ir_valid_ = false;
  last_frame_ns_ = clock_.nowNs();
  return fw::Status::Ok;
}

void UvcDepthStreamer::requeue(Stream& s, uint32_t index) {
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  b.index = index;
  const int r = io_.ioctl(s.fd, VIDIOC_QBUF, &b);
  if (r < 0 && r != -ENODEV) inc(c_.ioctl_errors);  // ENODEV: the next dequeue says it
}

int UvcDepthStreamer::dequeue(Stream& s, bool ir, uint32_t* index, int64_t* t_ns) {
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  const int r = io_.ioctl(s.fd, VIDIOC_DQBUF, &b);
  if (r == -EAGAIN) return 0;
  if (r == -ENODEV || r == -ENXIO) return lose(), -1;
  if (r < 0 || b.index >= s.nbuf) return inc(c_.ioctl_errors), 0;
  const bool error = (b.flags & V4L2_BUF_FLAG_ERROR) != 0;
  const bool shrt = b.bytesused < s.min_bytes;
  // Sequence numbers count every frame the device produced, damaged ones too.
  if (!ir) {
    if (s.have_seq && b.sequence > s.last_seq + 1) inc(c_.seq_gaps, b.sequence - s.last_seq - 1);
    s.last_seq = b.sequence;
    s.have_seq = true;
  }
  if (error || shrt) {
    if (ir) inc(c_.ir_bad_buffers);
    else if (error) inc(c_.error_buffers);
    else inc(c_.short_buffers);
    requeue(s, b.index);
    return 0;
  }
  const int64_t ts = timestampNs(b);
  const bool mono = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC && ts > 0;
  if (!mono && !ir) inc(c_.non_monotonic);
  *t_ns = mono ? ts : clock_.nowNs();
  *index = b.index;
  return 1;
}

void UvcDepthStreamer::takeInfrared(uint32_t index, int64_t t_ns) {
  const uint8_t* src = static_cast<const uint8_t*>(ir_.map[index]);
  const uint32_t w = ir_.width, h = ir_.height;
  for (uint32_t v = 0; v < h; ++v) {
    const uint8_t* row = src + size_t{v} * ir_.bytesperline;
    uint16_t* dst = ir_stage_.get() + size_t{v} * w;
    if (ir_.fourcc == V4L2_PIX_FMT_Y16) std::memcpy(dst, row, size_t{w} * 2);
    else if (ir_.fourcc == V4L2_PIX_FMT_GREY)
      for (uint32_t u = 0; u < w; ++u) dst[u] = row[u];
    else
      for (uint32_t u = 0; u < w; ++u) dst[u] = row[2 * u];  // Y8I: the left imager's byte
  }
  ir_t_ns_ = t_ns;
  ir_valid_ = true;
  requeue(ir_, index);
}

void UvcDepthStreamer::publishDepth(uint32_t index, int64_t t_ns) {
  hal::TofFrame& f = slot_->back();
  const uint32_t w = depth_.width, h = depth_.height;
  f.width = static_cast<uint16_t>(w);
  f.height = static_cast<uint16_t>(h);
  f.seq = depth_.last_seq;
  f.t_capture_ns = t_ns;
  f.intrinsics = cfg_.intrinsics;
  const bool inzi = depth_.fourcc == V4L2_PIX_FMT_INZI;
  const uint8_t* buf = static_cast<const uint8_t*>(depth_.map[index]);
  // INZI: the Z16 plane follows the infrared plane, its rows w values apart.
  const uint8_t* src = inzi ? buf + size_t{w} * h * 2 : buf;
  const size_t stride = inzi ? size_t{w} * 2 : depth_.bytesperline;
  // The Z16 counts as they came (the recordings store these), then x, y, z and distance made from them.
  for (uint32_t v = 0; v < h; ++v) std::memcpy(f.depth.data() + size_t{v} * w, src + size_t{v} * stride, size_t{w} * 2);
  const hal::TofIntrinsics& k = cfg_.intrinsics;
  fw::backProjectImage(f.depth.data(), w, h, k.fx, k.fy, k.cx, k.cy, cfg_.depth_unit_mm, f.x.data(), f.y.data(),
                       f.z.data(), f.distance_m.data());
  f.has_depth = true;
  f.depth_unit_mm = cfg_.depth_unit_mm;
  f.has_grey = false;
  const size_t n = size_t{w} * h;
  // INZI: the infrared plane of this very buffer (10-bit values as they are). Otherwise the infrared frame
  // of the same exposure (within half a frame period), else none.
  const bool own_ir = inzi && cfg_.infrared == Infrared::Auto;
  if (own_ir) std::memcpy(f.amplitude.data(), buf, n * sizeof(uint16_t));
  f.amplitude_bits = (own_ir || ir_.fourcc == V4L2_PIX_FMT_Y16) ? 16 : 8;  // GREY, Y8I: one byte a pixel
  requeue(depth_, index);
  const int64_t half = depth_.fps ? 500'000'000 / depth_.fps : 16'000'000;
  const bool matched = own_ir || (ir_valid_ && (ir_t_ns_ - t_ns <= half) && (t_ns - ir_t_ns_ <= half));
  f.has_amplitude = matched;
  if (own_ir) {
    inc(c_.ir_frames);
  } else if (matched) {
    std::memcpy(f.amplitude.data(), ir_stage_.get(), n * sizeof(uint16_t));
    inc(c_.ir_frames);
  } else {
    // No amplitude plane (the view's is null: the pipeline's amplitude threshold does not apply).
    std::fill(f.amplitude.data(), f.amplitude.data() + n, uint16_t{0});
    if (ir_.fd >= 0) inc(c_.ir_unmatched);
  }
  std::fill(f.grey.data(), f.grey.data() + n, uint16_t{0});  // none (the view's is null)
  slot_->publish();
  inc(c_.frames);
  last_frame_ns_ = clock_.nowNs();
}

void UvcDepthStreamer::step() {
  switch (state()) {
    case UvcState::Idle:
    case UvcState::Stopped: clock_.sleepUntilNs(clock_.nowNs() + int64_t{cfg_.pump_timeout_ms} * 1'000'000); return;
    case UvcState::Connecting:
    case UvcState::Backoff: {
      const int64_t now = clock_.nowNs();
      if (state() == UvcState::Backoff && now < next_attempt_ns_) {
        const int64_t wake = now + int64_t{cfg_.pump_timeout_ms} * 1'000'000;
        clock_.sleepUntilNs(std::min(wake, next_attempt_ns_));
        return;
      }
      setState(UvcState::Connecting);
      if (connectOnce() != fw::Status::Ok) {
        inc(c_.open_failures);
        failedAttempt();
        return;
      }
      if (ever_connected_.load(std::memory_order_relaxed)) inc(c_.reconnects);
      ever_connected_.store(true, std::memory_order_relaxed);
      backoff_ns_ = cfg_.backoff_initial_ns;
      setState(UvcState::Streaming);
      return;
    }
    case UvcState::Streaming: break;
  }
  // Infrared frames that are ready: keep the newest.
  uint32_t idx = 0;
  int64_t t = 0;
  auto drainIr = [&](int wait_ms) {
    // At most one pass over the buffers: a camera that delivers faster than this thread takes them cannot
    // hold it here.
    for (uint32_t k = 0; k < kMaxBuffers && ir_.fd >= 0 && state() == UvcState::Streaming; ++k) {
      const int pr = io_.pollReadable(ir_.fd, wait_ms);
      if (pr <= 0) return;
      const int d = dequeue(ir_, true, &idx, &t);
      if (d < 0) return;
      if (d == 0) return;
      takeInfrared(idx, t);
      wait_ms = 0;
    }
  };
  drainIr(0);
  if (state() != UvcState::Streaming) return;
  const int pr = io_.pollReadable(depth_.fd, static_cast<int>(cfg_.pump_timeout_ms));
  if (pr < 0) {
    if (pr == -ENODEV || pr == -EBADF) lose();
    else inc(c_.ioctl_errors);
    return;
  }
  if (pr > 0) {
    const int d = dequeue(depth_, false, &idx, &t);
    if (d < 0) return;
    if (d > 0) {
      if (ir_.fd >= 0) {
        const int64_t half = depth_.fps ? 500'000'000 / depth_.fps : 16'000'000;
        if (!ir_valid_ || t - ir_t_ns_ > half) drainIr(static_cast<int>(cfg_.ir_wait_ms));
        if (state() != UvcState::Streaming) return;
      }
      publishDepth(idx, t);
      return;
    }
  }
  if (clock_.nowNs() - last_frame_ns_ > cfg_.stall_timeout_ns) {
    const fw::Status s = restart();
    if (s == fw::Status::Disconnected) {
      lose();
    } else if (s != fw::Status::Ok) {
      teardown();
      failedAttempt();
    }
  }
}

void UvcDepthStreamer::shutdown() {
  teardown();
  if (state() != UvcState::Idle) setState(UvcState::Stopped);
}

fw::Status UvcDepthStreamer::poll(hal::TofFrame& out) {
  if (slot_->update()) {
    if (out.capacity() < slot_->front().pixels()) return fw::Status::NoSpace;  // `out` reserved too small
    out = slot_->front();
    return fw::Status::Ok;
  }
  const UvcState s = state();
  const bool gone =
      (s == UvcState::Backoff || s == UvcState::Connecting) && ever_connected_.load(std::memory_order_relaxed);
  return gone ? fw::Status::Disconnected : fw::Status::NotReady;
}

// ---- UvcDepthCamera ----------------------------------------------------------------------------------

UvcDepthCamera::UvcDepthCamera(v4l2::V4l2Io& io, hal::Clock& clock, const UvcDepthConfig& config)
    : s_(io, clock, config) {}

UvcDepthCamera::~UvcDepthCamera() { close(); }

fw::Status UvcDepthCamera::open() {
  if (opened_) return fw::Status::Ok;
  opened_ = true;
  return s_.start();
}

fw::Status UvcDepthCamera::startStream() {
  if (!opened_) (void)open();  // not there yet is fine: the I/O thread keeps trying with backoff
  if (thread_.joinable()) return fw::Status::Ok;
  stop_.store(false, std::memory_order_relaxed);
  thread_ = std::thread([this] {
    while (!stop_.load(std::memory_order_relaxed)) {
      if (heartbeat_) heartbeat_(heartbeat_ctx_);
      s_.step();
    }
  });
  return fw::Status::Ok;
}

void UvcDepthCamera::stopStream() {
  if (!thread_.joinable()) return;
  stop_.store(true, std::memory_order_relaxed);
  thread_.join();
}

void UvcDepthCamera::close() {
  stopStream();
  if (opened_) s_.shutdown();
  opened_ = false;
}

}  // namespace drv::uvc
