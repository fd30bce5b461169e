#include "drivers/v4l2/v4l2_camera.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace drv::v4l2 {
namespace {

uint32_t fourccOf(hal::VideoPixelFormat f) {
  return f == hal::VideoPixelFormat::Yuyv ? V4L2_PIX_FMT_YUYV : V4L2_PIX_FMT_GREY;
}

template <size_t N>
void copyName(char (&dst)[N], const uint8_t* src, size_t src_len) {
  const size_t n = std::min(N - 1, strnlen(reinterpret_cast<const char*>(src), src_len));
  std::memcpy(dst, src, n);
  dst[n] = '\0';
}

}  // namespace

V4l2Camera::V4l2Camera(V4l2Io& io, hal::Clock& clock, const V4l2Config& config) : io_(io), clock_(clock), cfg_(config) {
  cfg_.device[sizeof cfg_.device - 1] = '\0';
  cfg_.mode_count = std::clamp<uint32_t>(cfg_.mode_count, 1, kMaxModes);
  cfg_.buffers = std::clamp<uint32_t>(cfg_.buffers, 2, kMaxBuffers);
  cfg_.watchdog_ns = std::max<int64_t>(cfg_.watchdog_ns, 50'000'000);
  cfg_.backoff_min_ns = std::max<int64_t>(cfg_.backoff_min_ns, 1'000'000);
  cfg_.backoff_max_ns = std::max(cfg_.backoff_max_ns, cfg_.backoff_min_ns);
  backoff_ns_ = cfg_.backoff_min_ns;
}

V4l2Camera::~V4l2Camera() { close(); }

fw::Status V4l2Camera::mapErrno(int e, bool count_ioctl) {
  switch (-e) {
    case ENODEV:
    case ENXIO:
    case ENOENT: return fw::Status::Disconnected;
    case EBUSY: return fw::Status::Busy;
    case EAGAIN: return fw::Status::NotReady;
    case EINVAL:
    case ENOTTY:
      if (count_ioctl) ++counters_.ioctl_errors;
      return fw::Status::Unsupported;
    default:
      if (count_ioctl) ++counters_.ioctl_errors;
      return fw::Status::IoError;
  }
}

uint8_t* V4l2Camera::bufferData(uint32_t i) {
  return cfg_.io == IoMethod::Mmap ? static_cast<uint8_t*>(mapped_[i]) : user_[i];
}

fw::Status V4l2Camera::open() {
  if (state_ == State::Gone) return fw::Status::Disconnected;  // waitFrame() re-opens it, with backoff
  if (state_ != State::Closed) return fw::Status::Ok;
  const fw::Status s = openDevice();
  if (s != fw::Status::Ok) closeFd();
  return s;
}

fw::Status V4l2Camera::openDevice() {
  const int fd = io_.open(cfg_.device, O_RDWR | O_NONBLOCK);
  if (fd < 0) return mapErrno(fd, false);
  fd_ = fd;
  v4l2_capability cap{};
  int r = io_.ioctl(fd_, VIDIOC_QUERYCAP, &cap);
  if (r < 0) return mapErrno(r, true);
  const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE) || !(caps & V4L2_CAP_STREAMING)) return fw::Status::Unsupported;
  copyName(info_.driver, cap.driver, sizeof cap.driver);
  copyName(info_.card, cap.card, sizeof cap.card);
  copyName(info_.bus, cap.bus_info, sizeof cap.bus_info);
  FW_TRY(negotiate());
  FW_TRY(requestBuffers());
  state_ = State::Open;
  return fw::Status::Ok;
}

fw::Status V4l2Camera::negotiate() {
  fw::Status last = fw::Status::Unsupported;
  for (uint32_t m = 0; m < cfg_.mode_count; ++m) {
    const hal::VideoMode& want = cfg_.modes[m];
    if (want.width == 0 || want.height == 0 || want.width > hal::kMaxVideoWidth || want.height > hal::kMaxVideoHeight)
      continue;
    v4l2_format f{};
    f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    f.fmt.pix.width = want.width;
    f.fmt.pix.height = want.height;
    f.fmt.pix.pixelformat = fourccOf(want.format);
    f.fmt.pix.field = V4L2_FIELD_NONE;
    const int r = io_.ioctl(fd_, VIDIOC_S_FMT, &f);
    if (r < 0) {
      last = mapErrno(r, true);
      if (last == fw::Status::Disconnected || last == fw::Status::Busy) return last;
      continue;
    }
    if (f.fmt.pix.width != want.width || f.fmt.pix.height != want.height ||
        f.fmt.pix.pixelformat != fourccOf(want.format))
      continue;  // the device substituted another mode: try the next one
    const uint32_t bpp = want.format == hal::VideoPixelFormat::Yuyv ? 2 : 1;
    bytesperline_ = std::max(f.fmt.pix.bytesperline, want.width * bpp);
    sizeimage_ = std::max(f.fmt.pix.sizeimage, bytesperline_ * want.height);
    if (sizeimage_ > kMaxBufferBytes) continue;
    fourcc_ = f.fmt.pix.pixelformat;
    info_.mode = want;
    // Frame rate: a device that refuses S_PARM keeps its own rate (reported as 0).
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    parm.parm.capture.timeperframe.numerator = 1;
    parm.parm.capture.timeperframe.denominator = want.fps;
    const int pr = io_.ioctl(fd_, VIDIOC_S_PARM, &parm);
    if (pr < 0 || parm.parm.capture.timeperframe.numerator == 0) {
      if (pr == -ENODEV) return fw::Status::Disconnected;
      info_.mode.fps = 0;
    } else {
      info_.mode.fps = parm.parm.capture.timeperframe.denominator / parm.parm.capture.timeperframe.numerator;
    }
    return fw::Status::Ok;
  }
  return last == fw::Status::Ok ? fw::Status::Unsupported : last;
}

fw::Status V4l2Camera::requestBuffers() {
  v4l2_requestbuffers rb{};
  rb.count = cfg_.buffers;
  rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  rb.memory = cfg_.io == IoMethod::Mmap ? V4L2_MEMORY_MMAP : V4L2_MEMORY_USERPTR;
  const int r = io_.ioctl(fd_, VIDIOC_REQBUFS, &rb);
  if (r < 0) return mapErrno(r, true);
  if (rb.count < 2 || rb.count > kMaxBuffers) return fw::Status::NoSpace;
  nbuf_ = rb.count;
  if (cfg_.io == IoMethod::Mmap) {
    for (uint32_t i = 0; i < nbuf_; ++i) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = i;
      const int q = io_.ioctl(fd_, VIDIOC_QUERYBUF, &b);
      if (q < 0) return mapErrno(q, true);
      if (b.length < sizeimage_) return fw::Status::BadData;
      void* p = io_.mmap(b.length, fd_, static_cast<off_t>(b.m.offset));
      if (!p) return fw::Status::IoError;
      mapped_[i] = p;
      mapped_len_[i] = b.length;
    }
  }
  return fw::Status::Ok;
}

fw::Status V4l2Camera::queueBuffer(uint32_t i) {
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.index = i;
  if (cfg_.io == IoMethod::Mmap) {
    b.memory = V4L2_MEMORY_MMAP;
  } else {
    b.memory = V4L2_MEMORY_USERPTR;
    b.m.userptr = reinterpret_cast<unsigned long>(user_[i]);
    b.length = static_cast<uint32_t>(kMaxBufferBytes);
  }
  const int r = io_.ioctl(fd_, VIDIOC_QBUF, &b);
  return r < 0 ? mapErrno(r, true) : fw::Status::Ok;
}

fw::Status V4l2Camera::streamOn() {
  for (uint32_t i = 0; i < nbuf_; ++i) FW_TRY(queueBuffer(i));
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  const int r = io_.ioctl(fd_, VIDIOC_STREAMON, &type);
  if (r < 0) return mapErrno(r, true);
  state_ = State::Streaming;
  last_frame_ns_ = clock_.nowNs();
  have_sequence_ = false;
  return fw::Status::Ok;
}

fw::Status V4l2Camera::startStream() {
  if (state_ == State::Streaming) return fw::Status::Ok;
  if (state_ == State::Gone) {
    want_stream_ = true;
    return fw::Status::Disconnected;
  }
  if (state_ != State::Open) return fw::Status::NotReady;
  const fw::Status s = streamOn();
  if (s == fw::Status::Disconnected) lose();
  if (s == fw::Status::Ok) want_stream_ = true;
  return s;
}

void V4l2Camera::stopStream() {
  want_stream_ = false;
  if (state_ != State::Streaming) return;
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  (void)io_.ioctl(fd_, VIDIOC_STREAMOFF, &type);  // dequeues every buffer; an error leaves nothing to undo
  state_ = State::Open;
}

void V4l2Camera::releaseBuffers() {
  for (uint32_t i = 0; i < kMaxBuffers; ++i) {
    if (mapped_[i]) io_.munmap(mapped_[i], mapped_len_[i]);
    mapped_[i] = nullptr;
    mapped_len_[i] = 0;
  }
  nbuf_ = 0;
}

void V4l2Camera::closeFd() {
  releaseBuffers();
  if (fd_ >= 0) io_.close(fd_);
  fd_ = -1;
}

void V4l2Camera::close() {
  stopStream();
  closeFd();
  state_ = State::Closed;
}

void V4l2Camera::lose() {
  ++counters_.disconnects;
  closeFd();
  if (state_ == State::Streaming) want_stream_ = true;
  state_ = State::Gone;
  backoff_ns_ = cfg_.backoff_min_ns;
  next_retry_ns_ = clock_.nowNs() + backoff_ns_;
}

fw::Status V4l2Camera::restartStream() {
  ++counters_.watchdog_restarts;
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  int r = io_.ioctl(fd_, VIDIOC_STREAMOFF, &type);
  if (r == -ENODEV) {
    lose();
    return fw::Status::Disconnected;
  }
  state_ = State::Open;
  const fw::Status s = streamOn();
  if (s == fw::Status::Disconnected) lose();
  return s;
}

fw::Status V4l2Camera::waitFrame(hal::VideoFrame& out, int64_t timeout_ns) {
  if (state_ == State::Gone) {
    const int64_t now = clock_.nowNs();
    if (now < next_retry_ns_) return fw::Status::Disconnected;
    fw::Status s = openDevice();
    if (s == fw::Status::Ok) {
      state_ = State::Open;
      if (want_stream_) s = streamOn();
    }
    if (s != fw::Status::Ok) {
      closeFd();
      state_ = State::Gone;
      ++counters_.reconnect_failures;
      backoff_ns_ = std::min(backoff_ns_ * 2, cfg_.backoff_max_ns);
      next_retry_ns_ = now + backoff_ns_;
      return fw::Status::Disconnected;
    }
    ++counters_.reconnects;
    backoff_ns_ = cfg_.backoff_min_ns;
  }
  if (state_ != State::Streaming) return fw::Status::NotReady;

  const int timeout_ms = static_cast<int>(std::clamp<int64_t>((timeout_ns + 999'999) / 1'000'000, 0, 10'000));
  const int pr = io_.pollReadable(fd_, timeout_ms);
  auto noFrame = [this]() {
    ++counters_.timeouts;
    if (clock_.nowNs() - last_frame_ns_ > cfg_.watchdog_ns) {
      const fw::Status s = restartStream();
      if (s == fw::Status::Disconnected) return s;
    }
    return fw::Status::Timeout;
  };
  if (pr < 0) {
    const fw::Status s = mapErrno(pr, true);
    if (s == fw::Status::Disconnected) {
      lose();
      return s;
    }
    return fw::Status::IoError;
  }
  if (pr == 0) return noFrame();

  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = cfg_.io == IoMethod::Mmap ? V4L2_MEMORY_MMAP : V4L2_MEMORY_USERPTR;
  const int r = io_.ioctl(fd_, VIDIOC_DQBUF, &b);
  if (r == -EAGAIN) return noFrame();
  if (r < 0) {
    const fw::Status s = mapErrno(r, r != -EIO);
    if (s == fw::Status::Disconnected) {
      lose();
      return s;
    }
    if (r == -EIO) ++counters_.bad_frames;  // a transient device error (signal loss); the next may work
    return fw::Status::IoError;
  }
  const int64_t now = clock_.nowNs();
  if (b.index >= nbuf_) {
    ++counters_.ioctl_errors;
    return fw::Status::IoError;
  }
  fw::Status result = fw::Status::Ok;
  const uint8_t* src = bufferData(b.index);
  if ((b.flags & V4L2_BUF_FLAG_ERROR) || b.bytesused < sizeimage_ || !src) {
    ++counters_.bad_frames;
    result = fw::Status::BadData;
  } else {
    const uint32_t w = info_.mode.width, h = info_.mode.height;
    out.width = w;
    out.height = h;
    if (fourcc_ == V4L2_PIX_FMT_YUYV) {
      out.source_format = hal::VideoPixelFormat::Yuyv;
      for (uint32_t y = 0; y < h; ++y) {
        const uint8_t* row = src + static_cast<size_t>(y) * bytesperline_;
        uint8_t* dst = out.luma.data() + static_cast<size_t>(y) * w;
        for (uint32_t x = 0; x < w; ++x) dst[x] = row[2 * x];
      }
    } else {
      out.source_format = hal::VideoPixelFormat::Grey8;
      for (uint32_t y = 0; y < h; ++y)
        std::memcpy(out.luma.data() + static_cast<size_t>(y) * w, src + static_cast<size_t>(y) * bytesperline_, w);
    }
    const int64_t ts = int64_t{b.timestamp.tv_sec} * 1'000'000'000 + int64_t{b.timestamp.tv_usec} * 1000;
    const bool mono = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC && ts > 0;
    if (!mono) ++counters_.non_monotonic_timestamps;
    out.timestamp_monotonic = mono ? 1 : 0;
    out.t_capture_ns = mono ? ts : now;
    out.t_dequeue_ns = now;
    if (have_sequence_ && b.sequence > last_sequence_ + 1) counters_.sequence_gaps += b.sequence - last_sequence_ - 1;
    out.sequence = b.sequence;
    last_sequence_ = b.sequence;
    have_sequence_ = true;
    last_frame_ns_ = now;
    ++counters_.frames;
  }
  const fw::Status q = queueBuffer(b.index);
  if (q == fw::Status::Disconnected) {
    lose();
    return result == fw::Status::Ok ? fw::Status::Ok : fw::Status::Disconnected;
  }
  return result;
}

}  // namespace drv::v4l2
