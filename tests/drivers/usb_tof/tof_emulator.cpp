#include "tests/reserved_frame.hpp"
#include "tests/drivers/usb_tof/tof_emulator.hpp"

#include <errno.h>
#include <linux/usbdevice_fs.h>

#include <cstddef>
#include <cstdio>
#include <cstring>
#include <memory>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"

namespace emu {

namespace dp = drv::usbtof;

namespace {

constexpr uint32_t kMaxGarbage = 64 * 1024;
constexpr uint32_t kAbsurdJunk = 100;

// The sysfs record libusb enumerates: device descriptor (VID 1209, PID b7c0, no string indices), one
// configuration with one vendor-class interface and one bulk IN endpoint 0x81 of 512 bytes.
constexpr const char* kDescriptors =
    "12010002000000400912c0b7000100000001"  // device
    "0902190001010080fa"                    // configuration 1, 25 bytes in all
    "0904000001ff000000"                    // interface 0, vendor class, one endpoint
    "07058102000200";                       // bulk IN 0x81, 512 bytes

}  // namespace

TofEmulator::TofEmulator(const EmulatorConfig& config) : UsbfsEmulator(RemoveRecord::Yes), config_(config) {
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

  attach(sysfsRecord(480, kDescriptors));
}

TofEmulator::~TofEmulator() {
  detach();
  std::lock_guard<std::mutex> lock(mutex_);
  release(bulk_);
}

EmulatorStats TofEmulator::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  EmulatorStats s = stats_;
  s.claims = counters_.claims;
  s.clear_halts = counters_.clear_halts;
  s.port_resets = counters_.port_resets;
  s.unplugged_reaps = counters_.unplugged_reaps;
  return s;
}

void TofEmulator::clearTx() {
  tx_.clear();
  tx_pos_ = 0;
  zlp_due_ = false;
}

void TofEmulator::onUnplug() {
  endAll(bulk_, -ESHUTDOWN);
  clearTx();
}

void TofEmulator::onPortReset() { clearTx(); }

void TofEmulator::resetFaults() {
  pending_short_.clear();
  pending_crc_.clear();
  pending_header_.clear();
  pending_garbage_.clear();
  pending_absurd_.clear();
  pending_jump_.clear();
  std::lock_guard<std::mutex> lock(mutex_);
  // URBs of an earlier client (a cancel that was never answered) must never be filled: their memory is gone.
  resetBase();
  release(bulk_);
  clearTx();
  ignore_discards_ = false;
  stats_ = EmulatorStats{};
}

void TofEmulator::ignoreDiscards(bool on) {
  std::lock_guard<std::mutex> lock(mutex_);
  ignore_discards_ = on;
}

bool TofEmulator::onSubmit(Urb& u) {
  const usbdevfs_urb* urb = u.urb();
  if (urb->type == USBDEVFS_URB_TYPE_CONTROL && urb->buffer_length >= 8) {
    handleControl(u);
    done_.push_back(u);
  } else if (urb->type == USBDEVFS_URB_TYPE_BULK && urb->endpoint == dp::kBulkInEndpoint) {
    bulk_.push_back(u);
  } else {
    return false;
  }
  return true;
}

bool TofEmulator::reapPending(Urb& out) {
  auto it = firstOwned(bulk_);  // the oldest of the reaping file (another file's is a closed one's)
  if (it == bulk_.end() || !fillBulk(*it)) return false;
  out = *it;
  bulk_.erase(it);
  return true;
}

UsbfsEmulator::Discard TofEmulator::onDiscard(unsigned long client_addr) {
  for (const Urb& u : bulk_)
    if (u.clientAddr() == client_addr && owned(u) && ignore_discards_) return Discard::Ignored;  // never completed
  Urb u;
  if (!take(bulk_, client_addr, u)) return Discard::NotFound;
  u.status = -ENOENT;
  u.actual = 0;
  done_.push_back(u);
  ++stats_.discards;
  return Discard::Ended;
}

void TofEmulator::handleControl(Urb& u) {
  const usbdevfs_urb* urb = u.urb();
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
      clearTx();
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
    default: return stallIt();
  }
}

bool TofEmulator::fillBulk(Urb& u) {
  if (!streaming_ || stalled_) return false;
  const usbdevfs_urb* urb = u.urb();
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
  uint32_t garbage = pending_garbage_.takeAll();
  if (garbage > kMaxGarbage) garbage = kMaxGarbage;
  for (uint32_t i = 0; i < garbage; ++i) {
    uint8_t b = rnd();
    if (b == 0x42) b = 0x43;  // no chance magic: the garbage count stays exact
    tx_.push_back(b);
  }
  uint8_t hdr[dp::kHeaderSize];
  if (pending_absurd_.take()) {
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
  seq_ += pending_jump_.takeAll();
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
  if (pending_header_.take()) {
    hdr[10] ^= 0x01;  // in the sequence field: only the header CRC can tell
  }
  const size_t frame_start = tx_.size();
  tx_.insert(tx_.end(), hdr, hdr + sizeof hdr);
  tx_.insert(tx_.end(), payload.begin(), payload.end());
  if (pending_crc_.take()) {
    tx_[frame_start + dp::kHeaderSize + payload.size() / 2] ^= 0x10;
  }
  if (pending_short_.take()) {
    tx_.resize(frame_start + dp::kHeaderSize + payload.size() / 3 + 7);  // ends in a short packet
  }
  ++seq_;
  ++stats_.frames_sent;
  next_frame_ns_ = nowNs() + config_.min_frame_interval_ns;
}

}  // namespace emu
