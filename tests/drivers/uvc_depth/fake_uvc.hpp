// An emulated UVC depth camera for the driver tests: a USB device in a sysfs tree of the test's own (the
// driver's sysfs root is a parameter) with up to two video nodes, a depth node (Z16 modes, plus whatever
// else a test gives it) and an infrared node (GREY/Y16/Y8I), whose open/ioctl umockdev routes to the
// handler below: QUERYCAP, ENUM_FMT, ENUM_FRAMESIZES, ENUM_FRAMEINTERVALS, S_FMT, S_PARM, REQBUFS (MMAP),
// QUERYBUF, QBUF, DQBUF, STREAMON, STREAMOFF. Frames come from a list of Z16 images (cycled), with buffer
// timestamps on a 30 fps timeline shared by both nodes (frame i of each node has the same time), and
// faults: unplug (ENODEV on open descriptors, the nodes and sysfs entries disappear), a stalled stream,
// error-flagged and short buffers, sequence jumps.
//
// umockdev serves ioctl but not mmap or poll on its socket-backed node, so the driver's V4l2Io seam is
// given UvcTestIo: real open/ioctl/close through the preload library, mmap answered from buffers in this
// process (the handler writes the pixels there), poll answered from the fake's state.
#pragma once

#include <ftw.h>
#include <time.h>
#include <linux/videodev2.h>
#include <sys/stat.h>
#include <umockdev.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "drivers/v4l2/v4l2_io.hpp"

namespace uvctest {

inline constexpr int kSlots = 4;  // /dev/video0..3 exist in the testbed; roles say which is what

struct FakeMode {
  uint32_t fourcc, width, height;
  std::vector<uint32_t> fps;
};

struct FakeNode {
  std::vector<FakeMode> modes;
  std::string card = "Intel(R) RealSense(TM) 305";
  // State.
  uint32_t width = 0, height = 0, fourcc = 0, bytesperline = 0, sizeimage = 0, fps = 30, nbuf = 0;
  bool streaming = false;
  std::deque<uint32_t> queued;
  uint32_t sequence = 0;  // of the last dequeued buffer (the first is 0, as uvcvideo counts)
  uint64_t produced = 0;  // frames produced since STREAMON
  std::vector<uint8_t> bufs[4];
  uint32_t streamons = 0, streamoffs = 0;
  int64_t t_on_ns = 0;  // real_time: CLOCK_MONOTONIC at STREAMON
};

struct FakeUvcCamera {
  std::mutex m;
  FakeNode node[2];                   // 0: depth, 1: infrared
  int role[kSlots] = {0, 1, -1, -1};  // slot (videoN) -> node, -1: no such node
  bool unplugged = false;
  bool stalled = false;
  uint32_t sequence_step = 1;
  int error_flag_next = 0, short_next = 0;  // depth node
  int64_t t0_ns = 5'000'000'000;
  std::vector<std::vector<uint16_t>> depth_frames;  // Z16 images of the current mode's size, cycled
  uint64_t depth_dequeued = 0;
  //! Board tests: frames become ready at the mode's rate from STREAMON, stamped with CLOCK_MONOTONIC, as a
  //! real camera's (the driver tests keep the manual timeline above).
  bool real_time = false;
  static int64_t monoNs() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
  }
  uint64_t ioctls = 0;

  //! Whether node n has a frame to dequeue. The infrared stream is synchronised with the depth stream, as
  //! on a RealSense camera: infrared frame i exists once depth frame i does (or is being exposed).
  bool ready(int n) const {
    const FakeNode& f = node[n];
    if (!f.streaming || stalled || f.queued.empty()) return false;
    if (real_time && monoNs() < f.t_on_ns + static_cast<int64_t>(f.produced) * (1'000'000'000 / f.fps)) return false;
    if (n == 1 && node[0].streaming && f.produced > node[0].produced) return false;
    return true;
  }

  //! Infrared value of pixel (u, v) in frame i (8-bit range; Y16 shifts it up by 8).
  static uint16_t irValue(uint32_t u, uint32_t v, uint64_t i) {
    return static_cast<uint16_t>((u * 3 + v * 5 + i * 7) & 0xff);
  }

  //! Z16 count of pixel k in depth frame i (0 past the image).
  uint16_t depthValue(size_t k, uint64_t i) const {
    if (depth_frames.empty()) return 0;
    const auto& img = depth_frames[i % depth_frames.size()];
    return k < img.size() ? img[k] : 0;
  }
  //! INZI's infrared value of pixel (u, v) in frame i: 10 bits.
  static uint16_t irValue10(uint32_t u, uint32_t v, uint64_t i) {
    return static_cast<uint16_t>((irValue(u, v, i) << 2) | ((u + v) & 3));
  }

  void fill(int n, uint8_t* dst, uint64_t i) {
    FakeNode& f = node[n];
    if (f.fourcc == V4L2_PIX_FMT_INZI) {  // the infrared plane, then the depth plane
      const size_t plane = size_t{f.bytesperline} * f.height;
      for (uint32_t v = 0; v < f.height; ++v)
        for (uint32_t u = 0; u < f.width; ++u) {
          const uint16_t a = irValue10(u, v, i), z = depthValue(size_t{v} * f.width + u, i);
          std::memcpy(dst + size_t{v} * f.bytesperline + 2 * u, &a, 2);
          std::memcpy(dst + plane + size_t{v} * f.bytesperline + 2 * u, &z, 2);
        }
      return;
    }
    for (uint32_t v = 0; v < f.height; ++v) {
      uint8_t* row = dst + size_t{v} * f.bytesperline;
      for (uint32_t u = 0; u < f.width; ++u) {
        if (f.fourcc == V4L2_PIX_FMT_Z16) {
          const uint16_t z = depthValue(size_t{v} * f.width + u, i);
          std::memcpy(row + 2 * u, &z, 2);
        } else if (f.fourcc == V4L2_PIX_FMT_Y16) {
          const uint16_t a = static_cast<uint16_t>(irValue(u, v, i) << 8);
          std::memcpy(row + 2 * u, &a, 2);
        } else if (f.fourcc == V4L2_PIX_FMT_Y8I) {
          row[2 * u] = static_cast<uint8_t>(irValue(u, v, i));       // left imager
          row[2 * u + 1] = static_cast<uint8_t>(~irValue(u, v, i));  // right imager: another value
        } else {
          row[u] = static_cast<uint8_t>(irValue(u, v, i));
        }
      }
    }
  }
};

//! RealSense SR305-like modes: Z16 640x480 and 320x240 at 30/60 fps, and 160x120 at 30 (and, with
//! `others`, a YUYV and an INVI-like mode beside it); infrared GREY/Y16 at the same sizes.
inline void sr305Modes(FakeUvcCamera& c) {
  c.node[0].modes = {
      {V4L2_PIX_FMT_Z16, 640, 480, {60, 30}},
      {V4L2_PIX_FMT_Z16, 320, 240, {60, 30}},
      {V4L2_PIX_FMT_Z16, 200, 200, {30}    },
      {V4L2_PIX_FMT_Z16, 160, 120, {30}    }
  };
  c.node[1].modes = {
      {V4L2_PIX_FMT_GREY, 640, 480, {60, 30}},
      {V4L2_PIX_FMT_GREY, 320, 240, {60, 30}},
      {V4L2_PIX_FMT_GREY, 200, 200, {30}    },
      {V4L2_PIX_FMT_GREY, 160, 120, {30}    },
      {V4L2_PIX_FMT_Y16,  640, 480, {30}    }
  };
  c.node[1].card = "Intel(R) RealSense(TM) 305 IR";
}

struct HandlerCtx {
  FakeUvcCamera* cam;
  int slot;
};

inline gboolean handleUvcIoctl(UMockdevIoctlBase*, UMockdevIoctlClient* client, gpointer user) {
  auto* ctx = static_cast<HandlerCtx*>(user);
  FakeUvcCamera* c = ctx->cam;
  const unsigned long req = umockdev_ioctl_client_get_request(client);
  UMockdevIoctlData* ptr = umockdev_ioctl_client_get_arg(client);
  UMockdevIoctlData* arg = ptr && ptr->data_len >= static_cast<int>(sizeof(void*))
                               ? umockdev_ioctl_data_resolve(ptr, 0, _IOC_SIZE(req), nullptr)
                               : nullptr;
  std::lock_guard<std::mutex> lock(c->m);
  ++c->ioctls;
  auto done = [client](long res, int err) {
    umockdev_ioctl_client_complete(client, res, err);
    return TRUE;
  };
  if (!arg || arg->data_len < static_cast<int>(_IOC_SIZE(req))) return done(-1, EFAULT);
  const int n = c->role[ctx->slot];
  if (c->unplugged || n < 0) return done(-1, ENODEV);
  FakeNode& f = c->node[n];
  switch (req) {
    case VIDIOC_QUERYCAP: {
      auto* q = reinterpret_cast<v4l2_capability*>(arg->data);
      std::memset(q, 0, sizeof *q);
      std::strcpy(reinterpret_cast<char*>(q->driver), "uvcvideo");
      std::snprintf(reinterpret_cast<char*>(q->card), sizeof q->card, "%s", f.card.c_str());
      std::strcpy(reinterpret_cast<char*>(q->bus_info), "usb-0000:00:14.0-2");
      q->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      q->capabilities = q->device_caps | V4L2_CAP_DEVICE_CAPS;
      return done(0, 0);
    }
    case VIDIOC_ENUM_FMT: {
      auto* d = reinterpret_cast<v4l2_fmtdesc*>(arg->data);
      std::vector<uint32_t> fmts;
      for (const FakeMode& m : f.modes)
        if (std::find(fmts.begin(), fmts.end(), m.fourcc) == fmts.end()) fmts.push_back(m.fourcc);
      if (d->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || d->index >= fmts.size()) return done(-1, EINVAL);
      d->pixelformat = fmts[d->index];
      return done(0, 0);
    }
    case VIDIOC_ENUM_FRAMESIZES: {
      auto* s = reinterpret_cast<v4l2_frmsizeenum*>(arg->data);
      uint32_t k = 0;
      for (const FakeMode& m : f.modes) {
        if (m.fourcc != s->pixel_format) continue;
        if (k++ == s->index) {
          s->type = V4L2_FRMSIZE_TYPE_DISCRETE;
          s->discrete.width = m.width;
          s->discrete.height = m.height;
          return done(0, 0);
        }
      }
      return done(-1, EINVAL);
    }
    case VIDIOC_ENUM_FRAMEINTERVALS: {
      auto* iv = reinterpret_cast<v4l2_frmivalenum*>(arg->data);
      for (const FakeMode& m : f.modes) {
        if (m.fourcc != iv->pixel_format || m.width != iv->width || m.height != iv->height) continue;
        if (iv->index >= m.fps.size()) return done(-1, EINVAL);
        iv->type = V4L2_FRMIVAL_TYPE_DISCRETE;
        iv->discrete.numerator = 1;
        iv->discrete.denominator = m.fps[iv->index];
        return done(0, 0);
      }
      return done(-1, EINVAL);
    }
    case VIDIOC_S_FMT: {
      auto* fm = reinterpret_cast<v4l2_format*>(arg->data);
      if (fm->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return done(-1, EINVAL);
      if (f.streaming || f.nbuf) return done(-1, EBUSY);
      const FakeMode* pick = &f.modes[0];
      for (const FakeMode& m : f.modes)
        if (m.fourcc == fm->fmt.pix.pixelformat && m.width == fm->fmt.pix.width && m.height == fm->fmt.pix.height)
          pick = &m;
      f.width = pick->width, f.height = pick->height, f.fourcc = pick->fourcc;
      f.bytesperline = f.width * (f.fourcc == V4L2_PIX_FMT_GREY ? 1 : 2);
      // INZI: two planes of 16-bit cells (infrared, then depth), each of bytesperline x height.
      f.sizeimage = f.bytesperline * f.height * (f.fourcc == V4L2_PIX_FMT_INZI ? 2 : 1);
      fm->fmt.pix.width = f.width, fm->fmt.pix.height = f.height, fm->fmt.pix.pixelformat = f.fourcc;
      fm->fmt.pix.bytesperline = f.bytesperline, fm->fmt.pix.sizeimage = f.sizeimage;
      fm->fmt.pix.field = V4L2_FIELD_NONE;
      return done(0, 0);
    }
    case VIDIOC_S_PARM: {
      auto* p = reinterpret_cast<v4l2_streamparm*>(arg->data);
      const uint32_t want = p->parm.capture.timeperframe.numerator
                                ? p->parm.capture.timeperframe.denominator / p->parm.capture.timeperframe.numerator
                                : 30;
      f.fps = want == 60 ? 60 : 30;
      p->parm.capture.timeperframe.numerator = 1;
      p->parm.capture.timeperframe.denominator = f.fps;
      return done(0, 0);
    }
    case VIDIOC_REQBUFS: {
      auto* rb = reinterpret_cast<v4l2_requestbuffers*>(arg->data);
      if (rb->memory != V4L2_MEMORY_MMAP) return done(-1, EINVAL);
      if (f.streaming) return done(-1, EBUSY);
      f.nbuf = std::min<uint32_t>(rb->count, 4);
      rb->count = f.nbuf;
      f.queued.clear();
      for (uint32_t i = 0; i < f.nbuf; ++i) f.bufs[i].assign(f.sizeimage, 0);
      return done(0, 0);
    }
    case VIDIOC_QUERYBUF: {
      auto* b = reinterpret_cast<v4l2_buffer*>(arg->data);
      if (b->index >= f.nbuf) return done(-1, EINVAL);
      b->length = f.sizeimage;
      b->m.offset = b->index * 0x1000000u;
      return done(0, 0);
    }
    case VIDIOC_QBUF: {
      auto* b = reinterpret_cast<v4l2_buffer*>(arg->data);
      if (b->index >= f.nbuf || b->memory != V4L2_MEMORY_MMAP) return done(-1, EINVAL);
      for (uint32_t q : f.queued)
        if (q == b->index) return done(-1, EINVAL);
      f.queued.push_back(b->index);
      return done(0, 0);
    }
    case VIDIOC_DQBUF: {
      auto* b = reinterpret_cast<v4l2_buffer*>(arg->data);
      if (!c->ready(n)) return done(-1, EAGAIN);
      const uint32_t idx = f.queued.front();
      f.queued.pop_front();
      const uint64_t i = f.produced++;
      if (n == 0) {
        f.sequence = i == 0 ? 0 : f.sequence + c->sequence_step;
        ++c->depth_dequeued;
      } else {
        f.sequence = static_cast<uint32_t>(i);
      }
      const int64_t t = c->real_time ? f.t_on_ns + static_cast<int64_t>(i) * (1'000'000'000 / f.fps)
                                     : c->t0_ns + static_cast<int64_t>(i) * (1'000'000'000 / f.fps);
      c->fill(n, f.bufs[idx].data(), n == 0 ? f.sequence : i);
      b->index = idx;
      b->bytesused = f.sizeimage;
      b->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
      if (n == 0 && c->error_flag_next > 0) --c->error_flag_next, b->flags |= V4L2_BUF_FLAG_ERROR;
      // A short INZI buffer holds its infrared plane only (the depth plane is what is missing).
      else if (n == 0 && c->short_next > 0)
        --c->short_next, b->bytesused = f.fourcc == V4L2_PIX_FMT_INZI ? f.sizeimage / 2 : f.sizeimage / 3;
      b->sequence = f.sequence;
      b->timestamp.tv_sec = t / 1'000'000'000;
      b->timestamp.tv_usec = (t % 1'000'000'000) / 1000;
      b->field = V4L2_FIELD_NONE;
      b->m.offset = idx * 0x1000000u;
      b->length = f.sizeimage;
      return done(0, 0);
    }
    case VIDIOC_STREAMON:
      if (f.nbuf == 0) return done(-1, EINVAL);
      if (!f.streaming) f.produced = 0, f.sequence = 0, f.t_on_ns = FakeUvcCamera::monoNs();
      f.streaming = true;
      ++f.streamons;
      return done(0, 0);
    case VIDIOC_STREAMOFF:
      f.streaming = false;
      f.queued.clear();
      ++f.streamoffs;
      return done(0, 0);
    default: return done(-1, ENOTTY);
  }
}

//! The driver's seam under umockdev: real open/ioctl/close, mmap and poll from the fake.
class UvcTestIo final : public drv::v4l2::V4l2Io {
 public:
  explicit UvcTestIo(FakeUvcCamera& c) : c_(c) {}
  int open(const char* path, int flags) override {
    const int fd = sys_.open(path, flags);
    const char* v = std::strstr(path, "/video");
    if (fd >= 0 && v) {
      std::lock_guard<std::mutex> lock(c_.m);
      slot_[fd] = std::atoi(v + 6);
    }
    return fd;
  }
  void close(int fd) override {
    sys_.close(fd);
    // The last close of a node stops streaming and frees its buffers (vb2_queue_release); umockdev does
    // not pass the close on, so the seam tells the fake.
    std::lock_guard<std::mutex> lock(c_.m);
    FakeNode* f = nodeOf(fd);
    if (f) f->streaming = false, f->nbuf = 0, f->queued.clear();
    slot_.erase(fd);
  }
  int ioctl(int fd, unsigned long request, void* arg) override { return sys_.ioctl(fd, request, arg); }
  int pollReadable(int fd, int timeout_ms) override {
    const int64_t until = FakeUvcCamera::monoNs() + int64_t{timeout_ms} * 1'000'000;
    for (;;) {
      {
        std::lock_guard<std::mutex> lock(c_.m);
        if (c_.unplugged) return 1;  // a gone device polls readable (POLLERR); DQBUF then says ENODEV
        FakeNode* f = nodeOf(fd);
        if (!f) return 1;
        ++polls;
        const int n = f == &c_.node[0] ? 0 : 1;
        if (c_.ready(n)) return 1;
        if (!c_.real_time) return 0;  // the driver tests: an instant answer
      }
      // Real time: wait for the next frame, as poll(2) would, up to the timeout.
      if (FakeUvcCamera::monoNs() >= until) return 0;
      timespec ts{0, 1'000'000};
      nanosleep(&ts, nullptr);
    }
  }
  void* mmap(size_t length, int fd, off_t offset) override {
    std::lock_guard<std::mutex> lock(c_.m);
    FakeNode* f = nodeOf(fd);
    const size_t i = static_cast<size_t>(offset) / 0x1000000u;
    if (!f || i >= 4 || f->bufs[i].size() < length) return nullptr;
    ++maps;
    return f->bufs[i].data();
  }
  void munmap(void*, size_t) override { ++unmaps; }
  int maps = 0, unmaps = 0;
  uint64_t polls = 0;

 private:
  FakeNode* nodeOf(int fd) {
    auto it = slot_.find(fd);
    if (it == slot_.end() || it->second < 0 || it->second >= kSlots) return nullptr;
    const int n = c_.role[it->second];
    return n < 0 ? nullptr : &c_.node[n];
  }
  FakeUvcCamera& c_;
  drv::v4l2::SystemIo sys_;
  std::map<int, int> slot_;  // fd -> /dev/videoN
};

//! The emulated camera in a umockdev testbed plus a sysfs tree of its own under `sysfs_root`.
class EmulatedUvc {
 public:
  //! False (with why) when umockdev cannot set the testbed up.
  bool setUp(FakeUvcCamera& cam, std::string* why) {
    cam_ = &cam;
    tb_ = umockdev_testbed_new();
    if (!tb_) return *why = "umockdev_testbed_new failed", false;
    char tmpl[] = "/tmp/uvc-sysfs-XXXXXX";
    if (!mkdtemp(tmpl)) return *why = "mkdtemp failed", false;
    sysfs_ = tmpl;
    for (int s = 0; s < kSlots; ++s) {
      const std::string name = "video" + std::to_string(s);
      const std::string dev = "81:" + std::to_string(s);
      const std::string devname = "/dev/" + name;
      gchar* sp = umockdev_testbed_add_device(tb_, "video4linux", name.c_str(), nullptr, "name", "uvc", "dev",
                                              dev.c_str(), nullptr, "DEVNAME", devname.c_str(), nullptr);
      if (!sp) return *why = "umockdev_testbed_add_device failed", false;
      g_free(sp);
      ctx_[s] = {cam_, s};
      handler_[s] = umockdev_ioctl_base_new();
      g_signal_connect(handler_[s], "handle-ioctl", G_CALLBACK(handleUvcIoctl), &ctx_[s]);
      if (!touch(nodePath(s))) return *why = "cannot create " + nodePath(s), false;
      GError* err = nullptr;
      if (!umockdev_testbed_attach_ioctl(tb_, devname.c_str(), handler_[s], &err))
        return *why = std::string("umockdev_testbed_attach_ioctl: ") + (err ? err->message : "failed"), false;
    }
    return true;
  }
  ~EmulatedUvc() {
    for (auto* h : handler_)
      if (h) g_object_unref(h);
    if (tb_) g_object_unref(tb_);
    if (!sysfs_.empty()) removeTree(sysfs_);
  }
  const std::string& sysfsRoot() const { return sysfs_; }

  //! Lays out the USB device vid:pid (serial) at USB port `port` with the given nodes (slot -> role 0 depth /
  //! 1 infrared; -1: absent) in sysfs, and creates their device nodes.
  void plug(uint16_t vid, uint16_t pid, const char* serial, const char* port, const int (&roles)[kSlots]) {
    {
      std::lock_guard<std::mutex> lock(cam_->m);
      cam_->unplugged = false;
      for (int s = 0; s < kSlots; ++s) cam_->role[s] = roles[s];
      for (FakeNode& f : cam_->node) f.streaming = false, f.nbuf = 0, f.queued.clear();
    }
    const std::string usb = sysfs_ + "/devices/usb1/" + port;
    mkdirs(usb);
    writeFile(usb + "/idVendor", hex4(vid));
    writeFile(usb + "/idProduct", hex4(pid));
    if (serial) writeFile(usb + "/serial", serial);
    mkdirs(sysfs_ + "/class/video4linux");
    int iface = 0;
    for (int s = 0; s < kSlots; ++s) {
      if (roles[s] < 0) continue;
      const std::string intf = std::string(port) + ":1." + std::to_string(iface++);
      mkdirs(usb + "/" + intf);
      const std::string cls = sysfs_ + "/class/video4linux/video" + std::to_string(s);
      mkdirs(cls);
      (void)symlink(("../../../devices/usb1/" + std::string(port) + "/" + intf).c_str(), (cls + "/device").c_str());
      (void)touch(nodePath(s));
    }
  }
  //! Another USB device (not a match, or another camera) with one node in `slot`.
  void plugOther(uint16_t vid, uint16_t pid, const char* serial, const char* port, int slot) {
    const std::string usb = sysfs_ + "/devices/usb1/" + port;
    mkdirs(usb + "/" + port + ":1.0");
    writeFile(usb + "/idVendor", hex4(vid));
    writeFile(usb + "/idProduct", hex4(pid));
    if (serial) writeFile(usb + "/serial", serial);
    const std::string cls = sysfs_ + "/class/video4linux/video" + std::to_string(slot);
    mkdirs(cls);
    (void)symlink(("../../../devices/usb1/" + std::string(port) + "/" + port + ":1.0").c_str(),
                  (cls + "/device").c_str());
  }
  //! Pulls the camera out: open descriptors fail with ENODEV, nodes and sysfs entries are gone.
  void unplug() {
    {
      std::lock_guard<std::mutex> lock(cam_->m);
      cam_->unplugged = true;
    }
    removeTree(sysfs_ + "/class");
    removeTree(sysfs_ + "/devices");
    for (int s = 0; s < kSlots; ++s) std::remove(nodePath(s).c_str());
  }

 private:
  // Removes the test's own sysfs tree (depth first; links are removed, not followed).
  static void removeTree(const std::string& p) {
    (void)nftw(
        p.c_str(), [](const char* f, const struct stat*, int, struct FTW*) { return ::remove(f) == 0 ? 0 : 0; }, 16,
        FTW_DEPTH | FTW_PHYS);
  }
  std::string nodePath(int s) const {
    return std::string(umockdev_testbed_get_root_dir(tb_)) + "/dev/video" + std::to_string(s);
  }
  static bool touch(const std::string& p) {
    FILE* f = std::fopen(p.c_str(), "a");
    if (!f) return false;
    std::fclose(f);
    return true;
  }
  static void mkdirs(const std::string& p) {
    for (size_t i = 1; i <= p.size(); ++i)
      if (i == p.size() || p[i] == '/') (void)mkdir(p.substr(0, i).c_str(), 0755);
  }
  static void writeFile(const std::string& p, const std::string& s) {
    FILE* f = std::fopen(p.c_str(), "w");
    if (!f) return;
    std::fprintf(f, "%s\n", s.c_str());
    std::fclose(f);
  }
  static std::string hex4(uint16_t v) {
    char b[8];
    std::snprintf(b, sizeof b, "%04x", v);
    return b;
  }
  FakeUvcCamera* cam_ = nullptr;
  UMockdevTestbed* tb_ = nullptr;
  UMockdevIoctlBase* handler_[kSlots] = {};
  HandlerCtx ctx_[kSlots] = {};
  std::string sysfs_;
};

}  // namespace uvctest
