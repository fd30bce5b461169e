// backreach-tof-gadget: the USB ToF module (drivers/usb_tof/PROTOCOL.md) as a real USB device, for the virtual
// kiosk. It serves a FunctionFS function of a configfs gadget (image/guest/tof-gadget.sh sets the gadget up and
// binds it to dummy_hcd's UDC), so that the firmware's libusb driver meets the kernel's usbfs, enumeration,
// udev rules and hotplug exactly as with the module on a real port.
//
//   backreach-tof-gadget FFS_DIR [--ready FILE]
//     FFS_DIR   where the function's FunctionFS instance is mounted (ep0 is written, then ep1 opened)
//     --ready   a file created once the descriptors are written (the UDC may be bound from then on)
//
// The device side of the protocol: GetInfo, the three settings with their limits (a value outside them, or
// an unknown request, is stalled), Start / Stop / Reset, and frames of the simulated scene on bulk IN 0x81 at
// the configured frame period, each a 64-byte header and its planes, ended by a short packet. A Stop, a
// Reset, a USB reset or an unbind (the cable pulled) ends the frame in progress; a Start after it begins at
// sequence 0. It prints one line per event on stdout (the journal) and a count of frames every 100.
#include <linux/usb/ch9.h>
#include <linux/usb/functionfs.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <memory>
#include <mutex>
#include <poll.h>
#include <pthread.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "drivers/usb_tof/tof_protocol.hpp"

namespace dp = drv::usbtof;

namespace {

// The function's descriptors: one vendor interface with one bulk IN endpoint, at full and high speed.
struct __attribute__((packed)) Descriptors {
  usb_functionfs_descs_head_v2 head;
  uint32_t fs_count, hs_count;
  struct __attribute__((packed)) Speed {
    usb_interface_descriptor intf;
    usb_endpoint_descriptor_no_audio ep;
  } fs, hs;
};

struct __attribute__((packed)) Strings {
  usb_functionfs_strings_head head;
  uint16_t lang;
  char str[sizeof "backreach ToF module"];
};

Descriptors::Speed speed(uint16_t max_packet) {
  Descriptors::Speed s{};
  s.intf.bLength = sizeof s.intf;
  s.intf.bDescriptorType = USB_DT_INTERFACE;
  s.intf.bInterfaceNumber = 0;
  s.intf.bNumEndpoints = 1;
  s.intf.bInterfaceClass = USB_CLASS_VENDOR_SPEC;
  s.intf.iInterface = 1;
  s.ep.bLength = sizeof s.ep;
  s.ep.bDescriptorType = USB_DT_ENDPOINT;
  s.ep.bEndpointAddress = dp::kBulkInEndpoint;
  s.ep.bmAttributes = USB_ENDPOINT_XFER_BULK;
  s.ep.wMaxPacketSize = max_packet;  // little-endian host (static_assert in tof_protocol.cpp)
  return s;
}

void onSignal(int) {}  // SIGUSR1 only interrupts a blocked write(): the frame in progress is abandoned

struct Device {
  int ep0 = -1;
  int ep1 = -1;
  hal::TofDeviceInfo info{};
  std::vector<std::vector<uint8_t>> payloads;  // the cached frames' planes
  std::mutex mutex;
  std::condition_variable wake;
  bool streaming = false;
  bool enabled = false;
  uint32_t generation = 0;  // +1 on every Start: the streamer restarts its sequence
  uint16_t period_ms = dp::kFramePeriodMsDefault;
  std::atomic<bool> quit{false};
  pthread_t streamer{};
};

// Ends the stream and interrupts a write in progress (also one that began just after an earlier stop).
void stopStream(Device& d, const char* why) {
  bool was = false;
  {
    std::lock_guard<std::mutex> lock(d.mutex);
    was = d.streaming;
    d.streaming = false;
  }
  if (was) std::printf("tof-gadget: stream stopped (%s)\n", why);
  pthread_kill(d.streamer, SIGUSR1);
}

// Writes `n` bytes to ep1 in chunks of whole packets (the last one short): false when the write was cut
// (stop, reset, unbind). The host's transfer ends at the final short packet.
bool writeAll(Device& d, const uint8_t* p, size_t n, uint32_t gen) {
  constexpr size_t kChunk = 64 * dp::kMaxPacketSize;
  while (n > 0) {
    {
      std::lock_guard<std::mutex> lock(d.mutex);
      if (!d.streaming || d.generation != gen) return false;
    }
    const size_t k = n < kChunk ? n : kChunk;
    const ssize_t w = write(d.ep1, p, k);
    if (w <= 0) return false;
    p += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

void streamLoop(Device& d) {
  const size_t payload = d.payloads[0].size();
  std::vector<uint8_t> frame(dp::kHeaderSize + payload);
  uint32_t seq = 0, gen = 0;
  uint64_t sent = 0;
  const auto t0 = std::chrono::steady_clock::now();
  auto next = t0;
  while (!d.quit.load()) {
    uint16_t period = 0;
    {
      std::unique_lock<std::mutex> lock(d.mutex);
      d.wake.wait_for(lock, std::chrono::milliseconds(200),
                      [&] { return d.quit.load() || (d.streaming && d.enabled); });
      if (!(d.streaming && d.enabled)) continue;
      if (d.generation != gen) {
        gen = d.generation;
        seq = 0;
        next = std::chrono::steady_clock::now();
      }
      period = d.period_ms;
    }
    std::this_thread::sleep_until(next);
    next = std::chrono::steady_clock::now() + std::chrono::milliseconds(period);
    const std::vector<uint8_t>& planes = d.payloads[seq % d.payloads.size()];
    dp::FrameHeader h;
    h.sequence = seq;
    h.timestamp_us = static_cast<uint64_t>(
        std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() - t0).count());
    h.width = d.info.width;
    h.height = d.info.height;
    h.planes = dp::kPlanesAll;
    h.payload_length = static_cast<uint32_t>(planes.size());
    h.payload_crc = dp::crc32Update(0, planes.data(), planes.size());
    dp::encodeHeader(h, frame.data());
    std::memcpy(frame.data() + dp::kHeaderSize, planes.data(), planes.size());
    if (!writeAll(d, frame.data(), frame.size(), gen)) continue;  // cut: the next Start begins afresh
    ++seq;
    if (++sent % 100 == 0) {
      std::printf("tof-gadget: %llu frames sent\n", static_cast<unsigned long long>(sent));
      std::fflush(stdout);
    }
  }
}

void ack(Device& d) { (void)!read(d.ep0, nullptr, 0); }  // the status stage of a request without data
void stall(Device& d, bool in) {
  // FunctionFS stalls a request when ep0 is used against its direction.
  uint8_t b = 0;
  if (in) (void)!read(d.ep0, &b, 0);
  else (void)!write(d.ep0, &b, 0);
}

void handleSetup(Device& d, const usb_ctrlrequest& r) {
  const bool in = (r.bRequestType & USB_DIR_IN) != 0;
  const uint16_t value = r.wValue, length = r.wLength;
  auto inRange = [](uint16_t v, uint16_t lo, uint16_t hi) { return v >= lo && v <= hi; };
  if (r.bRequestType == dp::kRequestTypeIn && r.bRequest == static_cast<uint8_t>(dp::Request::GetInfo)) {
    if (length < dp::kInfoSize) return stall(d, true);
    uint8_t buf[dp::kInfoSize];
    dp::encodeInfo(d.info, buf);
    (void)!write(d.ep0, buf, sizeof buf);
    return;
  }
  if (r.bRequestType != dp::kRequestTypeOut) return stall(d, in);
  std::unique_lock<std::mutex> lock(d.mutex);
  switch (static_cast<dp::Request>(r.bRequest)) {
    case dp::Request::SetIntegrationTime:
      if (!inRange(value, dp::kIntegrationUsMin, dp::kIntegrationUsMax)) return lock.unlock(), stall(d, false);
      break;
    case dp::Request::SetModulation:
      if (!inRange(value, dp::kModulation100kHzMin, dp::kModulation100kHzMax)) return lock.unlock(), stall(d, false);
      break;
    case dp::Request::SetFramePeriod:
      if (!inRange(value, dp::kFramePeriodMsMin, dp::kFramePeriodMsMax)) return lock.unlock(), stall(d, false);
      d.period_ms = value;
      break;
    case dp::Request::Start:
      lock.unlock();
      stopStream(d, "restart");  // a stale write of an earlier stream is cut, not sent
      lock.lock();
      d.streaming = true;
      ++d.generation;
      std::printf("tof-gadget: stream started (period %u ms)\n", unsigned(d.period_ms));
      std::fflush(stdout);
      d.wake.notify_all();
      break;
    case dp::Request::Stop:
      lock.unlock();
      stopStream(d, "Stop request");
      break;
    case dp::Request::Reset:
      d.period_ms = dp::kFramePeriodMsDefault;
      lock.unlock();
      stopStream(d, "Reset request");
      break;
    default: return lock.unlock(), stall(d, in);
  }
  if (lock.owns_lock()) lock.unlock();
  ack(d);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: backreach-tof-gadget FFS_DIR [--ready FILE]\n");
    return 2;
  }
  const char* dir = argv[1];
  const char* ready = (argc >= 4 && !std::strcmp(argv[2], "--ready")) ? argv[3] : nullptr;
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  struct sigaction sa {};
  sa.sa_handler = onSignal;  // no SA_RESTART: a blocked write returns EINTR
  sigaction(SIGUSR1, &sa, nullptr);

  auto d = std::make_unique<Device>();
  // The frames: four of the simulated scene with the hand in view, rendered once (as the emulated device).
  {
    drv::ManualClock clock;
    auto sim = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
    d->info = sim->info();
    std::snprintf(d->info.serial, sizeof d->info.serial, "BRT-GADGET-0001");
    std::snprintf(d->info.firmware, sizeof d->info.firmware, "gadget-1.0");
    auto frame = std::make_unique<hal::TofFrame>();
    if (frame->reserve(d->info.width, d->info.height) != fw::Status::Ok) {
      std::fprintf(stderr, "tof-gadget: cannot reserve a %ux%u frame\n", d->info.width, d->info.height);
      return 1;
    }
    const uint32_t payload = dp::payloadBytes(dp::kPlanesAll, d->info.width, d->info.height);
    for (uint32_t i = 0; i < 4; ++i) {
      sim->render(150 + 40 * i, *frame, nullptr);
      std::vector<uint8_t> p(payload);
      if (dp::encodePayload(*frame, dp::kPlanesAll, p.data(), payload) != payload) {
        std::fprintf(stderr, "tof-gadget: payload encoding failed\n");
        return 1;
      }
      d->payloads.push_back(std::move(p));
    }
  }

  char path[512];
  std::snprintf(path, sizeof path, "%s/ep0", dir);
  d->ep0 = open(path, O_RDWR);
  if (d->ep0 < 0) {
    std::fprintf(stderr, "tof-gadget: open %s: %s (is functionfs mounted there?)\n", path, std::strerror(errno));
    return 1;
  }
  Descriptors desc{};
  desc.head.magic = FUNCTIONFS_DESCRIPTORS_MAGIC_V2;
  desc.head.length = sizeof desc;
  desc.head.flags = FUNCTIONFS_HAS_FS_DESC | FUNCTIONFS_HAS_HS_DESC | FUNCTIONFS_ALL_CTRL_RECIP;
  desc.fs_count = desc.hs_count = 2;
  desc.fs = speed(64);
  desc.hs = speed(dp::kMaxPacketSize);
  Strings str{};
  str.head.magic = FUNCTIONFS_STRINGS_MAGIC;
  str.head.length = sizeof str;
  str.head.str_count = 1;
  str.head.lang_count = 1;
  str.lang = 0x0409;
  std::memcpy(str.str, "backreach ToF module", sizeof str.str);
  if (write(d->ep0, &desc, sizeof desc) != static_cast<ssize_t>(sizeof desc) ||
      write(d->ep0, &str, sizeof str) != static_cast<ssize_t>(sizeof str)) {
    std::fprintf(stderr, "tof-gadget: writing the descriptors to %s: %s\n", path, std::strerror(errno));
    return 1;
  }
  std::snprintf(path, sizeof path, "%s/ep1", dir);
  d->ep1 = open(path, O_RDWR);
  if (d->ep1 < 0) {
    std::fprintf(stderr, "tof-gadget: open %s: %s\n", path, std::strerror(errno));
    return 1;
  }
  if (ready != nullptr) {
    const int fd = open(ready, O_CREAT | O_WRONLY | O_TRUNC, 0644);
    if (fd >= 0) close(fd);
  }
  std::printf("tof-gadget: descriptors written, serial %s, %ux%u; waiting for the host\n", d->info.serial,
              d->info.width, d->info.height);

  std::thread streamer([&] { streamLoop(*d); });
  d->streamer = streamer.native_handle();
  for (;;) {
    // Poll first, read only when events are there: a read of ep0 that waits holds the function's lock,
    // and unbinding the UDC (the cable pulled) takes the same lock before it posts UNBIND.
    pollfd pfd{d->ep0, POLLIN, 0};
    const int pr = poll(&pfd, 1, 500);
    if (pr < 0 && errno != EINTR) {
      std::fprintf(stderr, "tof-gadget: poll on ep0: %s\n", std::strerror(errno));
      break;
    }
    if (pr <= 0 || (pfd.revents & POLLIN) == 0) continue;
    usb_functionfs_event ev[4];
    const ssize_t n = read(d->ep0, ev, sizeof ev);
    if (n < 0) {
      if (errno == EINTR) continue;
      std::fprintf(stderr, "tof-gadget: reading ep0: %s\n", std::strerror(errno));
      break;
    }
    for (ssize_t i = 0; i < n / static_cast<ssize_t>(sizeof ev[0]); ++i) {
      switch (ev[i].type) {
        case FUNCTIONFS_BIND: std::printf("tof-gadget: bound to the UDC\n"); break;
        case FUNCTIONFS_UNBIND:
          std::printf("tof-gadget: unbound (unplugged)\n");
          stopStream(*d, "unbind");
          break;
        case FUNCTIONFS_ENABLE: {
          std::lock_guard<std::mutex> lock(d->mutex);
          d->enabled = true;
          d->wake.notify_all();
          std::printf("tof-gadget: configured by the host\n");
          break;
        }
        case FUNCTIONFS_DISABLE: {
          {
            std::lock_guard<std::mutex> lock(d->mutex);
            d->enabled = false;
          }
          stopStream(*d, "disabled: USB reset or unplug");
          break;
        }
        case FUNCTIONFS_SETUP: handleSetup(*d, ev[i].u.setup); break;
        default: break;
      }
    }
  }
  d->quit.store(true);
  stopStream(*d, "exit");
  d->wake.notify_all();
  streamer.join();
  return 1;
}
