#include "tests/drivers/kinect2/kinect2_emulator.hpp"

#include <errno.h>
#include <linux/ioctl.h>
#include <linux/usbdevice_fs.h>
#include <time.h>
#include <umockdev.h>

#include <cstdint>
#include <cstdio>
#include <cstring>

#include "drivers/kinect2/command_channel.hpp"
#include "drivers/kinect2/iso_assembler.hpp"
#include "drivers/kinect2/usb3_link.hpp"
#include "tests/drivers/kinect2/kinect2_scene.hpp"

namespace emu {

namespace k2 = kinect2;

namespace {

constexpr const char* kDevNode = "/dev/bus/usb/001/001";
constexpr const char* kSysPath = "/sys/devices/usb1";

// The sysfs record libusb enumerates: a SuperSpeed device 045e:pppp with one configuration of two vendor
// interfaces, as the sensor has them: 0 with bulk IN 0x81, bulk OUT 0x02 (commands) and bulk IN 0x83
// (colour), and 1 (depth) with alternate setting 0 (isochronous IN 0x84 without bandwidth) and 1 (0x84
// streaming).
void sysfsRecord(uint16_t pid, char* out, std::size_t cap) {
  std::snprintf(out, cap,
                "P: /devices/usb1\n"
                "N: bus/usb/001/001\n"
                "E: SUBSYSTEM=usb\n"
                "E: DRIVER=usb\n"
                "E: BUSNUM=001\n"
                "E: DEVNUM=001\n"
                "E: DEVNAME=/dev/bus/usb/001/001\n"
                "E: DEVTYPE=usb_device\n"
                "A: bConfigurationValue=1\\n\n"
                "A: busnum=1\\n\n"
                "A: devnum=1\\n\n"
                "A: speed=5000\\n\n"
                "H: descriptors="
                "12010003000000095e04%02x%02x000100000001"  // device: USB 3.0, 045e:pid
                "0902470002010080fa"                        // configuration 1, 71 bytes, two interfaces
                "0904000003ff000000"                        // interface 0 alt 0, three endpoints
                "07058102000400"                            // bulk IN 0x81
                "07050202000400"                            // bulk OUT 0x02
                "07058302000400"                            // bulk IN 0x83
                "0904010001ff000000"                        // interface 1 alt 0
                "07058405000001"                            // iso IN 0x84, no bandwidth
                "0904010101ff000000"                        // interface 1 alt 1
                "07058405000401\n",                         // iso IN 0x84, 1024 bytes
                pid & 0xff, pid >> 8);
}

uint32_t rd32(const uint8_t* p) { return p[0] | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) | (uint32_t{p[3]} << 24); }

}  // namespace

Kinect2Emulator::Kinect2Emulator(const Kinect2EmulatorConfig& config) : config_(config) {
  params_ = kinect2_test::typicalParams();
  const kinect2_test::Rays rays = kinect2_test::makeRays(params_);
  p0_ = kinect2_test::makeP0Answer(11);
  const kinect2_test::Scene scene = kinect2_test::makeTestScene(rays);
  // One rendering of the forward model (the expensive part, above all under qemu); the other cached frames
  // are that frame with a different block of pixels blanked in every image (codes 0: no signal), so that
  // frames of different sequences decode differently and a mixed-up or stale frame is seen.
  kinect2_test::SensorModel m;
  m.seed = 100;
  raw_.push_back(kinect2_test::renderRaw(scene, rays, p0_, m));
  const uint32_t k = config_.cache_frames == 0 ? 1 : config_.cache_frames;
  for (uint32_t i = 1; i < k; ++i) {
    std::vector<uint8_t> r = raw_[0];
    const uint32_t x0 = (i * 96u) % (k2::kWidth - 64u), y0 = (i * 80u) % (k2::kHeight - 64u);
    for (uint32_t img = 0; img < k2::kImagesPerFrame; ++img)
      for (uint32_t y = y0; y < y0 + 64u; ++y)
        for (uint32_t x = x0; x < x0 + 64u; ++x)
          k2::writeCode(r.data() + std::size_t{img} * k2::kImageBytes, k2::rawSampleBit(x, y), 0);
    raw_.push_back(std::move(r));
  }
  tx_.reserve(std::size_t{k2::kSubPacketBytes} * k2::kImagesPerFrame);

  testbed_ = umockdev_testbed_new();
  if (testbed_ == nullptr) {
    std::snprintf(error_, sizeof error_, "umockdev_testbed_new failed");
    return;
  }
  handler_ = umockdev_ioctl_base_new();
  g_signal_connect_after(handler_, "handle-ioctl", G_CALLBACK(&Kinect2Emulator::handleIoctlThunk), this);
  GError* err = nullptr;
  if (!umockdev_testbed_attach_ioctl(testbed_, kDevNode, handler_, &err)) {
    std::snprintf(error_, sizeof error_, "attach_ioctl: %s", err ? err->message : "?");
    if (err) g_error_free(err);
    return;
  }
  char rec[2048];
  sysfsRecord(config_.product_id, rec, sizeof rec);
  if (!umockdev_testbed_add_from_string(testbed_, rec, &err)) {
    std::snprintf(error_, sizeof error_, "add_from_string: %s", err ? err->message : "?");
    if (err) g_error_free(err);
    return;
  }
  ok_ = true;
}

Kinect2Emulator::~Kinect2Emulator() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (Urb& u : done_) umockdev_ioctl_data_unref(u.data);
    for (Urb& u : bulk_in_) umockdev_ioctl_data_unref(u.data);
    for (Urb& u : iso_) umockdev_ioctl_data_unref(u.data);
    for (Urb& u : control_) umockdev_ioctl_data_unref(u.data);
    done_.clear();
    bulk_in_.clear();
    iso_.clear();
    control_.clear();
  }
  if (testbed_ != nullptr) (void)umockdev_testbed_detach_ioctl(testbed_, kDevNode, nullptr);
  if (handler_ != nullptr) g_object_unref(handler_);
  if (testbed_ != nullptr) g_object_unref(testbed_);
}

int64_t Kinect2Emulator::nowNs() const {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

void Kinect2Emulator::clearLink() {
  stats_.isoch_delay_ns = -1;
  stats_.u1_enabled = stats_.u2_enabled = false;
  link_log_.clear();
}

std::vector<uint32_t> Kinect2Emulator::linkLog() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return link_log_;
}

Kinect2EmulatorStats Kinect2Emulator::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  Kinect2EmulatorStats s = stats_;
  s.depth_alt = alt_;
  return s;
}

namespace {
// The isochronous packet descriptors follow the URB in the client's memory (same process: written in place).
usbdevfs_iso_packet_desc* isoDescs(UMockdevIoctlData* d) {
  auto* client = reinterpret_cast<usbdevfs_urb*>(static_cast<uintptr_t>(d->client_addr));
  return client->iso_frame_desc;
}
void failIso(UMockdevIoctlData* d, int status) {
  const auto* urb = reinterpret_cast<const usbdevfs_urb*>(d->data);
  usbdevfs_iso_packet_desc* desc = isoDescs(d);
  for (int i = 0; i < urb->number_of_packets; ++i) {
    desc[i].actual_length = 0;
    desc[i].status = static_cast<unsigned int>(status);
  }
}
}  // namespace

void Kinect2Emulator::unplugAndRemove() {
  unplug();
  // The kernel's uevent, as libusb's hotplug monitor sees it (umockdev's netlink emulation).
  if (ok_) umockdev_testbed_uevent(testbed_, kSysPath, "remove");
}

void Kinect2Emulator::replugAndAdd() {
  replug();
  if (ok_) umockdev_testbed_uevent(testbed_, kSysPath, "add");
}

void Kinect2Emulator::unplug() {
  std::lock_guard<std::mutex> lock(mutex_);
  present_ = false;
  streaming_ = false;
  for (std::deque<Urb>* q : {&bulk_in_, &iso_, &control_}) {
    for (Urb& u : *q) {
      u.status = -ESHUTDOWN;
      u.actual = 0;
      if (q == &iso_) failIso(u.data, -ESHUTDOWN);
      done_.push_back(u);
    }
    q->clear();
  }
  answers_.clear();
  packets_.clear();
  next_packet_ = 0;
}

void Kinect2Emulator::replug() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    clearLink();
    present_ = true;
    streaming_ = false;
    stalled_ = false;
    alt_ = 0;
  }
}

void Kinect2Emulator::stall() {
  std::lock_guard<std::mutex> lock(mutex_);
  stalled_ = true;
}

void Kinect2Emulator::resetFaults() {
  pending_cmd_timeouts_ = 0;
  pending_drop_ = 0;
  pending_short_ = 0;
  pending_miss_ = 0;
  pending_footer_ = 0;
  std::lock_guard<std::mutex> lock(mutex_);
  for (Urb& u : done_) umockdev_ioctl_data_unref(u.data);
  for (Urb& u : bulk_in_) umockdev_ioctl_data_unref(u.data);
  for (Urb& u : iso_) umockdev_ioctl_data_unref(u.data);
  for (Urb& u : control_) umockdev_ioctl_data_unref(u.data);
  done_.clear();
  bulk_in_.clear();
  iso_.clear();
  control_.clear();
  clearLink();
  pending_ctl_timeouts_ = 0;
  pending_ctl_stalls_ = 0;
  answers_.clear();
  packets_.clear();
  next_packet_ = 0;
  present_ = true;
  streaming_ = false;
  stalled_ = false;
  alt_ = 0;
  stats_ = Kinect2EmulatorStats{};
}

int Kinect2Emulator::handleIoctlThunk(UMockdevIoctlBase*, UMockdevIoctlClient* client, void* self) {
  return static_cast<Kinect2Emulator*>(self)->handleIoctl(client) ? TRUE : FALSE;
}

void Kinect2Emulator::completeReap(UMockdevIoctlClient* client, UMockdevIoctlData* arg, Urb& u) {
  auto* urb = reinterpret_cast<usbdevfs_urb*>(u.data->data);
  urb->status = u.status;
  urb->actual_length = u.actual;
  UMockdevIoctlData* ptr = umockdev_ioctl_data_resolve(arg, 0, sizeof(void*), nullptr);
  umockdev_ioctl_data_set_ptr(ptr, 0, u.data);
  umockdev_ioctl_client_complete(client, 0, 0);
  umockdev_ioctl_data_unref(ptr);
  umockdev_ioctl_data_unref(u.data);
}

bool Kinect2Emulator::handleIoctl(UMockdevIoctlClient* client) {
  const unsigned long request = umockdev_ioctl_client_get_request(client);
  UMockdevIoctlData* arg = umockdev_ioctl_client_get_arg(client);
  std::lock_guard<std::mutex> lock(mutex_);
  auto gone = [&] {
    umockdev_ioctl_client_complete(client, -1, ENODEV);
    return true;
  };
  switch (request) {
    case USBDEVFS_GET_CAPABILITIES: {
      if (!present_) return gone();
      UMockdevIoctlData* d = umockdev_ioctl_data_resolve(arg, 0, sizeof(uint32_t), nullptr);
      const uint32_t caps = USBDEVFS_CAP_NO_PACKET_SIZE_LIM | USBDEVFS_CAP_REAP_AFTER_DISCONNECT;
      std::memcpy(d->data, &caps, sizeof caps);
      umockdev_ioctl_client_complete(client, 0, 0);
      umockdev_ioctl_data_unref(d);
      return true;
    }
    case USBDEVFS_CLAIMINTERFACE:
    case USBDEVFS_RELEASEINTERFACE:
    case USBDEVFS_CLEAR_HALT:
    case USBDEVFS_RESETEP:
      if (!present_) return gone();
      if (request == USBDEVFS_CLAIMINTERFACE) ++stats_.claims;
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    case USBDEVFS_SETINTERFACE: {
      if (!present_) return gone();
      UMockdevIoctlData* d = umockdev_ioctl_data_resolve(arg, 0, sizeof(usbdevfs_setinterface), nullptr);
      usbdevfs_setinterface si{};
      std::memcpy(&si, d->data, sizeof si);
      umockdev_ioctl_data_unref(d);
      if (si.interface != 1 || si.altsetting > 1) {
        umockdev_ioctl_client_complete(client, -1, EINVAL);
        return true;
      }
      alt_ = static_cast<uint8_t>(si.altsetting);
      ++stats_.alt_settings;
      link_log_.push_back(0x100u << 16 | alt_);
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    }
    case USBDEVFS_RESET:
      if (!present_) return gone();
      ++stats_.port_resets;
      clearLink();  // a port reset takes the link back to its defaults
      streaming_ = false;
      stalled_ = false;
      alt_ = 0;
      answers_.clear();
      packets_.clear();
      next_packet_ = 0;
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    case USBDEVFS_SUBMITURB: {
      if (!present_) return gone();
      Urb u;
      u.data = umockdev_ioctl_data_resolve(arg, 0, sizeof(usbdevfs_urb), nullptr);
      if (u.data == nullptr) {
        umockdev_ioctl_client_complete(client, -1, EFAULT);
        return true;
      }
      const auto* urb = reinterpret_cast<const usbdevfs_urb*>(u.data->data);
      if (urb->type == USBDEVFS_URB_TYPE_BULK && urb->endpoint == k2::kCommandOutEndpoint) {
        handleCommand(static_cast<const uint8_t*>(urb->buffer), static_cast<std::size_t>(urb->buffer_length));
        u.status = 0;
        u.actual = urb->buffer_length;
        done_.push_back(u);
      } else if (urb->type == USBDEVFS_URB_TYPE_BULK && urb->endpoint == k2::kCommandInEndpoint) {
        bulk_in_.push_back(u);
      } else if (urb->type == USBDEVFS_URB_TYPE_CONTROL && urb->endpoint == 0 && urb->buffer_length >= 8) {
        handleControl(u);
      } else if (urb->type == USBDEVFS_URB_TYPE_ISO && urb->endpoint == k2::kDepthIsoEndpoint && alt_ == 1 &&
                 urb->number_of_packets > 0) {
        ++stats_.iso_urbs;
        iso_.push_back(u);
      } else {
        umockdev_ioctl_data_unref(u.data);
        umockdev_ioctl_client_complete(client, -1, EINVAL);
        return true;
      }
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    }
    case USBDEVFS_REAPURB:
    case USBDEVFS_REAPURBNDELAY: {
      if (!done_.empty()) {
        Urb u = done_.front();
        done_.pop_front();
        if (u.status == -ESHUTDOWN) ++stats_.unplugged_reaps;
        completeReap(client, arg, u);
        return true;
      }
      if (present_ && !bulk_in_.empty() && fillBulkIn(bulk_in_.front())) {
        Urb u = bulk_in_.front();
        bulk_in_.pop_front();
        completeReap(client, arg, u);
        return true;
      }
      if (present_ && !iso_.empty() && fillIso(iso_.front())) {
        Urb u = iso_.front();
        iso_.pop_front();
        completeReap(client, arg, u);
        return true;
      }
      if (!present_) ++stats_.unplugged_reaps;
      umockdev_ioctl_client_complete(client, -1, present_ ? EAGAIN : ENODEV);
      return true;
    }
    case USBDEVFS_DISCARDURB: {
      const unsigned long addr = reinterpret_cast<unsigned long>(*reinterpret_cast<void**>(arg->data));
      for (std::deque<Urb>* q : {&bulk_in_, &iso_, &control_}) {
        for (auto it = q->begin(); it != q->end(); ++it) {
          if (it->data->client_addr != addr) continue;
          Urb u = *it;
          q->erase(it);
          u.status = -ENOENT;
          u.actual = 0;
          if (q == &iso_) {
            failIso(u.data, -ENOENT);
            ++stats_.iso_discards;
          } else {
            ++stats_.bulk_discards;
          }
          done_.push_back(u);
          umockdev_ioctl_client_complete(client, 0, 0);
          return true;
        }
      }
      umockdev_ioctl_client_complete(client, -1, EINVAL);
      return true;
    }
    default:
      return false;  // unknown to this device: umockdev answers ENOTTY
  }
}

void Kinect2Emulator::handleCommand(const uint8_t* d, std::size_t n) {
  // A new command ends whatever the previous one left unread (a command the host gave up on).
  answers_.clear();
  if (n < k2::kCommandHeaderBytes || rd32(d) != k2::kCommandMagic) return;
  ++stats_.commands;
  const uint32_t seq = rd32(d + 4), max_answer = rd32(d + 8), cmd = rd32(d + 12);
  const uint32_t param = n >= k2::kCommandHeaderBytes + 4 ? rd32(d + 20) : 0;
  if (pending_cmd_timeouts_.load() > 0) {
    pending_cmd_timeouts_.fetch_sub(1);
    return;  // never answered: the host's transfer times out
  }
  std::vector<uint8_t> ans;
  switch (cmd) {
    case k2::kCmdReadFirmwareVersions: {
      ans.assign(7 * 16, 0);
      const uint32_t v[3] = {(2u << 16) | 3u, 4u, 5u};
      std::memcpy(&ans[3 * 16], v, sizeof v);
      break;
    }
    case k2::kCmdReadDataPage:
      if (param == k2::kPageSerial) {
        for (const char* c = config_.serial; *c; ++c) {
          ans.push_back(static_cast<uint8_t>(*c));
          ans.push_back(0);
        }
        ans.push_back(0);
        ans.push_back(0);
      } else if (param == k2::kPageDepthParams) {
        ans.assign(k2::kDepthParamsBytes, 0);
        k2::encodeDepthParams(params_, ans.data());
      } else if (param == k2::kPageP0Tables) {
        ans = p0_;
      }
      break;
    case k2::kCmdSetStreaming:
      if (param != 0 && !(stats_.isoch_delay_ns >= 0 && stats_.u1_enabled && stats_.u2_enabled)) {
        ++stats_.link_missing;  // answered, but no stream without the link settings
      } else if (param != 0) {
        ++stats_.stream_starts;
        streaming_ = true;
        stalled_ = false;
        packets_.clear();
        next_packet_ = 0;
        next_frame_ns_ = nowNs();
      } else {
        ++stats_.stream_stops;
        streaming_ = false;
      }
      break;
    case k2::kCmdStop:
      streaming_ = false;
      break;
    default:
      break;
  }
  if (ans.size() > max_answer) ans.resize(max_answer);
  if (!ans.empty()) answers_.push_back(std::move(ans));
  std::vector<uint8_t> done(k2::kCompletionBytes);
  k2::encodeCompletion(seq, done.data());
  answers_.push_back(std::move(done));
}

// A standard request without a data stage on the default pipe: SET_ISOCH_DELAY and SET_FEATURE (U1/U2
// enable) are what the sensor's start-up sends; anything else stalls, as a device does with a request it
// does not know.
void Kinect2Emulator::handleControl(Urb& u) {
  const auto* urb = reinterpret_cast<const usbdevfs_urb*>(u.data->data);
  const auto* setup = static_cast<const uint8_t*>(urb->buffer);
  const uint8_t type = setup[0], request = setup[1];
  const uint16_t value = static_cast<uint16_t>(setup[2] | (setup[3] << 8));
  const uint16_t index = static_cast<uint16_t>(setup[4] | (setup[5] << 8));
  const uint16_t length = static_cast<uint16_t>(setup[6] | (setup[7] << 8));
  if (pending_ctl_timeouts_.load() > 0) {
    pending_ctl_timeouts_.fetch_sub(1);
    control_.push_back(u);  // never completed: the host cancels it at its timeout
    return;
  }
  u.actual = 0;
  u.status = -EPIPE;
  if (pending_ctl_stalls_.load() > 0) {
    pending_ctl_stalls_.fetch_sub(1);
  } else if (type == 0x00 && index == 0 && length == 0 && request == k2::kRequestSetIsochDelay) {
    stats_.isoch_delay_ns = value;
    u.status = 0;
  } else if (type == 0x00 && index == 0 && length == 0 && request == k2::kRequestSetFeature &&
             (value == k2::kFeatureU1Enable || value == k2::kFeatureU2Enable)) {
    (value == k2::kFeatureU1Enable ? stats_.u1_enabled : stats_.u2_enabled) = true;
    u.status = 0;
  }
  if (u.status == 0) {
    ++stats_.controls;
    link_log_.push_back(uint32_t{request} << 16 | value);
  }
  done_.push_back(u);
}

bool Kinect2Emulator::fillBulkIn(Urb& u) {
  if (answers_.empty()) return false;
  const auto* urb = reinterpret_cast<const usbdevfs_urb*>(u.data->data);
  const std::vector<uint8_t>& m = answers_.front();
  const std::size_t cap = urb->buffer_length > 0 ? static_cast<std::size_t>(urb->buffer_length) : 0;
  const std::size_t n = m.size() < cap ? m.size() : cap;
  std::memcpy(urb->buffer, m.data(), n);
  answers_.pop_front();
  u.status = 0;
  u.actual = static_cast<int>(n);
  return true;
}

void Kinect2Emulator::nextFrame() {
  tx_.clear();
  packets_.clear();
  next_packet_ = 0;
  const std::vector<uint8_t>& raw = rawFrame(seq_);
  const int miss = pending_miss_.load() > 0 ? (pending_miss_.fetch_sub(1), 5) : -1;
  const int bad_footer = pending_footer_.load() > 0 ? (pending_footer_.fetch_sub(1), 6) : -1;
  const bool drop = pending_drop_.load() > 0 && (pending_drop_.fetch_sub(1), true);
  const bool cut = pending_short_.load() > 0 && (pending_short_.fetch_sub(1), true);
  const uint32_t pb = config_.packet_bytes;
  for (uint32_t k = 0; k < k2::kImagesPerFrame; ++k) {
    if (static_cast<int>(k) == miss) continue;
    const std::size_t start = tx_.size();
    tx_.insert(tx_.end(), raw.begin() + std::ptrdiff_t{k} * k2::kImageBytes,
               raw.begin() + std::ptrdiff_t{k + 1} * k2::kImageBytes);
    k2::SubPacketFooter f;
    f.magic1 = 0x00000009u;
    f.timestamp = seq_ * 2700u + k;
    f.sequence = seq_;
    f.subsequence = k;
    f.length = k2::kImageBytes + (static_cast<int>(k) == bad_footer ? 8u : 0u);
    uint8_t footer[k2::kFooterBytes];
    k2::encodeFooter(f, footer);
    tx_.insert(tx_.end(), footer, footer + sizeof footer);
    // The sub-packet in packets of the endpoint's size, the last one shorter.
    uint32_t index = 0;
    for (std::size_t off = start; off < tx_.size(); off += pb, ++index) {
      Packet p;
      p.off = static_cast<uint32_t>(off);
      p.len = static_cast<uint32_t>(tx_.size() - off < pb ? tx_.size() - off : pb);
      if (drop && k == 3 && index == 2) {
        p.status = -EXDEV;  // the host controller missed it
        p.len = 0;
      }
      if (cut && k == 2 && index == 1) p.len /= 2;
      packets_.push_back(p);
    }
  }
  ++seq_;
  ++stats_.frames_sent;
  next_frame_ns_ = nowNs() + config_.frame_interval_ns;
}

bool Kinect2Emulator::fillIso(Urb& u) {
  if (!streaming_ || stalled_ || alt_ != 1) return false;
  if (next_packet_ >= packets_.size()) {
    if (nowNs() < next_frame_ns_) return false;  // nothing to send yet: the URB stays pending
    nextFrame();
  }
  const auto* urb = reinterpret_cast<const usbdevfs_urb*>(u.data->data);
  usbdevfs_iso_packet_desc* desc = isoDescs(u.data);
  auto* buf = static_cast<uint8_t*>(urb->buffer);
  std::size_t off = 0;
  int total = 0;
  for (int i = 0; i < urb->number_of_packets; ++i) {
    const unsigned int room = desc[i].length;
    desc[i].actual_length = 0;
    desc[i].status = 0;
    if (next_packet_ < packets_.size()) {
      // After a frame's last packet, the rest of the URB stays empty (empty packets: a boundary).
      const Packet& p = packets_[next_packet_++];
      const uint32_t n = p.len < room ? p.len : room;
      if (p.status != 0) {
        desc[i].status = static_cast<unsigned int>(p.status);
      } else {
        std::memcpy(buf + off, tx_.data() + p.off, n);
        desc[i].actual_length = n;
        total += static_cast<int>(n);
      }
    }
    off += room;
  }
  u.status = 0;
  u.actual = total;
  return true;
}

}  // namespace emu
