#include "tests/reserved_frame.hpp"
#include "tests/drivers/usb_tof/tof_emulator.hpp"

#include <errno.h>
#include <linux/ioctl.h>
#include <linux/usbdevice_fs.h>
#include <time.h>
#include <umockdev.h>

#include <cstddef>
#include <cstdio>
#include <cstring>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"

namespace emu {

namespace dp = drv::usbtof;

namespace {

constexpr const char* kDevNode = "/dev/bus/usb/001/001";
constexpr uint32_t kMaxGarbage = 64 * 1024;
constexpr uint32_t kAbsurdJunk = 100;

// The sysfs record libusb enumerates: device descriptor (VID 1209, PID b7c0, no string indices), one
// configuration with one vendor-class interface and one bulk IN endpoint 0x81 of 512 bytes.
constexpr const char* kSysfs =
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
    "A: speed=480\\n\n"
    "H: descriptors="
    "12010002000000400912c0b7000100000001"  // device
    "0902190001010080fa"                    // configuration 1, 25 bytes in all
    "0904000001ff000000"                    // interface 0, vendor class, one endpoint
    "07058102000200\n";                     // bulk IN 0x81, 512 bytes

}  // namespace

TofEmulator::TofEmulator(const EmulatorConfig& config) : config_(config) {
  // Render the frame cache with the simulated scene (start-up work; the sim object is large: heap).
  drv::ManualClock clock;
  auto sim = std::make_unique<drv::sim::SimTofCamera>(drv::sim::SimConfig{}, clock);
  info_ = sim->info();
  std::snprintf(info_.serial, sizeof info_.serial, "%s", config_.serial);
  std::snprintf(info_.firmware, sizeof info_.firmware, "%s", "emu-1.0");
  auto frame = testutil::reservedFrame();
  const uint32_t k = config_.cache_frames == 0 ? 1 : config_.cache_frames;
  const uint32_t payload = dp::payloadBytes(dp::kPlanesAll, info_.width, info_.height);
  for (uint32_t i = 0; i < k; ++i) {
    sim->render(config_.first_scene_frame + i * config_.scene_frame_step, *frame, nullptr);
    std::vector<uint8_t> p(payload);
    if (dp::encodePayload(*frame, dp::kPlanesAll, p.data(), payload) != payload) {
      std::snprintf(error_, sizeof error_, "payload encoding failed");
      return;
    }
    cache_payload_.push_back(std::move(p));
    cache_crc_.push_back(dp::frameContentCrc(*frame));
  }
  tx_.reserve(kMaxGarbage + 2 * dp::kHeaderSize + kAbsurdJunk + payload);

  testbed_ = umockdev_testbed_new();
  if (testbed_ == nullptr) {
    std::snprintf(error_, sizeof error_, "umockdev_testbed_new failed");
    return;
  }
  handler_ = umockdev_ioctl_base_new();
  g_signal_connect_after(handler_, "handle-ioctl", G_CALLBACK(&TofEmulator::handleIoctlThunk), this);
  GError* err = nullptr;
  if (!umockdev_testbed_attach_ioctl(testbed_, kDevNode, handler_, &err)) {
    std::snprintf(error_, sizeof error_, "attach_ioctl: %s", err ? err->message : "?");
    if (err) g_error_free(err);
    return;
  }
  if (!umockdev_testbed_add_from_string(testbed_, kSysfs, &err)) {
    std::snprintf(error_, sizeof error_, "add_from_string: %s", err ? err->message : "?");
    if (err) g_error_free(err);
    return;
  }
  ok_ = true;
}

TofEmulator::~TofEmulator() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (Urb& u : done_) umockdev_ioctl_data_unref(u.data);
    for (Urb& u : bulk_) umockdev_ioctl_data_unref(u.data);
    done_.clear();
    bulk_.clear();
  }
  if (testbed_ != nullptr) (void)umockdev_testbed_detach_ioctl(testbed_, kDevNode, nullptr);
  if (handler_ != nullptr) g_object_unref(handler_);
  if (testbed_ != nullptr) g_object_unref(testbed_);
}

int64_t TofEmulator::nowNs() const {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

EmulatorStats TofEmulator::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

void TofEmulator::unplug() {
  std::lock_guard<std::mutex> lock(mutex_);
  present_ = false;
  streaming_ = false;
  for (Urb& u : bulk_) {
    u.status = -ESHUTDOWN;
    u.actual = 0;
    done_.push_back(u);
  }
  bulk_.clear();
  tx_.clear();
  tx_pos_ = 0;
  zlp_due_ = false;
}

void TofEmulator::replug() {
  std::lock_guard<std::mutex> lock(mutex_);
  present_ = true;
  streaming_ = false;
  stalled_ = false;
}

void TofEmulator::resetFaults() {
  pending_short_ = 0;
  pending_crc_ = 0;
  pending_header_ = 0;
  pending_garbage_ = 0;
  pending_absurd_ = 0;
  pending_jump_ = 0;
  std::lock_guard<std::mutex> lock(mutex_);
  // URBs of an earlier client (a cancel that was never answered) must never be filled: their memory is gone.
  for (Urb& u : done_) umockdev_ioctl_data_unref(u.data);
  for (Urb& u : bulk_) umockdev_ioctl_data_unref(u.data);
  done_.clear();
  bulk_.clear();
  tx_.clear();
  tx_pos_ = 0;
  zlp_due_ = false;
  present_ = true;
  streaming_ = false;
  stalled_ = false;
  ignore_discards_ = false;
  stats_ = EmulatorStats{};
}

void TofEmulator::unplugAndRemove() {
  unplug();
  umockdev_testbed_uevent(testbed_, "/sys/devices/usb1", "remove");
  umockdev_testbed_remove_device(testbed_, "/sys/devices/usb1");
}

void TofEmulator::replugAndAdd() {
  replug();
  GError* err = nullptr;
  if (!umockdev_testbed_add_from_string(testbed_, kSysfs, &err)) {
    std::fprintf(stderr, "emulator: re-adding the device failed: %s\n", err ? err->message : "?");
    if (err) g_error_free(err);
    return;
  }
  umockdev_testbed_uevent(testbed_, "/sys/devices/usb1", "add");
}

void TofEmulator::ignoreDiscards(bool on) {
  std::lock_guard<std::mutex> lock(mutex_);
  ignore_discards_ = on;
}

void TofEmulator::stall() {
  std::lock_guard<std::mutex> lock(mutex_);
  stalled_ = true;
}

int TofEmulator::handleIoctlThunk(UMockdevIoctlBase*, UMockdevIoctlClient* client, void* self) {
  return static_cast<TofEmulator*>(self)->handleIoctl(client) ? TRUE : FALSE;
}

void TofEmulator::completeReap(UMockdevIoctlClient* client, UMockdevIoctlData* arg, Urb& u) {
  auto* urb = reinterpret_cast<usbdevfs_urb*>(u.data->data);
  urb->status = u.status;
  urb->actual_length = u.actual;
  UMockdevIoctlData* ptr = umockdev_ioctl_data_resolve(arg, 0, sizeof(void*), nullptr);
  umockdev_ioctl_data_set_ptr(ptr, 0, u.data);
  umockdev_ioctl_client_complete(client, 0, 0);
  umockdev_ioctl_data_unref(ptr);
  umockdev_ioctl_data_unref(u.data);
}

bool TofEmulator::handleIoctl(UMockdevIoctlClient* client) {
  const unsigned long request = umockdev_ioctl_client_get_request(client);
  UMockdevIoctlData* arg = umockdev_ioctl_client_get_arg(client);
  std::lock_guard<std::mutex> lock(mutex_);
  switch (request) {
    case USBDEVFS_GET_CAPABILITIES: {
      if (!present_) {
        umockdev_ioctl_client_complete(client, -1, ENODEV);
        return true;
      }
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
      if (!present_) {
        umockdev_ioctl_client_complete(client, -1, ENODEV);
        return true;
      }
      if (request == USBDEVFS_CLAIMINTERFACE) ++stats_.claims;
      if (request == USBDEVFS_CLEAR_HALT) ++stats_.clear_halts;
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    case USBDEVFS_RESET:
      if (!present_) {
        umockdev_ioctl_client_complete(client, -1, ENODEV);
        return true;
      }
      ++stats_.port_resets;
      streaming_ = false;
      stalled_ = false;
      tx_.clear();
      tx_pos_ = 0;
      zlp_due_ = false;
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    case USBDEVFS_SUBMITURB: {
      if (!present_) {
        umockdev_ioctl_client_complete(client, -1, ENODEV);
        return true;
      }
      Urb u;
      u.data = umockdev_ioctl_data_resolve(arg, 0, sizeof(usbdevfs_urb), nullptr);
      if (u.data == nullptr) {
        umockdev_ioctl_client_complete(client, -1, EFAULT);
        return true;
      }
      const auto* urb = reinterpret_cast<const usbdevfs_urb*>(u.data->data);
      if (urb->type == USBDEVFS_URB_TYPE_CONTROL && urb->buffer_length >= 8) {
        handleControl(u);
        done_.push_back(u);
      } else if (urb->type == USBDEVFS_URB_TYPE_BULK && urb->endpoint == dp::kBulkInEndpoint) {
        bulk_.push_back(u);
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
      if (present_ && !bulk_.empty() && fillBulk(bulk_.front())) {
        Urb u = bulk_.front();
        bulk_.pop_front();
        completeReap(client, arg, u);
        return true;
      }
      if (!present_) ++stats_.unplugged_reaps;
      umockdev_ioctl_client_complete(client, -1, present_ ? EAGAIN : ENODEV);
      return true;
    }
    case USBDEVFS_DISCARDURB: {
      const unsigned long addr = reinterpret_cast<unsigned long>(*reinterpret_cast<void**>(arg->data));
      for (auto it = bulk_.begin(); it != bulk_.end(); ++it) {
        if (it->data->client_addr == addr && ignore_discards_) {
          umockdev_ioctl_client_complete(client, 0, 0);  // accepted, never completed
          return true;
        }
        if (it->data->client_addr == addr) {
          Urb u = *it;
          bulk_.erase(it);
          u.status = -ENOENT;
          u.actual = 0;
          done_.push_back(u);
          ++stats_.discards;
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

void TofEmulator::handleControl(Urb& u) {
  const auto* urb = reinterpret_cast<const usbdevfs_urb*>(u.data->data);
  // Same address space as the client: the setup packet and data stage are read and written in place.
  auto* buf = static_cast<uint8_t*>(urb->buffer);
  const uint8_t type = buf[0];
  const uint8_t req = buf[1];
  const uint16_t value = static_cast<uint16_t>(buf[2] | (buf[3] << 8));
  const uint16_t length = static_cast<uint16_t>(buf[6] | (buf[7] << 8));
  u.status = 0;
  u.actual = 0;
  auto stallIt = [&] {
    u.status = -EPIPE;
    ++stats_.stalled_requests;
  };
  auto inRange = [](uint16_t v, uint16_t lo, uint16_t hi) { return v >= lo && v <= hi; };
  if (type == dp::kRequestTypeIn && req == static_cast<uint8_t>(dp::Request::GetInfo)) {
    if (length < dp::kInfoSize || urb->buffer_length < static_cast<int>(8 + dp::kInfoSize)) return stallIt();
    dp::encodeInfo(info_, buf + 8);
    u.actual = static_cast<int>(dp::kInfoSize);
    return;
  }
  if (type != dp::kRequestTypeOut) return stallIt();
  switch (static_cast<dp::Request>(req)) {
    case dp::Request::SetIntegrationTime:
      if (!inRange(value, dp::kIntegrationUsMin, dp::kIntegrationUsMax)) return stallIt();
      stats_.integration_us = value;
      return;
    case dp::Request::SetModulation:
      if (!inRange(value, dp::kModulation100kHzMin, dp::kModulation100kHzMax)) return stallIt();
      stats_.modulation_100khz = value;
      return;
    case dp::Request::SetFramePeriod:
      if (!inRange(value, dp::kFramePeriodMsMin, dp::kFramePeriodMsMax)) return stallIt();
      stats_.frame_period_ms = value;
      return;
    case dp::Request::Start:
      ++stats_.starts;
      streaming_ = true;
      stalled_ = false;
      seq_ = 0;
      tx_.clear();
      tx_pos_ = 0;
      zlp_due_ = false;
      t_start_ns_ = nowNs();
      next_frame_ns_ = t_start_ns_;
      return;
    case dp::Request::Stop:
      ++stats_.stops;
      streaming_ = false;
      return;
    case dp::Request::Reset:
      ++stats_.vendor_resets;
      streaming_ = false;
      stalled_ = false;
      return;
    default:
      return stallIt();
  }
}

bool TofEmulator::fillBulk(Urb& u) {
  if (!streaming_ || stalled_) return false;
  const auto* urb = reinterpret_cast<const usbdevfs_urb*>(u.data->data);
  if (zlp_due_) {
    zlp_due_ = false;
    u.status = 0;
    u.actual = 0;
    return true;
  }
  if (tx_pos_ >= tx_.size()) {
    if (nowNs() < next_frame_ns_) return false;
    nextFrame();
  }
  const size_t cap = urb->buffer_length > 0 ? static_cast<size_t>(urb->buffer_length) : 0;
  const size_t left = tx_.size() - tx_pos_;
  const size_t n = left < cap ? left : cap;
  std::memcpy(urb->buffer, tx_.data() + tx_pos_, n);
  tx_pos_ += n;
  // A transfer unit that ends exactly at a full URB is terminated by a zero-length packet.
  if (tx_pos_ == tx_.size() && n == cap) zlp_due_ = true;
  u.status = 0;
  u.actual = static_cast<int>(n);
  return true;
}

void TofEmulator::nextFrame() {
  auto rnd = [this] {
    rng_ ^= rng_ << 13;
    rng_ ^= rng_ >> 7;
    rng_ ^= rng_ << 17;
    return static_cast<uint8_t>(rng_ >> 24);
  };
  tx_.clear();
  tx_pos_ = 0;
  uint32_t garbage = pending_garbage_.exchange(0);
  if (garbage > kMaxGarbage) garbage = kMaxGarbage;
  for (uint32_t i = 0; i < garbage; ++i) {
    uint8_t b = rnd();
    if (b == 0x42) b = 0x43;  // no chance magic: the garbage count stays exact
    tx_.push_back(b);
  }
  uint8_t hdr[dp::kHeaderSize];
  if (pending_absurd_.load() > 0) {
    pending_absurd_.fetch_sub(1);
    dp::FrameHeader bad;
    bad.sequence = seq_;
    bad.width = info_.width;
    bad.height = info_.height;
    bad.planes = dp::kPlanesAll;
    bad.payload_length = 0xfffffff0u;
    dp::encodeHeader(bad, hdr);
    tx_.insert(tx_.end(), hdr, hdr + sizeof hdr);
    for (uint32_t i = 0; i < kAbsurdJunk; ++i) {
      uint8_t b = rnd();
      if (b == 0x42) b = 0x43;
      tx_.push_back(b);
    }
  }
  seq_ += pending_jump_.exchange(0);
  const std::vector<uint8_t>& payload = cache_payload_[seq_ % cache_payload_.size()];
  dp::FrameHeader h;
  h.sequence = seq_;
  h.timestamp_us = static_cast<uint64_t>((nowNs() - t_start_ns_) / 1000);
  h.width = info_.width;
  h.height = info_.height;
  h.planes = dp::kPlanesAll;
  h.payload_length = static_cast<uint32_t>(payload.size());
  h.payload_crc = dp::crc32Update(0, payload.data(), payload.size());
  dp::encodeHeader(h, hdr);
  if (pending_header_.load() > 0) {
    pending_header_.fetch_sub(1);
    hdr[10] ^= 0x01;  // in the sequence field: only the header CRC can tell
  }
  const size_t frame_start = tx_.size();
  tx_.insert(tx_.end(), hdr, hdr + sizeof hdr);
  tx_.insert(tx_.end(), payload.begin(), payload.end());
  if (pending_crc_.load() > 0) {
    pending_crc_.fetch_sub(1);
    tx_[frame_start + dp::kHeaderSize + payload.size() / 2] ^= 0x10;
  }
  if (pending_short_.load() > 0) {
    pending_short_.fetch_sub(1);
    tx_.resize(frame_start + dp::kHeaderSize + payload.size() / 3 + 7);  // ends in a short packet
  }
  ++seq_;
  ++stats_.frames_sent;
  next_frame_ns_ = nowNs() + config_.min_frame_interval_ns;
}

}  // namespace emu
