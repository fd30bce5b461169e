// backreach-uvc-camera: a UVC depth camera as a real USB device on the guest's USB/IP virtual host controller
// (vhci_hcd), for the virtual kiosk. It attaches itself to a free high-speed port of vhci_hcd through one end of a
// socket pair and answers every USB request block that the kernel sends over it (the USB/IP protocol), so
// that the guest's own usbcore enumerates it and its uvcvideo driver binds to it and makes the V4L2 capture
// node that the firmware's UVC depth driver (drivers/uvc_depth) opens, found in sysfs by its USB ids like a
// RealSense camera on a real port. (A gadget on dummy_hcd cannot do this: FunctionFS refuses UVC's class
// descriptors, and with gadgetfs dummy_hcd completes a control write before the device has read it, so the
// host's next request can overtake it and is stalled. Over USB/IP a request completes only when answered.)
//
//   backreach-uvc-camera FRAME.pgm... [--ready FILE] [--vhci DIR]
//     FRAME.pgm   depth frames, all of one size: 16-bit binary PGM (P5, maxval 65535, big-endian), in
//                 millimetres, 0 = no depth (the shared SR305 recordings); streamed in a loop
//     --ready     a file created once the camera is attached (the host enumerates it from then on)
//     --vhci DIR  vhci_hcd's sysfs folder (default /sys/devices/platform/vhci_hcd.0)
//
// The device: USB 2.0 high speed, 1209:b7c1, one configuration with a video interface collection: a
// VideoControl interface (camera terminal -> output terminal, no controls, no status endpoint) and a
// VideoStreaming interface with one bulk IN endpoint (0x81) and one uncompressed format, the SR300/SR305's INVZ
// GUID that uvcvideo maps to V4L2's Z16, in the SR305's unit of 1/8 mm, one frame size at 30 fps. The probe and
// commit controls (UVC 1.0, 26 bytes) are answered; a commit starts the stream at a frame boundary;
// CLEAR_FEATURE(ENDPOINT_HALT) on the endpoint (how a host stops a bulk stream), SET_INTERFACE 0 and a new
// configuration stop it. Each frame goes out as payloads of at most dwMaxPayloadTransferSize bytes, one per
// bulk URB, each with a 2-byte payload header (FID toggled per frame, EOF on the last). Cancelled URBs
// (CMD_UNLINK) are answered. Stopping the program is the cable pulled. One line per event on stdout.
#include <linux/usb/ch9.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <deque>
#include <fcntl.h>
#include <memory>
#include <poll.h>
#include <string>
#include <arpa/inet.h>
#include <sys/socket.h>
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
constexpr uint8_t kGuidInvz[16] = {'I',  'N',  'V',  'Z',  0x90, 0x2d, 0x58, 0x4a,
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
  c.u8(18), c.u8(kCsInterface), c.u8(kVcInputTerminal), c.u8(1), c.u16(0x0201), c.u8(0), c.u8(0), c.u16(0), c.u16(0),
      c.u16(0), c.u8(3), c.u8(0), c.u8(0), c.u8(0);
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
  if (!f) return std::fprintf(stderr, "uvc-camera: %s: %s\n", path, std::strerror(errno)), std::vector<uint8_t>{};
  unsigned fw = 0, fh = 0, maxval = 0;
  const int n = std::fscanf(f, "P5 %u %u %u", &fw, &fh, &maxval);
  std::fgetc(f);  // the single whitespace after maxval
  std::vector<uint8_t> out;
  if (n != 3 || maxval != 65535 || fw == 0 || fh == 0 || fw > 4096 || fh > 4096 || (*w && (fw != *w || fh != *h))) {
    std::fprintf(stderr, "uvc-camera: %s: not a 16-bit P5 PGM of the first frame's size\n", path);
  } else {
    std::vector<uint8_t> be(size_t{fw} * fh * 2);
    if (std::fread(be.data(), 1, be.size(), f) != be.size()) {
      std::fprintf(stderr, "uvc-camera: %s: short file\n", path);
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

struct Device {
  uint16_t width = 0, height = 0;
  std::vector<std::vector<uint8_t>> frames;
  std::vector<size_t> payloads;  // the payload sizes of one frame
  int sock = -1;
  bool streaming = false;
  bool configured = false;
  size_t frame = 0, payload = 0, offset = 0;  // the next payload to send
  uint8_t fid = 0;
  std::chrono::steady_clock::time_point next_frame{};
  uint64_t sent = 0;
  std::vector<uint8_t> payload_buf = std::vector<uint8_t>(kMaxPayload);  // one payload header and its data
  struct Urb {
    uint32_t seqnum, length;
  };
  std::deque<Urb> bulk;  // the host's bulk IN URBs waiting for data, in order
};

// The probe/commit values this device accepts: its one format, frame and interval, whatever was asked.
void normalise(Device& d, uint8_t* p) {
  std::memset(p, 0, kProbeSize);
  Bytes b;
  b.u16(1), b.u8(1), b.u8(1), b.u32(kInterval100ns), b.u16(0), b.u16(0), b.u16(0), b.u16(0), b.u16(0);
  b.u32(uint32_t{d.width} * d.height * 2), b.u32(kMaxPayload);
  std::memcpy(p, b.b.data(), kProbeSize);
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

// The USB/IP protocol (Documentation/usb/usbip_protocol.rst): 48-byte headers in network byte order.
enum : uint32_t { kCmdSubmit = 1, kCmdUnlink = 2, kRetSubmit = 3, kRetUnlink = 4 };
struct Header {
  uint32_t command, seqnum, devid, direction, ep;
  uint32_t a, b, c, d, e;  // submit: flags, length, start frame, packets, interval; unlink: seqnum
  uint8_t setup[8];
};
static_assert(sizeof(Header) == 48, "USB/IP header");

bool readAll(int fd, void* p, size_t n) {
  auto* c = static_cast<uint8_t*>(p);
  while (n > 0) {
    const ssize_t r = read(fd, c, n);
    if (r <= 0) {
      if (r < 0 && errno == EINTR) continue;
      return false;
    }
    c += r, n -= static_cast<size_t>(r);
  }
  return true;
}
bool writeAll(int fd, const void* p, size_t n) {
  const auto* c = static_cast<const uint8_t*>(p);
  while (n > 0) {
    const ssize_t w = write(fd, c, n);
    if (w <= 0) {
      if (w < 0 && errno == EINTR) continue;
      return false;
    }
    c += w, n -= static_cast<size_t>(w);
  }
  return true;
}

// RET_SUBMIT: an IN transfer's data follows; an OUT transfer reports the length it took (`actual`), no data.
bool retSubmit(Device& d, uint32_t seqnum, int32_t status, const void* data, size_t n, size_t actual) {
  Header h{};
  h.command = htonl(kRetSubmit), h.seqnum = htonl(seqnum);
  h.a = htonl(static_cast<uint32_t>(status)), h.b = htonl(static_cast<uint32_t>(actual));
  return writeAll(d.sock, &h, sizeof h) && (n == 0 || writeAll(d.sock, data, n));
}
bool retSubmit(Device& d, uint32_t seqnum, int32_t status, const void* data, size_t n) {
  return retSubmit(d, seqnum, status, data, n, n);
}

void stopStream(Device& d, const char* why) {
  if (d.streaming) std::printf("uvc-camera: stream stopped (%s)\n", why);
  d.streaming = false;
}

void startStream(Device& d) {
  d.streaming = true;
  d.payload = 0, d.offset = 0;
  d.fid ^= 1;  // a stream begins at a frame boundary with a new FID
  d.next_frame = std::chrono::steady_clock::now();
  std::printf("uvc-camera: stream started (commit)\n");
}

// The answer to a control transfer: its IN data, or a stall (status -EPIPE).
struct Answer {
  bool stall = false;
  uint8_t data[512] = {};  // the longest answer is the configuration (about 150 bytes)
  size_t n = 0;
};

Answer control(Device& d, const uint8_t* setup) {
  const uint8_t type = setup[0], req = setup[1];
  const uint16_t value = static_cast<uint16_t>(setup[2] | setup[3] << 8),
                 index = static_cast<uint16_t>(setup[4] | setup[5] << 8),
                 length = static_cast<uint16_t>(setup[6] | setup[7] << 8);
  Answer a;
  auto give = [&](const uint8_t* p, size_t n) {
    a.n = n < length ? n : length;
    if (a.n > sizeof a.data) a.n = sizeof a.data;
    std::memcpy(a.data, p, a.n);
  };
  std::printf("uvc-camera: request %02x %02x value %04x index %04x length %u\n", type, req, value, index, length);
  if ((type & USB_TYPE_MASK) == USB_TYPE_STANDARD) {
    switch (req) {
      case USB_REQ_GET_DESCRIPTOR: {
        const uint8_t dt = value >> 8, i = value & 0xff;
        if (dt == USB_DT_DEVICE) {
          const std::vector<uint8_t> dev = deviceDescriptor();
          give(dev.data(), dev.size());
        } else if (dt == USB_DT_CONFIG && i == 0) {
          const std::vector<uint8_t> c = configuration(true, d.width, d.height);
          give(c.data(), c.size());
        } else if (dt == USB_DT_DEVICE_QUALIFIER) {
          const uint8_t q[10] = {10, USB_DT_DEVICE_QUALIFIER, 0x00, 0x02, USB_CLASS_MISC, 0x02, 0x01, 64, 1, 0};
          give(q, sizeof q);
        } else if (dt == USB_DT_STRING) {
          uint8_t s[2 + 2 * 64] = {0, USB_DT_STRING};
          if (i == 0) {
            s[0] = 4, s[2] = 0x09, s[3] = 0x04;  // en-US
          } else if (i <= 3) {
            const char* t = kStrings[i - 1];
            const size_t n = std::strlen(t) < 64 ? std::strlen(t) : 64;
            for (size_t k = 0; k < n; ++k) s[2 + 2 * k] = static_cast<uint8_t>(t[k]);
            s[0] = static_cast<uint8_t>(2 + 2 * n);
          } else {
            a.stall = true;
            break;
          }
          give(s, s[0]);
        } else {
          a.stall = true;  // other speed configuration, BOS...: not a high-speed-only USB 2.0 device's
        }
        break;
      }
      case USB_REQ_SET_CONFIGURATION:
        stopStream(d, "configuration");
        d.configured = value != 0;
        d.bulk.clear();
        std::printf("uvc-camera: configuration %u\n", value);
        break;
      case USB_REQ_GET_CONFIGURATION: {
        const uint8_t c = d.configured ? 1 : 0;
        give(&c, 1);
        break;
      }
      case USB_REQ_SET_INTERFACE:
        if ((index & 0xff) == kVsIntf) stopStream(d, "SET_INTERFACE");
        a.stall = value != 0;
        break;
      case USB_REQ_GET_INTERFACE: {
        const uint8_t alt = 0;
        give(&alt, 1);
        break;
      }
      case USB_REQ_GET_STATUS: {
        const uint8_t st[2] = {0, 0};
        give(st, 2);
        break;
      }
      case USB_REQ_CLEAR_FEATURE:
        if ((type & USB_RECIP_MASK) == USB_RECIP_ENDPOINT && (index & 0xff) == kEpIn)
          stopStream(d, "endpoint halt cleared");
        break;
      case USB_REQ_SET_FEATURE: break;
      default: a.stall = true;
    }
    return a;
  }
  if ((type & USB_TYPE_MASK) != USB_TYPE_CLASS) return a.stall = true, a;
  const uint8_t intf = index & 0xff, selector = value >> 8;
  if (intf == kVcIntf && selector == kVcErrorCode && req == kGetCur && !(index >> 8)) {
    const uint8_t code = 0x06;  // invalid control: the only control request stalled here is an unknown one
    give(&code, 1);
    return a;
  }
  if (intf != kVsIntf || (selector != kVsProbe && selector != kVsCommit)) return a.stall = true, a;
  switch (req) {
    case kSetCur:
      // Whatever was asked, the answers are the one mode (normalise): nothing to keep.
      if (selector == kVsCommit) startStream(d);
      break;
    case kGetCur:
    case kGetMin:
    case kGetMax:
    case kGetDef:
    case kGetRes: {
      uint8_t p[kProbeSize];
      normalise(d, p);
      give(p, sizeof p);
      break;
    }
    case kGetLen: {
      const uint8_t len[2] = {kProbeSize, 0};
      give(len, 2);
      break;
    }
    case kGetInfo: {
      const uint8_t info = 0x03;  // GET and SET supported
      give(&info, 1);
      break;
    }
    default: a.stall = true;
  }
  return a;
}

// Fills the waiting bulk URBs with the stream's payloads while a frame is due.
bool pump(Device& d) {
  std::vector<uint8_t>& buf = d.payload_buf;
  while (d.streaming && !d.bulk.empty() && std::chrono::steady_clock::now() >= d.next_frame) {
    const Device::Urb u = d.bulk.front();
    d.bulk.pop_front();
    const size_t n = d.payloads[d.payload];
    const bool last = d.payload + 1 == d.payloads.size();
    if (n + 2 > u.length) {  // a host URB smaller than the negotiated payload: cannot happen with uvcvideo
      if (!retSubmit(d, u.seqnum, -EOVERFLOW, nullptr, 0)) return false;
      continue;
    }
    buf[0] = 2;
    buf[1] = static_cast<uint8_t>(0x80 | d.fid | (last ? 0x02 : 0));  // EOH, FID, EOF
    std::memcpy(buf.data() + 2, d.frames[d.frame].data() + d.offset, n);
    if (!retSubmit(d, u.seqnum, 0, buf.data(), n + 2)) return false;
    d.offset += n;
    if (++d.payload == d.payloads.size()) {
      d.payload = 0, d.offset = 0, d.fid ^= 1;
      d.frame = (d.frame + 1) % d.frames.size();
      if (++d.sent % 100 == 0) std::printf("uvc-camera: %llu frames sent\n", static_cast<unsigned long long>(d.sent));
      d.next_frame += std::chrono::microseconds(kInterval100ns / 10);
      const auto now = std::chrono::steady_clock::now();
      if (d.next_frame < now) d.next_frame = now;  // slower than 30 fps (an emulated machine): no catching up
    }
  }
  return true;
}

bool serve(Device& d) {
  for (;;) {
    int timeout_ms = -1;
    if (d.streaming && !d.bulk.empty()) {
      const auto wait =
          std::chrono::duration_cast<std::chrono::milliseconds>(d.next_frame - std::chrono::steady_clock::now());
      timeout_ms = wait.count() < 0 ? 0 : static_cast<int>(wait.count()) + 1;
    }
    pollfd p{d.sock, POLLIN, 0};
    const int r = poll(&p, 1, timeout_ms);
    if (r < 0 && errno != EINTR) return std::printf("uvc-camera: poll: %s\n", std::strerror(errno)), false;
    if (r > 0) {
      Header h;
      if (!readAll(d.sock, &h, sizeof h)) return std::printf("uvc-camera: the host closed the connection\n"), true;
      const uint32_t cmd = ntohl(h.command), seq = ntohl(h.seqnum), dir = ntohl(h.direction), ep = ntohl(h.ep);
      if (cmd == kCmdSubmit) {
        const uint32_t len = ntohl(h.b);
        std::vector<uint8_t> out;
        if (dir == 0 && len > 0) {  // OUT data follows the header
          out.resize(len);
          if (!readAll(d.sock, out.data(), len)) return false;
        }
        if (ep == 0) {
          const Answer a = control(d, h.setup);
          if (a.stall) std::printf("uvc-camera:   stalled\n");
          const bool in = dir == 1;
          const size_t n = a.stall || !in ? 0 : a.n;
          if (!retSubmit(d, seq, a.stall ? -EPIPE : 0, a.data, n, a.stall ? 0 : in ? n : out.size())) return false;
        } else if (ep == (kEpIn & 0x0f) && dir == 1) {
          d.bulk.push_back({seq, len});
        } else {
          if (!retSubmit(d, seq, -EPIPE, nullptr, 0)) return false;
        }
      } else if (cmd == kCmdUnlink) {
        const uint32_t victim = ntohl(h.a);
        int32_t status = 0;  // already answered
        for (auto it = d.bulk.begin(); it != d.bulk.end(); ++it)
          if (it->seqnum == victim) {
            d.bulk.erase(it);
            status = -ECONNRESET;
            break;
          }
        Header u{};
        u.command = htonl(kRetUnlink), u.seqnum = htonl(seq), u.a = htonl(static_cast<uint32_t>(status));
        if (!writeAll(d.sock, &u, sizeof u)) return false;
      } else {
        return std::printf("uvc-camera: unknown USB/IP command %u\n", cmd), false;
      }
    }
    if (!pump(d)) return false;
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  auto d = std::make_unique<Device>();
  const char* ready = nullptr;
  std::string vhci = "/sys/devices/platform/vhci_hcd.0";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--ready") && i + 1 < argc) {
      ready = argv[++i];
    } else if (!std::strcmp(argv[i], "--vhci") && i + 1 < argc) {
      vhci = argv[++i];
    } else {
      std::vector<uint8_t> f = loadPgm(argv[i], &d->width, &d->height);
      if (f.empty()) return 1;
      d->frames.push_back(std::move(f));
    }
  }
  if (d->frames.empty()) {
    std::fprintf(stderr, "usage: backreach-uvc-camera FRAME.pgm... [--ready FILE] [--vhci DIR]\n");
    return 2;
  }
  d->payloads = payloadSizes(d->frames[0].size());
  int sv[2];
  if (socketpair(AF_UNIX, SOCK_STREAM, 0, sv) != 0)
    return std::fprintf(stderr, "uvc-camera: socketpair: %s\n", std::strerror(errno)), 1;
  d->sock = sv[0];
  // Attach the other end to the first free high-speed port: "port sockfd devid speed" (USB_SPEED_HIGH = 3).
  const std::string attach = vhci + "/attach";
  int port = -1;
  for (int p = 0; p < 8 && port < 0; ++p) {
    const int fd = open(attach.c_str(), O_WRONLY);
    if (fd < 0)
      return std::fprintf(stderr, "uvc-camera: %s: %s (vhci_hcd loaded?)\n", attach.c_str(), std::strerror(errno)), 1;
    char line[64];
    const int n = std::snprintf(line, sizeof line, "%d %d %u %d", p, sv[1], (1u << 16) | 2u, 3);
    if (write(fd, line, static_cast<size_t>(n)) == n) port = p;
    close(fd);
  }
  if (port < 0) return std::fprintf(stderr, "uvc-camera: no free high-speed port on %s\n", vhci.c_str()), 1;
  close(sv[1]);  // the kernel holds its own reference
  std::printf(
      "uvc-camera: %04x:%04x attached to %s port %d: %ux%u Z16 (INVZ) at 30 fps, %zu frames, %zu-byte payloads\n", kVid,
      kPid, vhci.c_str(), port, d->width, d->height, d->frames.size(), size_t{kMaxPayload});
  if (ready) {
    if (FILE* f = std::fopen(ready, "w")) std::fclose(f);
  }
  return serve(*d) ? 0 : 1;
}
