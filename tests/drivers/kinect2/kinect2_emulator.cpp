#include "tests/drivers/kinect2/kinect2_emulator.hpp"

#include <errno.h>
#include <linux/usbdevice_fs.h>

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

// The sysfs record libusb enumerates: a SuperSpeed device 045e:pppp with one configuration of two vendor
// interfaces, as the sensor has them: 0 with bulk IN 0x81, bulk OUT 0x02 (commands) and bulk IN 0x83
// (colour), and 1 (depth) with alternate setting 0 (isochronous IN 0x84 without bandwidth) and 1 (0x84
// streaming).
std::string kinectRecord(uint16_t pid) {
  char device[64];
  std::snprintf(device, sizeof device, "12010003000000095e04%02x%02x000100000001", pid & 0xff, pid >> 8);
  return UsbfsEmulator::sysfsRecord(5000, std::string(device) +     // device: USB 3.0, 045e:pid
                                              "0902470002010080fa"  // configuration 1, 71 bytes, two interfaces
                                              "0904000003ff000000"  // interface 0 alt 0, three endpoints
                                              "07058102000400"      // bulk IN 0x81
                                              "07050202000400"      // bulk OUT 0x02
                                              "07058302000400"      // bulk IN 0x83
                                              "0904010001ff000000"  // interface 1 alt 0
                                              "07058405000001"      // iso IN 0x84, no bandwidth
                                              "0904010101ff000000"  // interface 1 alt 1
                                              "07058405000401");    // iso IN 0x84, 1024 bytes
}

uint32_t rd32(const uint8_t* p) {
  return p[0] | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) | (uint32_t{p[3]} << 24);
}

}  // namespace

Kinect2Emulator::Kinect2Emulator(const Kinect2EmulatorConfig& config)
    : UsbfsEmulator(RemoveRecord::No), config_(config) {
  params_ = kinect2_test::typicalParams();
  const kinect2_test::Rays rays = kinect2_test::makeRays(params_);
  p0_ = kinect2_test::makeP0Answer(11);
  if (!config_.scenes.empty()) {
    uint32_t seed = 100;
    for (const kinect2_test::Scene& sc : config_.scenes) {
      kinect2_test::SensorModel m;
      m.seed = seed++;
      raw_.push_back(kinect2_test::renderRaw(sc, rays, p0_, m));
    }
    scene_mode_ = raw_.size() >= 2;
    lead_left_ = config_.lead_frames;
    config_.scenes.clear();
    config_.scenes.shrink_to_fit();
  } else {
    renderTestScene(rays);
  }
  tx_.reserve(std::size_t{k2::kSubPacketBytes} * k2::kImagesPerFrame);

  attach(kinectRecord(config_.product_id));
}

bool Kinect2Emulator::presentAs(uint16_t pid) {
  if (!replaceRecord(kinectRecord(pid))) return false;
  config_.product_id = pid;
  return true;
}

void Kinect2Emulator::renderTestScene(const kinect2_test::Rays& rays) {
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
}

Kinect2Emulator::~Kinect2Emulator() {
  detach();
  std::lock_guard<std::mutex> lock(mutex_);
  release(bulk_in_);
  release(iso_);
  release(control_);
}

void Kinect2Emulator::clearLink() {
  stats_.isoch_delay_ns = -1;
  stats_.u1_enabled = stats_.u2_enabled = false;
  stats_.sel_u1_us = stats_.sel_u2_us = stats_.sel_u1_pel = stats_.sel_u2_pel = -1;
  stats_.function_suspends = stats_.function_resumes = 0;
  stats_.function_suspended = false;
  link_log_.clear();
}

void Kinect2Emulator::clearStream() {
  answers_.clear();
  packets_.clear();
  next_packet_ = 0;
}

std::vector<LinkRequest> Kinect2Emulator::linkLog() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return link_log_;
}

Kinect2EmulatorStats Kinect2Emulator::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  Kinect2EmulatorStats s = stats_;
  s.depth_alt = alt_;
  s.claims = counters_.claims;
  s.port_resets = counters_.port_resets;
  s.unplugged_reaps = counters_.unplugged_reaps;
  s.closed_drops = counters_.closed_drops;
  return s;
}

void Kinect2Emulator::onUnplug() {
  endAll(bulk_in_, -ESHUTDOWN);
  endAll(iso_, -ESHUTDOWN);
  endAll(control_, -ESHUTDOWN);
  clearStream();
}

void Kinect2Emulator::onReplug() {
  clearLink();
  alt_ = 0;
}

void Kinect2Emulator::onPortReset() {
  clearLink();  // a port reset takes the link back to its defaults
  alt_ = 0;
  clearStream();
}

void Kinect2Emulator::resetFaults() {
  pending_cmd_timeouts_.clear();
  pending_drop_.clear();
  pending_short_.clear();
  pending_miss_.clear();
  pending_footer_.clear();
  std::lock_guard<std::mutex> lock(mutex_);
  resetBase();
  release(bulk_in_);
  release(iso_);
  release(control_);
  clearLink();
  pending_ctl_timeouts_.clear();
  pending_ctl_stalls_.clear();
  refuse_sel_.store(false);
  clearStream();
  alt_ = 0;
  stats_ = Kinect2EmulatorStats{};
}

bool Kinect2Emulator::onSetInterface(const usbdevfs_setinterface& si) {
  if (si.interface != 1 || si.altsetting > 1) return false;
  alt_ = static_cast<uint8_t>(si.altsetting);
  ++stats_.alt_settings;
  link_log_.push_back({0x01, k2::kRequestSetInterface, alt_, 1});
  return true;
}

bool Kinect2Emulator::onSubmit(Urb& u) {
  const usbdevfs_urb* urb = u.urb();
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
    return false;
  }
  return true;
}

bool Kinect2Emulator::reapPending(Urb& out) {
  // The oldest URB of the reaping file (another file's is a closed one's, not yet dropped): bulk first.
  auto bulk = firstOwned(bulk_in_);
  if (bulk != bulk_in_.end() && fillBulkIn(*bulk)) {
    out = *bulk;
    bulk_in_.erase(bulk);
    return true;
  }
  auto iso = firstOwned(iso_);
  if (iso != iso_.end() && fillIso(*iso)) {
    out = *iso;
    iso_.erase(iso);
    return true;
  }
  return false;
}

UsbfsEmulator::Discard Kinect2Emulator::onDiscard(unsigned long client_addr) {
  Urb u;
  if (take(iso_, client_addr, u)) {
    failIsoPackets(u, -ENOENT);
    ++stats_.iso_discards;
  } else if (take(bulk_in_, client_addr, u) || take(control_, client_addr, u)) {
    ++stats_.bulk_discards;
  } else {
    return Discard::NotFound;
  }
  u.status = -ENOENT;
  u.actual = 0;
  done_.push_back(u);
  return Discard::Ended;
}

void Kinect2Emulator::handleCommand(const uint8_t* d, std::size_t n) {
  // A new command ends whatever the previous one left unread (a command the host gave up on).
  answers_.clear();
  if (n < k2::kCommandHeaderBytes || rd32(d) != k2::kCommandMagic) return;
  ++stats_.commands;
  if (stats_.function_suspended) ++stats_.commands_while_suspended;
  const uint32_t seq = rd32(d + 4), max_answer = rd32(d + 8), cmd = rd32(d + 12);
  const uint32_t param = n >= k2::kCommandHeaderBytes + 4 ? rd32(d + 20) : 0;
  if (pending_cmd_timeouts_.take()) {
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
      if (param != 0 && missingLinkStep() != nullptr) {
        ++stats_.link_missing;  // answered, but no stream without the link settings
        stats_.missing_step = missingLinkStep();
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
    case k2::kCmdStop: streaming_ = false; break;
    default: break;
  }
  if (ans.size() > max_answer) ans.resize(max_answer);
  if (!ans.empty()) answers_.push_back(std::move(ans));
  std::vector<uint8_t> done(k2::kCompletionBytes);
  k2::encodeCompletion(seq, done.data());
  answers_.push_back(std::move(done));
}

const char* Kinect2Emulator::missingLinkStep() const {
  if (stats_.isoch_delay_ns < 0) return "SET_ISOCH_DELAY";
  if (stats_.sel_u1_us < 0) return "SET_SEL";
  if (!stats_.u1_enabled) return "SET_FEATURE U1_ENABLE";
  if (!stats_.u2_enabled) return "SET_FEATURE U2_ENABLE";
  if (stats_.function_suspends == 0) return "SET_FEATURE FUNCTION_SUSPEND (suspend)";
  if (stats_.function_suspended) return "SET_FEATURE FUNCTION_SUSPEND (resume)";
  return nullptr;
}

// The standard requests of the sensor's start-up on the default pipe: SET_ISOCH_DELAY, SET_SEL (its 6-byte
// data stage after the setup packet), SET_FEATURE U1/U2 enable to the device and FUNCTION_SUSPEND to the
// video function's interface 0; anything else stalls, as a device does with a request it does not know.
void Kinect2Emulator::handleControl(Urb& u) {
  const usbdevfs_urb* urb = u.urb();
  const auto* setup = static_cast<const uint8_t*>(urb->buffer);
  const uint8_t* data = setup + 8;
  const int data_len = urb->buffer_length - 8;
  const uint8_t type = setup[0], request = setup[1];
  const uint16_t value = static_cast<uint16_t>(setup[2] | (setup[3] << 8));
  const uint16_t index = static_cast<uint16_t>(setup[4] | (setup[5] << 8));
  const uint16_t length = static_cast<uint16_t>(setup[6] | (setup[7] << 8));
  const bool sel = type == 0x00 && value == 0 && index == 0 && request == k2::kRequestSetSel &&
                   length == k2::kSelBytes && data_len >= static_cast<int>(k2::kSelBytes);
  if (sel) {
    // The device has the latencies once the request came, whatever it answers.
    stats_.sel_u1_us = data[0];
    stats_.sel_u1_pel = data[1];
    stats_.sel_u2_us = data[2] | (data[3] << 8);
    stats_.sel_u2_pel = data[4] | (data[5] << 8);
  }
  if (pending_ctl_timeouts_.take()) {
    control_.push_back(u);  // never completed: the host cancels it at its timeout
    return;
  }
  u.actual = 0;
  u.status = -EPIPE;
  if (pending_ctl_stalls_.take()) {
  } else if (type == 0x00 && index == 0 && length == 0 && request == k2::kRequestSetIsochDelay) {
    stats_.isoch_delay_ns = value;
    u.status = 0;
  } else if (type == 0x00 && index == 0 && length == 0 && request == k2::kRequestSetFeature &&
             (value == k2::kFeatureU1Enable || value == k2::kFeatureU2Enable)) {
    (value == k2::kFeatureU1Enable ? stats_.u1_enabled : stats_.u2_enabled) = true;
    u.status = 0;
  } else if (sel) {
    u.status = refuse_sel_.load() ? -EPIPE : 0;
    u.actual = u.status == 0 ? static_cast<int>(k2::kSelBytes) : 0;
    if (u.status != 0) link_log_.push_back({type, request, value, index});  // refused, but it came
  } else if (type == 0x01 && request == k2::kRequestSetFeature && value == k2::kFeatureFunctionSuspend &&
             (index & 0xff) == k2::kVideoFunctionInterface && length == 0 && ((index >> 8) & ~0x03) == 0) {
    const bool suspend = (index >> 8) & k2::kSuspendLowPower;
    ++(suspend ? stats_.function_suspends : stats_.function_resumes);
    stats_.function_suspended = suspend;
    u.status = 0;
  }
  if (u.status == 0) {
    ++stats_.controls;
    link_log_.push_back({type, request, value, index});
  }
  done_.push_back(u);
}

bool Kinect2Emulator::fillBulkIn(Urb& u) {
  if (answers_.empty()) return false;
  const usbdevfs_urb* urb = u.urb();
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
  if (restart_lead_.exchange(false)) lead_left_ = config_.lead_frames;
  const bool lead = lead_left_ > 0;
  if (scene_mode_ && lead) --lead_left_;
  const std::vector<uint8_t>& raw =
      !scene_mode_ ? rawFrame(seq_) : raw_[lead ? 0 : 1 + scene_frame_++ % (raw_.size() - 1)];
  const int miss = pending_miss_.take() ? 5 : -1;
  const int bad_footer = pending_footer_.take() ? 6 : -1;
  const bool drop = pending_drop_.take();
  const bool cut = pending_short_.take();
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
  const usbdevfs_urb* urb = u.urb();
  usbdevfs_iso_packet_desc* desc = u.isoPackets();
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
