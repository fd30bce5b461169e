// An emulated V4L2 webcam at /dev/video0 for the driver tests: umockdev (libumockdev) forwards the
// driver's open/ioctl on the device node to the handler below, which answers QUERYCAP, S_FMT, S_PARM,
// REQBUFS, QUERYBUF, QBUF, DQBUF, STREAMON and STREAMOFF like a UVC camera, with fault injection
// (unplug, ioctl errors, error-flagged and short buffers, a stalled stream).
//
// umockdev serves ioctl but not mmap or poll on its socket-backed node, so the driver's V4l2Io seam is
// given TestIo: real open/ioctl/close (intercepted by the preload library), mmap answered from buffers in
// this process (the handler writes the pixels there), and poll answered from the fake's state.
// USERPTR pixels travel through umockdev itself (the handler resolves the client's user pointer).
//
// For board-level tests the fake can also behave more like a real webcam: show a grey picture (e.g. a
// labelled face photo) instead of the pattern, stamp buffers with CLOCK_MONOTONIC at dequeue time, and
// pace its frames (TestIo::pollReadable waits for the next frame time, bounded by the poll timeout).
#pragma once

#include <time.h>

#include <linux/videodev2.h>
#include <umockdev.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include "drivers/v4l2/v4l2_io.hpp"

namespace v4l2test {

inline uint8_t patternLuma(uint32_t x, uint32_t y, uint32_t seq) {
  return static_cast<uint8_t>((x * 3 + y * 5 + seq * 7) & 0xFF);
}

struct FakeCamera {
  std::mutex m;
  // Device behaviour.
  bool unplugged = false;
  bool stalled = false;     // no frames arrive (DQBUF: EAGAIN; poll: timeout)
  bool grey_only = false;   // offers only GREY 320x240
  bool no_userptr = false;  // REQBUFS(USERPTR) -> EINVAL
  bool realtime_timestamps = false;
  uint32_t sequence_step = 1;  // >1: the device drops frames
  // Board tests (all off by default, so the driver tests see the pattern and their fixed timeline).
  const uint8_t* picture = nullptr;  // grey picture_w x picture_h (row-major), centred, cropped, grey 128 around
  uint32_t picture_w = 0, picture_h = 0;
  bool clock_timestamps = false;   // buffer timestamps = CLOCK_MONOTONIC at dequeue (as uvcvideo does)
  int64_t frame_interval_ns = 0;   // >0: frames become ready at this interval (poll waits for them)
  unsigned long fail_request = 0;  // the next such ioctl fails with fail_errno, fail_count times
  int fail_errno = 0;
  int fail_count = 0;
  int error_flag_next = 0;  // next N dequeued buffers carry V4L2_BUF_FLAG_ERROR
  int short_next = 0;       // next N dequeued buffers are short
  // State.
  uint32_t width = 0, height = 0, fourcc = 0, bytesperline = 0, sizeimage = 0;
  uint32_t memory = 0, nbuf = 0;
  bool streaming = false;
  struct Queued {
    uint32_t index;
    unsigned long userptr;
    uint32_t length;
  };
  std::deque<Queued> queued;
  uint32_t sequence = 0;
  int64_t t_ns = 1'000'000'000;
  uint32_t streamons = 0, streamoffs = 0, opens_seen = 0, dqbufs = 0;
  std::vector<uint8_t> mmap_bufs[4];
  std::atomic<uint64_t> ioctls{0};

  //! The luma the device shows at (x, y): the picture (centred) when one is set, else the pattern.
  uint8_t luma(uint32_t x, uint32_t y) const {
    if (!picture) return patternLuma(x, y, sequence);
    const int64_t px = int64_t{x} - (int64_t{width} - int64_t{picture_w}) / 2;
    const int64_t py = int64_t{y} - (int64_t{height} - int64_t{picture_h}) / 2;
    if (px < 0 || py < 0 || px >= picture_w || py >= picture_h) return 128;
    return picture[static_cast<size_t>(py) * picture_w + static_cast<size_t>(px)];
  }
  void fill(uint8_t* dst) const {
    for (uint32_t y = 0; y < height; ++y) {
      uint8_t* row = dst + static_cast<size_t>(y) * bytesperline;
      for (uint32_t x = 0; x < width; ++x) {
        if (fourcc == V4L2_PIX_FMT_YUYV) {
          row[2 * x] = luma(x, y);
          row[2 * x + 1] = 128;
        } else {
          row[x] = luma(x, y);
        }
      }
    }
  }
};

inline gboolean handleIoctl(UMockdevIoctlBase*, UMockdevIoctlClient* client, gpointer user) {
  auto* f = static_cast<FakeCamera*>(user);
  const unsigned long req = umockdev_ioctl_client_get_request(client);
  // The argument umockdev hands over is the client's pointer; resolve it to the _IOC_SIZE bytes it
  // points at (synced back to the client on completion).
  UMockdevIoctlData* ptr = umockdev_ioctl_client_get_arg(client);
  UMockdevIoctlData* arg = ptr && ptr->data_len >= static_cast<int>(sizeof(void*))
                               ? umockdev_ioctl_data_resolve(ptr, 0, _IOC_SIZE(req), nullptr)
                               : nullptr;
  std::lock_guard<std::mutex> lock(f->m);
  f->ioctls.fetch_add(1);
  auto done = [client](long res, int err) {
    umockdev_ioctl_client_complete(client, res, err);
    return TRUE;
  };
  if (!arg || arg->data_len < static_cast<int>(_IOC_SIZE(req))) return done(-1, EFAULT);
  if (f->unplugged) return done(-1, ENODEV);
  if (f->fail_count > 0 && req == f->fail_request) {
    --f->fail_count;
    return done(-1, f->fail_errno);
  }
  switch (req) {
    case VIDIOC_QUERYCAP: {
      auto* c = reinterpret_cast<v4l2_capability*>(arg->data);
      std::memset(c, 0, sizeof *c);
      std::strcpy(reinterpret_cast<char*>(c->driver), "uvcvideo");
      std::strcpy(reinterpret_cast<char*>(c->card), "Emulated Webcam");
      std::strcpy(reinterpret_cast<char*>(c->bus_info), "usb-0000:00:14.0-1");
      c->version = 0x060100;
      c->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
      return done(0, 0);
    }
    case VIDIOC_S_FMT: {
      auto* fm = reinterpret_cast<v4l2_format*>(arg->data);
      if (fm->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return done(-1, EINVAL);
      if (f->streaming || f->nbuf) return done(-1, EBUSY);
      uint32_t w = fm->fmt.pix.width, h = fm->fmt.pix.height, cc = fm->fmt.pix.pixelformat;
      if (cc != V4L2_PIX_FMT_YUYV && cc != V4L2_PIX_FMT_GREY) cc = V4L2_PIX_FMT_YUYV;
      if (f->grey_only) cc = V4L2_PIX_FMT_GREY, w = 320, h = 240;
      else if (!((w == 640 && h == 480) || (w == 320 && h == 240))) w = 640, h = 480;
      f->width = w, f->height = h, f->fourcc = cc;
      f->bytesperline = cc == V4L2_PIX_FMT_YUYV ? 2 * w : w;
      f->sizeimage = f->bytesperline * h;
      fm->fmt.pix.width = w, fm->fmt.pix.height = h, fm->fmt.pix.pixelformat = cc;
      fm->fmt.pix.bytesperline = f->bytesperline, fm->fmt.pix.sizeimage = f->sizeimage;
      fm->fmt.pix.field = V4L2_FIELD_NONE;
      return done(0, 0);
    }
    case VIDIOC_S_PARM: {
      auto* p = reinterpret_cast<v4l2_streamparm*>(arg->data);
      p->parm.capture.timeperframe.numerator = 1;
      p->parm.capture.timeperframe.denominator = 30;
      return done(0, 0);
    }
    case VIDIOC_REQBUFS: {
      auto* rb = reinterpret_cast<v4l2_requestbuffers*>(arg->data);
      if (rb->memory == V4L2_MEMORY_USERPTR && f->no_userptr) return done(-1, EINVAL);
      if (f->streaming) return done(-1, EBUSY);
      f->memory = rb->memory;
      f->nbuf = std::min<uint32_t>(rb->count, 4);
      rb->count = f->nbuf;
      f->queued.clear();
      if (rb->memory == V4L2_MEMORY_MMAP)
        for (uint32_t i = 0; i < f->nbuf; ++i) f->mmap_bufs[i].assign(f->sizeimage, 0);
      return done(0, 0);
    }
    case VIDIOC_QUERYBUF: {
      auto* b = reinterpret_cast<v4l2_buffer*>(arg->data);
      if (b->index >= f->nbuf || f->memory != V4L2_MEMORY_MMAP) return done(-1, EINVAL);
      b->length = f->sizeimage;
      b->m.offset = b->index * 0x100000u;
      return done(0, 0);
    }
    case VIDIOC_QBUF: {
      auto* b = reinterpret_cast<v4l2_buffer*>(arg->data);
      if (b->index >= f->nbuf || b->memory != f->memory) return done(-1, EINVAL);
      if (b->memory == V4L2_MEMORY_USERPTR && (b->m.userptr == 0 || b->length < f->sizeimage)) return done(-1, EINVAL);
      f->queued.push_back({b->index, b->m.userptr, b->length});
      return done(0, 0);
    }
    case VIDIOC_DQBUF: {
      auto* b = reinterpret_cast<v4l2_buffer*>(arg->data);
      if (!f->streaming || f->stalled || f->queued.empty()) return done(-1, EAGAIN);
      const FakeCamera::Queued q = f->queued.front();
      f->queued.pop_front();
      ++f->dqbufs;
      f->sequence += f->sequence_step;
      if (f->clock_timestamps) {
        timespec ts{};
        clock_gettime(CLOCK_MONOTONIC, &ts);
        f->t_ns = int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
      } else {
        f->t_ns += 33'333'333;
      }
      b->index = q.index;
      b->bytesused = f->sizeimage;
      b->flags = f->realtime_timestamps ? V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN : V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
      if (f->error_flag_next > 0) --f->error_flag_next, b->flags |= V4L2_BUF_FLAG_ERROR;
      if (f->short_next > 0) --f->short_next, b->bytesused = f->sizeimage / 2;
      b->sequence = f->sequence;
      b->timestamp.tv_sec = f->t_ns / 1'000'000'000;
      b->timestamp.tv_usec = (f->t_ns % 1'000'000'000) / 1000;
      b->field = V4L2_FIELD_NONE;
      if (f->memory == V4L2_MEMORY_USERPTR) {
        b->m.userptr = q.userptr;
        b->length = q.length;
        UMockdevIoctlData* px =
            umockdev_ioctl_data_resolve(arg, offsetof(v4l2_buffer, m.userptr), f->sizeimage, nullptr);
        if (!px) return done(-1, EFAULT);
        f->fill(px->data);
      } else {
        b->m.offset = q.index * 0x100000u;
        b->length = f->sizeimage;
        f->fill(f->mmap_bufs[q.index].data());
      }
      return done(0, 0);
    }
    case VIDIOC_STREAMON:
      if (f->nbuf == 0) return done(-1, EINVAL);
      f->streaming = true;
      ++f->streamons;
      return done(0, 0);
    case VIDIOC_STREAMOFF:
      f->streaming = false;
      f->queued.clear();
      ++f->streamoffs;
      return done(0, 0);
    default: return done(-1, ENOTTY);
  }
}

//! The driver's seam under umockdev: real open/ioctl/close, mmap and poll from the fake.
class TestIo final : public drv::v4l2::V4l2Io {
 public:
  explicit TestIo(FakeCamera& f) : f_(f) {}
  int open(const char* path, int flags) override { return sys_.open(path, flags); }
  void close(int fd) override {
    sys_.close(fd);
    // The last close of a V4L2 node stops streaming and frees its buffers (vb2_queue_release); the handler
    // does not see the close through umockdev, so the seam tells it.
    std::lock_guard<std::mutex> lock(f_.m);
    f_.streaming = false;
    f_.nbuf = 0;
    f_.queued.clear();
  }
  int ioctl(int fd, unsigned long request, void* arg) override { return sys_.ioctl(fd, request, arg); }
  int pollReadable(int, int timeout_ms) override {
    int64_t sleep_ns = 0;
    int ready = 1;
    {
      std::lock_guard<std::mutex> lock(f_.m);
      if (f_.unplugged) return 1;  // a gone device polls readable (POLLERR); DQBUF then says ENODEV
      if (f_.frame_interval_ns <= 0) return (f_.stalled || !f_.streaming) ? 0 : 1;
      // Paced, as a real device: poll waits for the next frame, or out its timeout when none comes.
      const int64_t now = monoNs(), timeout_ns = int64_t{timeout_ms} * 1'000'000;
      if (f_.stalled || !f_.streaming) {
        next_frame_ns_ = 0;
        sleep_ns = timeout_ns;
        ready = 0;
      } else {
        if (next_frame_ns_ == 0 || now - next_frame_ns_ > f_.frame_interval_ns) next_frame_ns_ = now;  // (re)start
        sleep_ns = std::max<int64_t>(next_frame_ns_ - now, 0);
        if (sleep_ns > timeout_ns) {
          sleep_ns = timeout_ns;  // the next frame is not due within the wait
          ready = 0;
        } else {
          next_frame_ns_ += f_.frame_interval_ns;
        }
      }
    }
    if (sleep_ns > 0) {
      const timespec ts{static_cast<time_t>(sleep_ns / 1'000'000'000), static_cast<long>(sleep_ns % 1'000'000'000)};
      nanosleep(&ts, nullptr);
    }
    return ready;
  }
  void* mmap(size_t length, int, off_t offset) override {
    std::lock_guard<std::mutex> lock(f_.m);
    const size_t i = static_cast<size_t>(offset) / 0x100000u;
    if (i >= 4 || f_.mmap_bufs[i].size() < length) return nullptr;
    ++maps;
    return f_.mmap_bufs[i].data();
  }
  void munmap(void*, size_t) override { ++unmaps; }
  int maps = 0, unmaps = 0;

 private:
  static int64_t monoNs() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
  }
  FakeCamera& f_;
  drv::v4l2::SystemIo sys_;
  int64_t next_frame_ns_ = 0;  // paced: when the next frame is ready (guarded by f_.m)
};

//! Creates (in = true) or removes the emulated node. Unplugged, every ioctl on an open fd fails with ENODEV
//! and a re-open with ENOENT; plugged back in, the device starts afresh (not streaming, no buffers), as a
//! re-enumerated UVC camera does. False when the node cannot be created.
inline bool plugEmulatedWebcam(const std::string& node, FakeCamera& fake, bool in) {
  if (in) {
    FILE* f = std::fopen(node.c_str(), "w");
    if (f == nullptr) return false;
    std::fclose(f);
  } else {
    std::remove(node.c_str());
  }
  std::lock_guard<std::mutex> lock(fake.m);
  fake.unplugged = !in;
  if (in) {
    fake.streaming = false;
    fake.nbuf = 0;
    fake.queued.clear();
  }
  return true;
}

//! The emulated webcam as the tests set it up: a video4linux device "video0" in the testbed, its node
//! /dev/video0 plugged in, and its ioctls routed to `fake`'s handler. Fills `syspath`, `handler` and
//! `node` (the node's path in the testbed; release syspath with g_free and handler with g_object_unref).
//! False with the reason in `why` when a step fails.
inline bool addEmulatedWebcam(UMockdevTestbed* tb, FakeCamera& fake, gchar** syspath, UMockdevIoctlBase** handler,
                              std::string* node, std::string* why) {
  *syspath = umockdev_testbed_add_device(tb, "video4linux", "video0", nullptr, "name", "Emulated Webcam", "dev", "81:0",
                                         nullptr, "DEVNAME", "/dev/video0", nullptr);
  if (*syspath == nullptr) return *why = "umockdev_testbed_add_device failed", false;
  *node = std::string(umockdev_testbed_get_root_dir(tb)) + "/dev/video0";
  if (!plugEmulatedWebcam(*node, fake, true)) return *why = "cannot create " + *node, false;
  *handler = umockdev_ioctl_base_new();
  g_signal_connect(*handler, "handle-ioctl", G_CALLBACK(handleIoctl), &fake);
  GError* err = nullptr;
  if (!umockdev_testbed_attach_ioctl(tb, "/dev/video0", *handler, &err))
    return *why = std::string("umockdev_testbed_attach_ioctl: ") + (err ? err->message : "failed"), false;
  return true;
}

//! addEmulatedWebcam() in a testbed of its own, all of it released by the destructor. Declare it after the
//! FakeCamera it serves and release whatever uses its node (a camera, a board) before it goes.
class EmulatedWebcam {
 public:
  EmulatedWebcam() = default;
  EmulatedWebcam(const EmulatedWebcam&) = delete;
  EmulatedWebcam& operator=(const EmulatedWebcam&) = delete;
  ~EmulatedWebcam() {
    if (handler_) g_object_unref(handler_);
    g_free(syspath_);
    if (tb_) g_object_unref(tb_);
  }
  //! False with the reason in `why` when a step fails.
  bool setUp(FakeCamera& fake, std::string* why) {
    tb_ = umockdev_testbed_new();
    if (tb_ == nullptr) return *why = "umockdev_testbed_new failed", false;
    return addEmulatedWebcam(tb_, fake, &syspath_, &handler_, &node_, why);
  }
  //! The node's path in the testbed.
  const std::string& node() const { return node_; }

 private:
  std::string node_;
  UMockdevTestbed* tb_ = nullptr;
  gchar* syspath_ = nullptr;
  UMockdevIoctlBase* handler_ = nullptr;
};

}  // namespace v4l2test
