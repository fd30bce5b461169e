#include "drivers/kinect2/kinect2_camera.hpp"

#include <libusb.h>

#include <chrono>
#include <cstring>
#include <ctime>
#include <iterator>
#include <new>

#include "drivers/libusb/libusb_events.hpp"

namespace kinect2 {

namespace {

// libusb error codes -> fw::Status, at the driver's edge.
fw::Status mapError(int r) {
  switch (r) {
    case LIBUSB_SUCCESS: return fw::Status::Ok;
    case LIBUSB_ERROR_NO_DEVICE:
    case LIBUSB_ERROR_NOT_FOUND: return fw::Status::Disconnected;
    case LIBUSB_ERROR_BUSY:
    case LIBUSB_ERROR_ACCESS: return fw::Status::Busy;
    case LIBUSB_ERROR_TIMEOUT: return fw::Status::Timeout;
    case LIBUSB_ERROR_INVALID_PARAM: return fw::Status::InvalidArg;
    case LIBUSB_ERROR_NO_MEM: return fw::Status::NoSpace;
    case LIBUSB_ERROR_NOT_SUPPORTED: return fw::Status::Unsupported;
    default: return fw::Status::IoError;  // PIPE (a stall), IO, OVERFLOW ...
  }
}

bool isSensor(const libusb_device_descriptor& d) {
  if (d.idVendor != kVendorId) return false;
  for (uint16_t pid : kProductIds)
    if (d.idProduct == pid) return true;
  return false;
}

constexpr std::size_t kScratchBytes = 4096;
constexpr std::size_t kP0BufferBytes = kP0TablesBytes + 64;  // a longer answer is cut, not overrun
constexpr uint32_t kMaxIsoTransfers = 64;
constexpr uint32_t kMaxIsoPackets = 128;  // usbfs: packets per isochronous URB

}  // namespace

// The command endpoints as the command channel uses them (synchronous bulk transfers with a timeout), and
// the default control pipe as the link set-up uses it.
class Kinect2Camera::Pipe final : public BulkPipe, public ControlPipe {
 public:
  fw::Status controlOut(uint8_t request_type, uint8_t request, uint16_t value, uint16_t index, const uint8_t* data,
                        uint16_t length, uint32_t timeout_ms) override {
    if (cam_.handle_ == nullptr) return fw::Status::NotReady;
    uint8_t stage[16];  // libusb takes a mutable buffer, also for a request from the host
    if (length > sizeof stage) return fw::Status::InvalidArg;
    if (length != 0) std::memcpy(stage, data, length);
    const int r = libusb_control_transfer(cam_.handle_, request_type, request, value, index, length ? stage : nullptr,
                                          length, timeout_ms);
    if (r < 0) return mapError(r);
    return r == length ? fw::Status::Ok : fw::Status::IoError;
  }
  fw::Status setAltSetting(uint8_t interface, uint8_t alt) override {
    if (cam_.handle_ == nullptr) return fw::Status::NotReady;
    return mapError(libusb_set_interface_alt_setting(cam_.handle_, interface, alt));
  }
  explicit Pipe(Kinect2Camera& cam) : cam_(cam) {}
  fw::Status bulkOut(const uint8_t* data, std::size_t len, uint32_t timeout_ms) override {
    if (cam_.handle_ == nullptr) return fw::Status::NotReady;
    int done = 0;
    const int r = libusb_bulk_transfer(cam_.handle_, kCommandOutEndpoint, const_cast<uint8_t*>(data),
                                       static_cast<int>(len), &done, timeout_ms);
    if (r != LIBUSB_SUCCESS) return mapError(r);
    return static_cast<std::size_t>(done) == len ? fw::Status::Ok : fw::Status::IoError;
  }
  fw::Status bulkIn(uint8_t* data, std::size_t cap, std::size_t& got, uint32_t timeout_ms) override {
    got = 0;
    if (cam_.handle_ == nullptr) return fw::Status::NotReady;
    int done = 0;
    const int r =
        libusb_bulk_transfer(cam_.handle_, kCommandInEndpoint, data, static_cast<int>(cap), &done, timeout_ms);
    if (r != LIBUSB_SUCCESS) return mapError(r);
    got = static_cast<std::size_t>(done);
    return fw::Status::Ok;
  }

 private:
  Kinect2Camera& cam_;
};

fw::Status validateConfig(const CameraConfig& c) {
  if (c.iso_transfers == 0 || c.iso_transfers > kMaxIsoTransfers) return fw::Status::InvalidArg;
  if (c.packets_per_transfer == 0 || c.packets_per_transfer > kMaxIsoPackets) return fw::Status::InvalidArg;
  if (c.packet_bytes == 0 || c.packet_bytes > 0x10000) return fw::Status::InvalidArg;
  if (c.commands.timeout_ms == 0 || c.commands.attempts == 0) return fw::Status::InvalidArg;
  if (c.stall_timeout_ns <= 0 || c.backoff_initial_ns <= 0 || c.backoff_max_ns < c.backoff_initial_ns)
    return fw::Status::InvalidArg;
  if (c.pump_timeout_ms == 0 || c.cancel_bound_ms == 0 || c.max_devices == 0) return fw::Status::InvalidArg;
  if (c.serial[sizeof(c.serial) - 1] != 0) return fw::Status::InvalidArg;
  return fw::Status::Ok;
}

const char* cameraStateName(CameraState s) {
  switch (s) {
    case CameraState::Idle: return "idle";
    case CameraState::Connecting: return "connecting";
    case CameraState::Streaming: return "streaming";
    case CameraState::Backoff: return "backoff";
    case CameraState::Stopped: return "stopped";
  }
  return "unknown";
}

Kinect2Camera::Kinect2Camera(const CameraConfig& config, hal::Clock& clock)
    : config_(config), clock_(clock), pipe_(std::make_unique<Pipe>(*this)) {
  FW_ASSERT(validateConfig(config_) == fw::Status::Ok);
  channel_ = std::make_unique<CommandChannel>(*pipe_, config_.commands);
  backoff_ns_ = config_.backoff_initial_ns;
}

Kinect2Camera::~Kinect2Camera() {
  close();
  if (slots_) {
    for (uint32_t i = 0; i < config_.iso_transfers; ++i)
      if (slots_[i].xfer != nullptr && !slots_[i].in_flight) libusb_free_transfer(slots_[i].xfer);
  }
  hotplug_.stop();
  if (ctx_ != nullptr) libusb_exit(ctx_);
}

fw::Status Kinect2Camera::open() {
  if (opened_) return fw::Status::Ok;
  if (!ring_ok_) {
    // Start-up reservations: the ring, the P0 answers, the command scratch.
    const std::size_t per = std::size_t{config_.packets_per_transfer} * config_.packet_bytes;
    ring_mem_.reset(new (std::nothrow) uint8_t[per * config_.iso_transfers]);
    slots_.reset(new (std::nothrow) Slot[config_.iso_transfers]);
    p0_.reset(new (std::nothrow) uint8_t[kP0BufferBytes]);
    p0_first_.reset(new (std::nothrow) uint8_t[kP0BufferBytes]);
    scratch_.reset(new (std::nothrow) uint8_t[kScratchBytes]);
    if (!ring_mem_ || !slots_ || !p0_ || !p0_first_ || !scratch_) return fw::Status::NoSpace;
    for (uint32_t i = 0; i < config_.iso_transfers; ++i) {
      slots_[i].owner = this;
      slots_[i].buf = ring_mem_.get() + per * i;
      slots_[i].xfer = libusb_alloc_transfer(static_cast<int>(config_.packets_per_transfer));
      if (slots_[i].xfer == nullptr) return fw::Status::NoSpace;
    }
    ring_ok_ = true;
  }
  if (ctx_ == nullptr) {
    if (libusb_init(&ctx_) != LIBUSB_SUCCESS) {
      ctx_ = nullptr;
      return fw::Status::IoError;
    }
    if (config_.hotplug)
      hotplug_active_.store(hotplug_.start(ctx_, kVendorId, kProductIds, static_cast<int>(std::size(kProductIds))),
                            std::memory_order_relaxed);
  }
  opened_ = true;
  setState(CameraState::Connecting);
  const fw::Status r = connectOnce();
  if (r != fw::Status::Ok) failedAttempt();
  publishCounters();
  return r;
}

fw::Status Kinect2Camera::startStream() {
  if (!opened_) {
    const fw::Status s = open();
    if (s != fw::Status::Ok && !opened_) return s;  // not found yet is fine: the thread retries
  }
  if (thread_.joinable()) return fw::Status::Ok;
  stop_.store(false, std::memory_order_relaxed);
  hang_decoder_.store(false, std::memory_order_relaxed);
  decode_beat_ns_.store(clock_.nowNs(), std::memory_order_relaxed);
  decode_thread_ = std::thread([this] { decodeLoop(); });
  thread_ = std::thread([this] { run(); });
  return fw::Status::Ok;
}

void Kinect2Camera::run() {
  while (!stop_.load(std::memory_order_relaxed)) {
    // The I/O thread beats for both: a decode thread that has not come round for twice the stall timeout
    // (a hung decoder) withholds the beat.
    const bool decoder_alive =
        clock_.nowNs() - decode_beat_ns_.load(std::memory_order_relaxed) <= 2 * config_.stall_timeout_ns;
    if (heartbeat_ && decoder_alive) heartbeat_(heartbeat_ctx_);
    step();
  }
}

void Kinect2Camera::decodeLoop() {
  while (!stop_.load(std::memory_order_relaxed)) {
    if (hang_decoder_.load(std::memory_order_relaxed)) {  // injected hang: neither decodes nor beats
      std::unique_lock<std::mutex> lock(decode_mutex_);
      decode_cv_.wait_for(lock, std::chrono::milliseconds(config_.pump_timeout_ms));
      continue;
    }
    decode_beat_ns_.store(clock_.nowNs(), std::memory_order_relaxed);
    if (stream_ready_.load(std::memory_order_acquire) && stream_.decodePending()) continue;
    // Bounded wait: woken by the transfer callback when it queued a frame, else after the pump timeout.
    std::unique_lock<std::mutex> lock(decode_mutex_);
    decode_cv_.wait_for(lock, std::chrono::milliseconds(config_.pump_timeout_ms));
  }
}

void Kinect2Camera::stopStream() {
  if (!thread_.joinable()) return;
  stop_.store(true, std::memory_order_relaxed);
  decode_cv_.notify_one();
  thread_.join();
  decode_thread_.join();
}

void Kinect2Camera::close() {
  stopStream();
  if (!opened_) return;
  const CameraState s = state();
  if (s == CameraState::Streaming) teardown(true);
  closeDevice();
  publishCounters();
  setState(CameraState::Stopped);
  opened_ = false;
}

hal::TofDeviceInfo Kinect2Camera::info() const {
  std::lock_guard<std::mutex> lock(info_mutex_);
  return info_;
}

fw::Status Kinect2Camera::poll(hal::TofFrame& out) {
  if (stream_ready_.load(std::memory_order_acquire)) {
    const fw::Status s = stream_.poll(out);
    if (s != fw::Status::NotReady) return s;
  }
  const CameraState st = state();
  const bool gone =
      (st == CameraState::Backoff || st == CameraState::Connecting) && ever_connected_.load(std::memory_order_relaxed);
  return gone ? fw::Status::Disconnected : fw::Status::NotReady;
}

CameraCounters Kinect2Camera::counters() const {
  CameraCounters s;
  auto ld = [](const std::atomic<uint64_t>& a) { return a.load(std::memory_order_relaxed); };
  const StreamCounters sc = stream_.counters();  // the decode side's own atomics
  s.frames = sc.decoded;
  s.decode_errors = sc.decode_errors;
  s.ring_full = sc.ring_full;
  s.decode_skipped = sc.skipped;
  s.decode_cpu_ns = sc.decode_cpu_ns;
  s.incomplete = ld(c_.incomplete);
  s.lost = ld(c_.lost);
  s.bad_footer = ld(c_.bad_footer);
  s.short_subpackets = ld(c_.short_subpackets);
  s.overflows = ld(c_.overflows);
  s.packet_errors = ld(c_.packet_errors);
  s.transfer_errors = ld(c_.transfer_errors);
  s.command_timeouts = ld(c_.command_timeouts);
  s.command_attempts = ld(c_.command_attempts);
  s.disconnects = ld(c_.disconnects);
  s.stalls = ld(c_.stalls);
  s.open_failures = ld(c_.open_failures);
  s.foreign_camera = ld(c_.foreign_camera);
  s.reconnects = ld(c_.reconnects);
  s.cancel_timeouts = ld(c_.cancel_timeouts);
  s.resubmit_failures = ld(c_.resubmit_failures);
  s.link_attempts = ld(c_.link_attempts);
  s.link_timeouts = ld(c_.link_timeouts);
  s.link_refused = ld(c_.link_refused);
  s.hotplug_arrivals = ld(c_.hotplug_arrivals);
  s.found_by_hotplug = ld(c_.found_by_hotplug);
  s.found_by_backoff = ld(c_.found_by_backoff);
  return s;
}

void Kinect2Camera::publishCounters() {
  auto st = [](std::atomic<uint64_t>& a, uint64_t v) { a.store(v, std::memory_order_relaxed); };
  const AssemblerCounters& a = stream_.assemblerCounters();
  st(c_.incomplete, a.incomplete);
  st(c_.lost, a.lost);
  st(c_.bad_footer, a.bad_footer);
  st(c_.short_subpackets, a.short_subpackets);
  st(c_.overflows, a.overflows);
  st(c_.packet_errors, packet_errors_);
  st(c_.transfer_errors, transfer_errors_);
  st(c_.resubmit_failures, resubmit_failures_);
  st(c_.command_timeouts, channel_->counters().timeouts);
  st(c_.command_attempts, channel_->counters().attempts);
}

fw::Status Kinect2Camera::openDevice(void* devp) {
  auto* dev = static_cast<libusb_device*>(devp);
  libusb_device_handle* h = nullptr;
  int r = libusb_open(dev, &h);
  if (r != LIBUSB_SUCCESS) return mapError(r);
  handle_ = h;
  gone_ = false;
  for (uint8_t i : {kCommandInterface, kDepthInterface}) {
    r = libusb_claim_interface(h, i);
    if (r != LIBUSB_SUCCESS) {
      closeDevice();
      return mapError(r);
    }
    claimed_[i] = true;
  }
  // The USB 3 link settings, and no isochronous bandwidth while the commands run (a stream left on by an
  // earlier session stays quiet).
  // Then the video function resumed for the command transactions and the stream.
  LinkResult link;
  fw::Status s = runLinkSetup(*pipe_, config_.commands, kDepthInterface, kDepthAltIdle, link);
  if (s == fw::Status::Ok) s = setFunctionSuspended(*pipe_, config_.commands, false, link);
  c_.link_attempts.fetch_add(link.attempts, std::memory_order_relaxed);
  c_.link_timeouts.fetch_add(link.timeouts, std::memory_order_relaxed);
  c_.link_refused.fetch_add(link.refused, std::memory_order_relaxed);
  if (s != fw::Status::Ok) {
    last_failed_step_.store(link.failed, std::memory_order_relaxed);
    closeDevice();
    return s;
  }
  return fw::Status::Ok;
}

void Kinect2Camera::closeDevice() {
  if (handle_ == nullptr) return;
  for (uint8_t i : {kCommandInterface, kDepthInterface})
    if (claimed_[i]) (void)libusb_release_interface(handle_, i);
  claimed_[0] = claimed_[1] = false;
  libusb_close(handle_);
  handle_ = nullptr;
  if (in_flight_ != 0) {
    // libusb dropped the transfers it still tracked for this handle; they will not call back.
    for (uint32_t i = 0; i < config_.iso_transfers; ++i) slots_[i].in_flight = false;
    in_flight_ = 0;
  }
}

fw::Status Kinect2Camera::connectOnce() {
  libusb_device** list = nullptr;
  const ssize_t n = libusb_get_device_list(ctx_, &list);
  if (n < 0) {
    c_.open_failures.fetch_add(1, std::memory_order_relaxed);
    return mapError(static_cast<int>(n));
  }
  fw::Status last = fw::Status::NotReady;  // no sensor attached
  uint32_t examined = 0;
  bool connected = false;
  for (ssize_t i = 0; i < n && examined < config_.max_devices && !connected; ++i) {
    libusb_device_descriptor d{};
    if (libusb_get_device_descriptor(list[i], &d) != LIBUSB_SUCCESS || !isSensor(d)) continue;
    ++examined;
    fw::Status s = openDevice(list[i]);
    if (s != fw::Status::Ok) {
      last = s;
      continue;
    }
    StartupInfo su;
    s = runStartup(*channel_, p0_.get(), kP0BufferBytes, scratch_.get(), kScratchBytes, su);
    last_failed_step_.store(su.failed, std::memory_order_relaxed);
    if (s == fw::Status::Ok && config_.serial[0] != 0 &&
        std::strncmp(su.serial, config_.serial, sizeof su.serial) != 0) {
      runStop(*channel_, scratch_.get(), kScratchBytes);  // someone else's sensor: leave it as it was
      suspendFunction();
      closeDevice();
      last = fw::Status::NotReady;
      continue;
    }
    if (s == fw::Status::Ok) {
      if (!stream_ready_.load(std::memory_order_relaxed)) {
        // First connect: the decoder's tables and the frame slot, once.
        DecoderOptions opt;
        opt.decimate = config_.decimate;
        s = stream_.start(su.params, p0_.get(), su.p0_bytes, opt);
        if (s == fw::Status::Ok) {
          std::memcpy(p0_first_.get(), p0_.get(), su.p0_bytes);
          p0_len_ = su.p0_bytes;
          params_first_ = su.params;
          stream_ready_.store(true, std::memory_order_release);
        }
      } else if (su.p0_bytes != p0_len_ || std::memcmp(p0_.get(), p0_first_.get(), p0_len_) != 0 ||
                 std::memcmp(&su.params, &params_first_, sizeof su.params) != 0) {
        c_.foreign_camera.fetch_add(1, std::memory_order_relaxed);
        s = fw::Status::Unsupported;
      }
    }
    if (s == fw::Status::Ok) {
      stream_.restart();
      s = startRing();
    }
    if (s != fw::Status::Ok) {
      if (s != fw::Status::Disconnected) runStop(*channel_, scratch_.get(), kScratchBytes);
      stopRing();
      closeDevice();
      last = s;
      continue;
    }
    {
      std::lock_guard<std::mutex> lock(info_mutex_);
      std::memcpy(info_.serial, su.serial, sizeof info_.serial);
      std::strncpy(info_.firmware, su.firmware, sizeof info_.firmware - 1);
      info_.firmware[sizeof info_.firmware - 1] = 0;
      info_.width = stream_.width();
      info_.height = stream_.height();
      info_.intrinsics = stream_.intrinsics();
    }
    connected = true;
  }
  libusb_free_device_list(list, 1);
  if (!connected) {
    c_.open_failures.fetch_add(1, std::memory_order_relaxed);
    return last;
  }
  if (ever_connected_.load(std::memory_order_relaxed)) {
    c_.reconnects.fetch_add(1, std::memory_order_relaxed);
    if (attempt_by_hotplug_) c_.found_by_hotplug.fetch_add(1, std::memory_order_relaxed);
    if (attempt_by_timer_) c_.found_by_backoff.fetch_add(1, std::memory_order_relaxed);
  }
  ever_connected_.store(true, std::memory_order_relaxed);
  backoff_ns_ = config_.backoff_initial_ns;
  last_frame_ns_ = clock_.nowNs();
  last_frames_ = stream_.assemblerCounters().frames;
  setState(CameraState::Streaming);
  return fw::Status::Ok;
}

void Kinect2Camera::isoCallback(libusb_transfer* t) {
  Slot* slot = static_cast<Slot*>(t->user_data);
  slot->owner->onIso(*slot);
}

void Kinect2Camera::onIso(Slot& slot) {
  slot.in_flight = false;
  --in_flight_;
  libusb_transfer* t = slot.xfer;
  switch (t->status) {
    case LIBUSB_TRANSFER_COMPLETED: {
      if (!streaming_) return;
      const int64_t now = clock_.nowNs();
      // Each packet sits at its own fixed place in the buffer (usbfs keeps the packets' offsets).
      for (int i = 0; i < t->num_iso_packets; ++i) {
        const libusb_iso_packet_descriptor& d = t->iso_packet_desc[i];
        if (d.status == LIBUSB_TRANSFER_COMPLETED) {
          if (stream_.onPacket(slot.buf + std::size_t{config_.packet_bytes} * static_cast<uint32_t>(i), d.actual_length,
                               now))
            decode_cv_.notify_one();
        } else {
          ++packet_errors_;
          stream_.onPacketError();
        }
      }
      if (!submit(slot)) ++resubmit_failures_;  // step() refills later
      publishCounters();                        // one event-handling pass can complete several transfers and frames
      return;
    }
    case LIBUSB_TRANSFER_CANCELLED: return;
    case LIBUSB_TRANSFER_NO_DEVICE: gone_ = true; return;
    default:  // ERROR, STALL, OVERFLOW, TIMED_OUT: the packets of this transfer are lost
      ++transfer_errors_;
      if (streaming_) {
        stream_.onPacketError();
        if (!submit(slot)) ++resubmit_failures_;
      }
      return;
  }
}

bool Kinect2Camera::submit(Slot& slot) {
  if (slot.in_flight || gone_ || handle_ == nullptr || !streaming_) return false;
  const int per = static_cast<int>(config_.packets_per_transfer * config_.packet_bytes);
  libusb_fill_iso_transfer(slot.xfer, handle_, kDepthIsoEndpoint, slot.buf, per,
                           static_cast<int>(config_.packets_per_transfer), &Kinect2Camera::isoCallback, &slot, 0);
  libusb_set_iso_packet_lengths(slot.xfer, config_.packet_bytes);
  submits_.fetch_add(1, std::memory_order_relaxed);
  const int r = libusb_submit_transfer(slot.xfer);
  if (r == LIBUSB_SUCCESS) {
    slot.in_flight = true;
    ++in_flight_;
    return true;
  }
  if (r == LIBUSB_ERROR_NO_DEVICE) gone_ = true;
  return false;
}

fw::Status Kinect2Camera::startRing() {
  if (in_flight_ != 0) return fw::Status::Busy;  // an earlier cancel never completed
  const int r = libusb_set_interface_alt_setting(handle_, kDepthInterface, kDepthAltStreaming);
  if (r != LIBUSB_SUCCESS) return mapError(r);
  streaming_ = true;
  for (uint32_t i = 0; i < config_.iso_transfers; ++i) (void)submit(slots_[i]);
  if (gone_) return fw::Status::Disconnected;
  if (in_flight_ == 0) {
    streaming_ = false;
    return fw::Status::IoError;
  }
  return fw::Status::Ok;
}

void Kinect2Camera::stopRing() {
  streaming_ = false;
  if (ctx_ == nullptr || !slots_) return;
  for (uint32_t i = 0; i < config_.iso_transfers; ++i)
    if (slots_[i].in_flight) (void)libusb_cancel_transfer(slots_[i].xfer);
  // Bounded: transfers that do not come back in time are abandoned to the close that follows.
  if (!drv::libusb::drainTransfers(ctx_, &in_flight_, config_.cancel_bound_ms))
    c_.cancel_timeouts.fetch_add(1, std::memory_order_relaxed);
}

void Kinect2Camera::teardown(bool device_present) {
  stopRing();
  if (device_present && handle_ != nullptr) {
    (void)libusb_set_interface_alt_setting(handle_, kDepthInterface, kDepthAltIdle);
    runStop(*channel_, scratch_.get(), kScratchBytes);
    suspendFunction();
  }
  closeDevice();
}

void Kinect2Camera::suspendFunction() {
  LinkResult link;
  (void)setFunctionSuspended(*pipe_, CommandPolicy{config_.commands.timeout_ms, 1}, true, link);
  c_.link_attempts.fetch_add(link.attempts, std::memory_order_relaxed);
  c_.link_timeouts.fetch_add(link.timeouts, std::memory_order_relaxed);
}

void Kinect2Camera::failedAttempt() {
  // Wait the current delay, and double it (up to the cap) for the attempt after.
  next_attempt_ns_ = clock_.nowNs() + backoff_ns_;
  setState(CameraState::Backoff);
  backoff_ns_ = (backoff_ns_ > config_.backoff_max_ns / 2) ? config_.backoff_max_ns : backoff_ns_ * 2;
}

void Kinect2Camera::step() {
  switch (state()) {
    case CameraState::Idle:
    case CameraState::Stopped:
      clock_.sleepUntilNs(clock_.nowNs() + int64_t{config_.pump_timeout_ms} * 1'000'000);
      return;
    case CameraState::Connecting:
    case CameraState::Backoff: {
      const int64_t now = clock_.nowNs();
      const bool backing_off = state() == CameraState::Backoff;
      // A hotplug arrival ends the wait at once (looked for on each pass: one pump timeout at the most).
      const bool arrived = backing_off && hotplug_.takeArrival();
      if (arrived) c_.hotplug_arrivals.fetch_add(1, std::memory_order_relaxed);
      if (backing_off && now < next_attempt_ns_ && !arrived) {
        const int64_t wake = now + int64_t{config_.pump_timeout_ms} * 1'000'000;
        clock_.sleepUntilNs(wake < next_attempt_ns_ ? wake : next_attempt_ns_);
        return;
      }
      attempt_by_hotplug_ = arrived;
      attempt_by_timer_ = backing_off && !arrived;  // a stall's reopen is neither
      setState(CameraState::Connecting);
      if (connectOnce() != fw::Status::Ok) failedAttempt();
      publishCounters();
      return;
    }
    case CameraState::Streaming: {
      const int r = drv::libusb::handleEventsFor(ctx_, config_.pump_timeout_ms);
      if (r == LIBUSB_ERROR_NO_DEVICE) gone_ = true;
      // Transfers whose resubmit failed (not for an unplug) go back into the ring.
      if (!gone_ && streaming_)
        for (uint32_t i = 0; i < config_.iso_transfers; ++i)
          if (!slots_[i].in_flight) (void)submit(slots_[i]);
      const int64_t now = clock_.nowNs();
      publishCounters();
      if (gone_) {
        c_.disconnects.fetch_add(1, std::memory_order_relaxed);
        teardown(false);
        backoff_ns_ = config_.backoff_initial_ns;
        failedAttempt();
        return;
      }
      // Whole frames assembled (decoded or not): the USB stream's own progress.
      const uint64_t frames = stream_.assemblerCounters().frames;
      if (frames != last_frames_) {
        last_frames_ = frames;
        last_frame_ns_ = now;
      } else if (now - last_frame_ns_ > config_.stall_timeout_ns) {
        // A stalled stream: port reset, then reopen at once (backoff only when that fails).
        c_.stalls.fetch_add(1, std::memory_order_relaxed);
        stopRing();
        if (handle_ != nullptr) (void)libusb_reset_device(handle_);
        closeDevice();
        backoff_ns_ = config_.backoff_initial_ns;
        setState(CameraState::Connecting);
      }
      return;
    }
  }
}

}  // namespace kinect2
