// backreach-uvc-gadget: a UVC depth camera as a real USB device, for the virtual kiosk. It drives gadgetfs
// (the kernel's user-mode gadget API, which takes a whole configuration with the class-specific UVC
// descriptors; FunctionFS refuses those) on a dummy_hcd UDC, so that the guest's own uvcvideo driver binds
// to it and makes the V4L2 capture node the firmware's UVC depth driver (drivers/uvc_depth) opens, found in
// sysfs by its USB ids like a RealSense camera on a real port.
//
//   backreach-uvc-gadget GADGETFS_DIR FRAME.pgm... [--ready FILE]
//     GADGETFS_DIR  where gadgetfs is mounted (its ep0 file, named after the UDC, is opened and written)
//     FRAME.pgm     depth frames, all of one size: 16-bit binary PGM (P5, maxval 65535, big-endian), in
//                   millimetres, 0 = no depth (the shared SR305 recordings); streamed in a loop
//     --ready       a file created once the device is bound to the UDC (the host can see it from then on)
//
// The device: USB 2.0, 1209:b7c1, one configuration with a video interface collection: a VideoControl
// interface (camera terminal -> output terminal, no controls, no status endpoint) and a VideoStreaming
// interface with one bulk IN endpoint (0x81) and one uncompressed format, the SR300/SR305's INVZ GUID that
// uvcvideo maps to V4L2's Z16, in the SR305's unit of 1/8 mm, one frame size at 30 fps. The probe and commit
// controls (UVC 1.0, 26 bytes) are answered; a commit starts the stream (and restarts it at a frame
// boundary), SET_INTERFACE 0, a new configuration or a disconnect stop it. Each frame is sent as payloads of
// at most dwMaxPayloadTransferSize bytes, each with a 2-byte payload header (FID toggled per frame, EOF on
// the last), so that uvcvideo's bulk decoder sees the payload boundaries at URB ends. Prints one line per
// event (the journal) and a count every 100 frames.
#include <linux/usb/ch9.h>
#include <linux/usb/gadgetfs.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <dirent.h>
#include <fcntl.h>
#include <memory>
#include <mutex>
#include <pthread.h>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

namespace {

constexpr uint16_t kVid = 0x1209, kPid = 0xb7c1;  // pid.codes test ids (the ToF module is 1209:b7c0)
constexpr uint32_t kInterval100ns = 333333;       // 30 fps
constexpr uint32_t kMaxPayload = 16384;           // dwMaxPayloadTransferSize: 32 packets of 512, one URB
constexpr uint8_t kEpIn = 0x81;
constexpr uint8_t kVcIntf = 0, kVsIntf = 1;
constexpr size_t kProbeSize = 26;  // UVC 1.0 probe/commit control
const char* const kStrings[] = {"backreach", "backreach depth camera (virtual kiosk)", "BRD-GADGET-0001"};

// UVC 1.0 class codes (USB Device Class Definition for Video Devices, appendix A).
enum : uint8_t {
  kCsInterface = 0x24,
  kScVideoControl = 0x01,
  kScVideoStreaming = 0x02,
  kScCollection = 0x03,
  kVcHeader = 0x01,
  kVcInputTerminal = 0x02,
  kVcOutputTerminal = 0x03,
  kVsInputHeader = 0x01,
  kVsFormatUncompressed = 0x04,
  kVsFrameUncompressed = 0x05,
  kSetCur = 0x01,
  kGetCur = 0x81,
  kGetMin = 0x82,
  kGetMax = 0x83,
  kGetRes = 0x84,
  kGetLen = 0x85,
  kGetInfo = 0x86,
  kGetDef = 0x87,
  kVsProbe = 0x01,
  kVsCommit = 0x02,
  kVcErrorCode = 0x02,
};
// The SR300/SR305's depth GUID ("INVZ"), which uvcvideo reports as V4L2_PIX_FMT_Z16.
constexpr uint8_t kGuidInvz[16] = {'I', 'N', 'V', 'Z', 0x90, 0x2d, 0x58, 0x4a,
                                   0x92, 0x0b, 0x77, 0x3f, 0x1f, 0x2c, 0x55, 0x6b};

struct Bytes {
  std::vector<uint8_t> b;
  void u8(uint32_t v) { b.push_back(static_cast<uint8_t>(v)); }
  void u16(uint32_t v) { u8(v & 0xff), u8((v >> 8) & 0xff); }
  void u32(uint32_t v) { u16(v & 0xffff), u16(v >> 16); }
  void put(const uint8_t* p, size_t n) { b.insert(b.end(), p, p + n); }
  void set16(size_t at, uint32_t v) { b[at] = v & 0xff, b[at + 1] = (v >> 8) & 0xff; }
};

// The whole configuration at one speed (bulk packets of 64 bytes at full speed, 512 at high speed).
std::vector<uint8_t> configuration(bool high_speed, uint16_t w, uint16_t h) {
  Bytes c;
  c.u8(9), c.u8(USB_DT_CONFIG), c.u16(0), c.u8(2), c.u8(1), c.u8(0), c.u8(USB_CONFIG_ATT_ONE), c.u8(100);
  // Interface association: the two video interfaces are one function.
  c.u8(8), c.u8(USB_DT_INTERFACE_ASSOCIATION), c.u8(kVcIntf), c.u8(2), c.u8(USB_CLASS_VIDEO), c.u8(kScCollection),
      c.u8(0), c.u8(0);
  // VideoControl: header, camera terminal (1), output terminal (2) fed by it.
  c.u8(9), c.u8(USB_DT_INTERFACE), c.u8(kVcIntf), c.u8(0), c.u8(0), c.u8(USB_CLASS_VIDEO), c.u8(kScVideoControl),
      c.u8(0), c.u8(0);
  const size_t vc = c.b.size();
  c.u8(13), c.u8(kCsInterface), c.u8(kVcHeader), c.u16(0x0100), c.u16(0), c.u32(48000000), c.u8(1), c.u8(kVsIntf);
  c.u8(18), c.u8(kCsInterface), c.u8(kVcInputTerminal), c.u8(1), c.u16(0x0201), c.u8(0), c.u8(0), c.u16(0),
      c.u16(0), c.u16(0), c.u8(3), c.u8(0), c.u8(0), c.u8(0);
  c.u8(9), c.u8(kCsInterface), c.u8(kVcOutputTerminal), c.u8(2), c.u16(0x0101), c.u8(0), c.u8(1), c.u8(0);
  c.set16(vc + 5, static_cast<uint32_t>(c.b.size() - vc));
  // VideoStreaming: alternate setting 0 carries the bulk endpoint; input header, format, frame.
  c.u8(9), c.u8(USB_DT_INTERFACE), c.u8(kVsIntf), c.u8(0), c.u8(1), c.u8(USB_CLASS_VIDEO), c.u8(kScVideoStreaming),
      c.u8(0), c.u8(0);
  const size_t vs = c.b.size();
  c.u8(14), c.u8(kCsInterface), c.u8(kVsInputHeader), c.u8(1), c.u16(0), c.u8(kEpIn), c.u8(0), c.u8(2), c.u8(0),
      c.u8(0), c.u8(0), c.u8(1), c.u8(0);
  c.u8(27), c.u8(kCsInterface), c.u8(kVsFormatUncompressed), c.u8(1), c.u8(1);
  c.put(kGuidInvz, sizeof kGuidInvz);
  c.u8(16), c.u8(1), c.u8(0), c.u8(0), c.u8(0), c.u8(0);
  const uint32_t frame_bytes = uint32_t{w} * h * 2, bits = frame_bytes * 8 * 30;
  c.u8(30), c.u8(kCsInterface), c.u8(kVsFrameUncompressed), c.u8(1), c.u8(0), c.u16(w), c.u16(h), c.u32(bits),
      c.u32(bits), c.u32(frame_bytes), c.u32(kInterval100ns), c.u8(1), c.u32(kInterval100ns);
  c.set16(vs + 4, static_cast<uint32_t>(c.b.size() - vs));
  c.u8(7), c.u8(USB_DT_ENDPOINT), c.u8(kEpIn), c.u8(USB_ENDPOINT_XFER_BULK), c.u16(high_speed ? 512 : 64), c.u8(0);
  c.set16(2, static_cast<uint32_t>(c.b.size()));
  return c.b;
}

std::vector<uint8_t> deviceDescriptor() {
  Bytes d;
  // Miscellaneous class, common class, interface association: the device has an IAD.
  d.u8(18), d.u8(USB_DT_DEVICE), d.u16(0x0200), d.u8(USB_CLASS_MISC), d.u8(0x02), d.u8(0x01), d.u8(64);
  d.u16(kVid), d.u16(kPid), d.u16(0x0100), d.u8(1), d.u8(2), d.u8(3), d.u8(1);
  return d.b;
}

// A 16-bit binary PGM in millimetres -> Z16 in 1/8 mm, little-endian. Empty on any error (said on stderr).
std::vector<uint8_t> loadPgm(const char* path, uint16_t* w, uint16_t* h) {
  FILE* f = std::fopen(path, "rb");
  if (!f) return std::fprintf(stderr, "uvc-gadget: %s: %s\n", path, std::strerror(errno)), std::vector<uint8_t>{};
  unsigned fw = 0, fh = 0, maxval = 0;
  const int n = std::fscanf(f, "P5 %u %u %u", &fw, &fh, &maxval);
  std::fgetc(f);  // the single whitespace after maxval
  std::vector<uint8_t> out;
  if (n != 3 || maxval != 65535 || fw == 0 || fh == 0 || fw > 4096 || fh > 4096 || (*w && (fw != *w || fh != *h))) {
    std::fprintf(stderr, "uvc-gadget: %s: not a 16-bit P5 PGM of the first frame's size\n", path);
  } else {
    std::vector<uint8_t> be(size_t{fw} * fh * 2);
    if (std::fread(be.data(), 1, be.size(), f) != be.size()) {
      std::fprintf(stderr, "uvc-gadget: %s: short file\n", path);
    } else {
      out.resize(be.size());
      for (size_t i = 0; i < be.size(); i += 2) {
        const uint32_t mm = (uint32_t{be[i]} << 8) | be[i + 1];
        const uint32_t eighths = mm * 8 > 65535 ? 0 : mm * 8;  // out of the unit's range: no depth
        out[i] = eighths & 0xff, out[i + 1] = static_cast<uint8_t>(eighths >> 8);
      }
      *w = static_cast<uint16_t>(fw), *h = static_cast<uint16_t>(fh);
    }
  }
  std::fclose(f);
  return out;
}

void onSignal(int) {}  // SIGUSR1 only interrupts a blocked write(): the frame in progress is abandoned

struct Device {
  int ep0 = -1, ep1 = -1;
  std::string dir;
  uint16_t width = 0, height = 0;
  std::vector<std::vector<uint8_t>> frames;
  uint8_t probe[kProbeSize] = {};
  std::mutex mutex;  // guards streaming, generation, ep1's configuration
  std::condition_variable wake;
  bool streaming = false;
  uint32_t generation = 0;
  std::atomic<bool> quit{false};
  pthread_t streamer{};
};

// The probe/commit values this device accepts: its one format, frame and interval, whatever was asked.
void normalise(Device& d, uint8_t* p) {
  std::memset(p, 0, kProbeSize);
  Bytes b;
  b.u16(1), b.u8(1), b.u8(1), b.u32(kInterval100ns), b.u16(0), b.u16(0), b.u16(0), b.u16(0), b.u16(0);
  b.u32(uint32_t{d.width} * d.height * 2), b.u32(kMaxPayload);
  std::memcpy(p, b.b.data(), kProbeSize);
}

void stopStream(Device& d, const char* why) {
  bool was = false;
  {
    std::lock_guard<std::mutex> lock(d.mutex);
    was = d.streaming;
    d.streaming = false;
    ++d.generation;
  }
  if (was) std::printf("uvc-gadget: stream stopped (%s)\n", why);
  pthread_kill(d.streamer, SIGUSR1);
}

void startStream(Device& d) {
  {
    std::lock_guard<std::mutex> lock(d.mutex);
    d.streaming = true;
    ++d.generation;
  }
  pthread_kill(d.streamer, SIGUSR1);  // a write still blocked from an earlier stream is abandoned
  d.wake.notify_all();
  std::printf("uvc-gadget: stream started (commit)\n");
}

// The payload sizes of one frame: full payloads, and a last one that is not a multiple of the packet size
// (uvcvideo ends a payload at a short packet or a full URB; there is no zero-length packet).
std::vector<size_t> payloadSizes(size_t frame_bytes) {
  std::vector<size_t> sizes;
  const size_t data_max = kMaxPayload - 2;
  size_t left = frame_bytes;
  while (left > 0) {
    size_t k = left < data_max ? left : data_max;
    if (k == left && (k + 2) % 512 == 0 && !sizes.empty()) {  // move one byte to the payload before
      sizes.back() -= 1;
      k += 1;
    }
    sizes.push_back(k);
    left -= k;
  }
  if ((sizes.back() + 2) % 512 == 0) sizes.back() -= 1, sizes.push_back(1);  // a one-payload frame
  return sizes;
}

void streamLoop(Device& d) {
  const size_t frame_bytes = d.frames[0].size();
  const std::vector<size_t> sizes = payloadSizes(frame_bytes);
  std::vector<uint8_t> buf(kMaxPayload);
  uint8_t fid = 0;
  uint64_t sent = 0;
  size_t index = 0;
  auto next = std::chrono::steady_clock::now();
  while (!d.quit.load()) {
    uint32_t gen = 0;
    int fd = -1;
    {
      std::unique_lock<std::mutex> lock(d.mutex);
      d.wake.wait_for(lock, std::chrono::milliseconds(200), [&] { return d.quit.load() || (d.streaming && d.ep1 >= 0); });
      if (!d.streaming || d.ep1 < 0) continue;
      gen = d.generation;
      fd = d.ep1;
    }
    const uint8_t* src = d.frames[index].data();
    bool whole = true;
    for (size_t i = 0, off = 0; i < sizes.size() && whole; off += sizes[i], ++i) {
      {
        std::lock_guard<std::mutex> lock(d.mutex);
        if (!d.streaming || d.generation != gen) whole = false;
      }
      if (!whole) break;
      buf[0] = 2;
      buf[1] = static_cast<uint8_t>(0x80 | fid | (i + 1 == sizes.size() ? 0x02 : 0));  // EOH, FID, EOF
      std::memcpy(buf.data() + 2, src + off, sizes[i]);
      const ssize_t w = write(fd, buf.data(), sizes[i] + 2);
      if (w != static_cast<ssize_t>(sizes[i] + 2)) whole = false;
    }
    fid ^= 1;  // a frame cut short is also a frame: the next one has the other FID
    if (!whole) continue;
    index = (index + 1) % d.frames.size();
    if (++sent % 100 == 0) std::printf("uvc-gadget: %llu frames sent\n", static_cast<unsigned long long>(sent));
    next += std::chrono::microseconds(kInterval100ns / 10);
    const auto now = std::chrono::steady_clock::now();
    if (next < now) next = now;  // slower than 30 fps (an emulated machine): no catching up
    std::this_thread::sleep_until(next);
  }
}

// SET_CONFIGURATION 1: (re)configure the bulk endpoint's file; 0: release it.
bool configureEndpoint(Device& d, bool on) {
  std::lock_guard<std::mutex> lock(d.mutex);
  if (d.ep1 >= 0) close(d.ep1), d.ep1 = -1;
  if (!on) return true;
  const std::string path = d.dir + "/ep1in-bulk";  // dummy_hcd's first bulk IN endpoint
  const int fd = open(path.c_str(), O_RDWR);
  if (fd < 0) return std::printf("uvc-gadget: %s: %s\n", path.c_str(), std::strerror(errno)), false;
  Bytes b;
  b.u32(1);  // message tag 1: endpoint descriptors, full speed then high speed
  for (uint16_t mps : {uint16_t{64}, uint16_t{512}}) b.u8(7), b.u8(USB_DT_ENDPOINT), b.u8(kEpIn), b.u8(2), b.u16(mps), b.u8(0);
  if (write(fd, b.b.data(), b.b.size()) != static_cast<ssize_t>(b.b.size())) {
    std::printf("uvc-gadget: configuring %s: %s\n", path.c_str(), std::strerror(errno));
    close(fd);
    return false;
  }
  d.ep1 = fd;
  return true;
}

void reply(Device& d, const void* p, size_t n, uint16_t w_length) {
  const ssize_t w = write(d.ep0, p, n < w_length ? n : w_length);
  std::printf("uvc-gadget:   reply %zu of %zu bytes: %s\n", w < 0 ? size_t{0} : size_t(w), n, w < 0 ? std::strerror(errno) : "ok");
}
void ack(Device& d) {
  if (read(d.ep0, nullptr, 0) < 0) std::printf("uvc-gadget: ep0 ack: %s\n", std::strerror(errno));
}
void stall(Device& d, const usb_ctrlrequest& r) {
  // A "wrong direction" transfer stalls: read for an IN request, write for an OUT one.
  if (r.bRequestType & USB_DIR_IN) (void)!read(d.ep0, nullptr, 0);
  else (void)!write(d.ep0, nullptr, 0);
}

void onSetup(Device& d, const usb_ctrlrequest& r) {
  const uint16_t value = r.wValue, index = r.wIndex, length = r.wLength;
  const uint8_t type = r.bRequestType & USB_TYPE_MASK;
  std::printf("uvc-gadget: request %02x %02x value %04x index %04x length %u\n", r.bRequestType, r.bRequest, value,
              index, length);
  if (type == USB_TYPE_STANDARD) {
    if (r.bRequest == USB_REQ_GET_DESCRIPTOR && (value >> 8) == USB_DT_STRING) {
      const unsigned i = value & 0xff;
      uint8_t s[2 + 2 * 64] = {0, USB_DT_STRING};
      if (i == 0) {
        s[0] = 4, s[2] = 0x09, s[3] = 0x04;  // en-US
      } else if (i <= 3) {
        const char* t = kStrings[i - 1];
        size_t n = std::strlen(t);
        for (size_t k = 0; k < n && k < 64; ++k) s[2 + 2 * k] = static_cast<uint8_t>(t[k]);
        s[0] = static_cast<uint8_t>(2 + 2 * (n < 64 ? n : 64));
      } else {
        return stall(d, r);
      }
      return reply(d, s, s[0], length);
    }
    if (r.bRequest == USB_REQ_SET_CONFIGURATION) {
      stopStream(d, "configuration");
      const bool ok = configureEndpoint(d, value != 0);
      std::printf("uvc-gadget: configuration %u%s\n", value, ok ? "" : " (endpoint not configured)");
      return ack(d);  // SET_CONFIGURATION may not be stalled
    }
    if (r.bRequest == USB_REQ_SET_INTERFACE) {
      if ((index & 0xff) == kVsIntf) stopStream(d, "SET_INTERFACE");
      return value == 0 ? ack(d) : stall(d, r);
    }
    return stall(d, r);
  }
  if (type != USB_TYPE_CLASS) return stall(d, r);
  const uint8_t intf = index & 0xff, selector = value >> 8;
  if (intf == kVcIntf && selector == kVcErrorCode && r.bRequest == kGetCur && !(index >> 8)) {
    const uint8_t code = 0x06;  // invalid control: the only control request this device stalls is an unknown one
    return reply(d, &code, 1, length);
  }
  if (intf != kVsIntf || (selector != kVsProbe && selector != kVsCommit)) return stall(d, r);
  switch (r.bRequest) {
    case kSetCur: {
      uint8_t in[64] = {};
      const ssize_t n = read(d.ep0, in, length < sizeof in ? length : sizeof in);  // the data stage, acked
      std::printf("uvc-gadget:   SET_CUR data %zd bytes%s%s\n", n, n < 0 ? ": " : "", n < 0 ? std::strerror(errno) : "");
      if (n < 0) return;
      normalise(d, d.probe);
      if (selector == kVsCommit) startStream(d);
      return;
    }
    case kGetCur:
    case kGetMin:
    case kGetMax:
    case kGetDef:
    case kGetRes: {
      uint8_t out[kProbeSize];
      normalise(d, out);
      return reply(d, out, sizeof out, length);
    }
    case kGetLen: {
      const uint8_t len[2] = {kProbeSize, 0};
      return reply(d, len, sizeof len, length);
    }
    case kGetInfo: {
      const uint8_t info = 0x03;  // GET and SET supported
      return reply(d, &info, 1, length);
    }
    default:
      return stall(d, r);
  }
}

// gadgetfs names the ep0 file after the UDC's driver ("dummy_udc"): the one entry that is not an endpoint.
std::string ep0Path(const std::string& dir) {
  std::string found;
  if (DIR* dd = opendir(dir.c_str())) {
    while (dirent* e = readdir(dd))
      if (e->d_name[0] != '.' && std::strncmp(e->d_name, "ep", 2) != 0) found = dir + "/" + e->d_name;
    closedir(dd);
  }
  return found;
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  auto d = std::make_unique<Device>();
  const char* ready = nullptr;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--ready") && i + 1 < argc) ready = argv[++i];
    else if (d->dir.empty()) d->dir = argv[i];
    else {
      std::vector<uint8_t> f = loadPgm(argv[i], &d->width, &d->height);
      if (f.empty()) return 1;
      d->frames.push_back(std::move(f));
    }
  }
  if (d->dir.empty() || d->frames.empty()) {
    std::fprintf(stderr, "usage: backreach-uvc-gadget GADGETFS_DIR FRAME.pgm... [--ready FILE]\n");
    return 2;
  }
  struct sigaction sa {};
  sa.sa_handler = onSignal;  // no SA_RESTART: a blocked write returns EINTR
  sigaction(SIGUSR1, &sa, nullptr);
  normalise(*d, d->probe);

  const std::string ep0 = ep0Path(d->dir);
  d->ep0 = ep0.empty() ? -1 : open(ep0.c_str(), O_RDWR);
  if (d->ep0 < 0) {
    std::fprintf(stderr, "uvc-gadget: no ep0 file in %s (%s): gadgetfs mounted, a free UDC?\n", d->dir.c_str(),
                 ep0.empty() ? "none" : std::strerror(errno));
    return 1;
  }
  Bytes all;
  all.u32(0);  // message tag 0: full-speed configuration, high-speed configuration, device descriptor
  const std::vector<uint8_t> fs = configuration(false, d->width, d->height), hs = configuration(true, d->width, d->height);
  all.put(fs.data(), fs.size()), all.put(hs.data(), hs.size());
  const std::vector<uint8_t> dev = deviceDescriptor();
  all.put(dev.data(), dev.size());
  if (write(d->ep0, all.b.data(), all.b.size()) != static_cast<ssize_t>(all.b.size())) {
    std::fprintf(stderr, "uvc-gadget: writing the descriptors to %s: %s\n", ep0.c_str(), std::strerror(errno));
    return 1;
  }
  std::printf("uvc-gadget: %04x:%04x bound through %s: %ux%u Z16 (INVZ) at 30 fps, %zu frames, %zu-byte payloads\n",
              kVid, kPid, ep0.c_str(), d->width, d->height, d->frames.size(), size_t{kMaxPayload});
  if (ready) {
    if (FILE* f = std::fopen(ready, "w")) std::fclose(f);
  }
  std::thread streamer([&] { streamLoop(*d); });
  d->streamer = streamer.native_handle();
  // ep0 at a real-time priority (the streamer keeps the default one): gadgetfs keeps the data of a control OUT
  // request (SET_CUR) until this thread reads it, and dummy_hcd completes that request at once, so the host's
  // next request (GET_CUR) may arrive before the read; it is then stalled. A camera's controller answers within
  // the bus's timing; so must this thread, on an emulated machine whose firmware keeps the CPU busy.
  sched_param sp{};
  sp.sched_priority = 90;
  if (const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp))
    std::printf("uvc-gadget: no real-time priority for ep0 (%s): control requests may be stalled\n", std::strerror(e));

  usb_gadgetfs_event events[5];
  for (;;) {
    const ssize_t n = read(d->ep0, events, sizeof events);
    if (n < 0) {
      // EIDRM: a request was replaced by the host's next one; EL2HLT: one left unanswered was stalled.
      if (errno == EINTR || errno == EIDRM || errno == EAGAIN || errno == EL2HLT) {
        if (errno != EINTR) std::printf("uvc-gadget: ep0: %s\n", std::strerror(errno));
        continue;
      }
      std::printf("uvc-gadget: ep0 read: %s\n", std::strerror(errno));
      break;
    }
    for (size_t i = 0; i < static_cast<size_t>(n) / sizeof events[0]; ++i) {
      const usb_gadgetfs_event& e = events[i];
      switch (e.type) {
        case GADGETFS_CONNECT:
          std::printf("uvc-gadget: connected (speed %d)\n", static_cast<int>(e.u.speed));
          break;
        case GADGETFS_DISCONNECT:
          stopStream(*d, "disconnect");
          std::printf("uvc-gadget: disconnected\n");
          break;
        case GADGETFS_SUSPEND:
          break;
        case GADGETFS_SETUP:
          onSetup(*d, e.u.setup);
          break;
        default:
          break;
      }
    }
  }
  d->quit = true;
  stopStream(*d, "exit");
  d->wake.notify_all();
  streamer.join();
  return 1;
}
