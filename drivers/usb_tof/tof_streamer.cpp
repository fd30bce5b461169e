#include "drivers/usb_tof/tof_streamer.hpp"

#include <cstring>

namespace drv::usbtof {

fw::Status validateConfig(const StreamerConfig& c) {
  if (c.integration_us < kIntegrationUsMin || c.integration_us > kIntegrationUsMax) return fw::Status::InvalidArg;
  if (c.modulation_100khz < kModulation100kHzMin || c.modulation_100khz > kModulation100kHzMax)
    return fw::Status::InvalidArg;
  if (c.frame_period_ms < kFramePeriodMsMin || c.frame_period_ms > kFramePeriodMsMax) return fw::Status::InvalidArg;
  if (c.stall_timeout_ns <= 0 || c.backoff_initial_ns <= 0 || c.backoff_max_ns < c.backoff_initial_ns)
    return fw::Status::InvalidArg;
  if (c.pump_timeout_ms == 0 || c.cancel_bound_ms == 0 || c.control_timeout_ms == 0 || c.max_devices == 0)
    return fw::Status::InvalidArg;
  if (c.serial[sizeof(c.serial) - 1] != 0) return fw::Status::InvalidArg;
  const uint32_t px = uint32_t{c.max_width} * c.max_height;
  if (px == 0 || px > cfg::kMaxFramePixels) return fw::Status::InvalidArg;
  return fw::Status::Ok;
}

const char* linkStateName(LinkState s) {
  switch (s) {
    case LinkState::Idle: return "idle";
    case LinkState::Connecting: return "connecting";
    case LinkState::Streaming: return "streaming";
    case LinkState::Backoff: return "backoff";
    case LinkState::Stopped: return "stopped";
  }
  return "unknown";
}

TofStreamer::TofStreamer(UsbLink& link, hal::Clock& clock, const StreamerConfig& config)
    : link_(link),
      clock_(clock),
      config_(config),
      slot_(std::make_unique<fw::LatestSlot<hal::TofFrame>>()),
      assembler_(*this, counters_) {
  FW_ASSERT(validateConfig(config_) == fw::Status::Ok);
  backoff_ns_ = config_.backoff_initial_ns;
  reserved_ = slot_->forEachBuffer([&](hal::TofFrame& f) { return f.reserve(config_.max_width, config_.max_height); });
}

TofStreamer::~TofStreamer() { shutdown(); }

hal::TofDeviceInfo TofStreamer::info() const {
  std::lock_guard<std::mutex> lock(info_mutex_);
  return info_shared_;
}

fw::Status TofStreamer::start() {
  const LinkState s = state();
  if (s == LinkState::Streaming || s == LinkState::Backoff || s == LinkState::Connecting) return fw::Status::Ok;
  if (reserved_ != fw::Status::Ok) return reserved_;
  setState(LinkState::Connecting);
  const fw::Status r = connectOnce();
  if (r != fw::Status::Ok) failedAttempt();
  return r;
}

fw::Status TofStreamer::configure() {
  FW_TRY(link_.controlOut(static_cast<uint8_t>(Request::SetIntegrationTime), config_.integration_us,
                          config_.control_timeout_ms));
  FW_TRY(link_.controlOut(static_cast<uint8_t>(Request::SetModulation), config_.modulation_100khz,
                          config_.control_timeout_ms));
  FW_TRY(link_.controlOut(static_cast<uint8_t>(Request::SetFramePeriod), config_.frame_period_ms,
                          config_.control_timeout_ms));
  return fw::Status::Ok;
}

fw::Status TofStreamer::connectOnce() {
  fw::Status last = fw::Status::NotReady;
  for (uint32_t index = 0; index < config_.max_devices; ++index) {
    fw::Status s = link_.open(config_.vid, config_.pid, index);
    if (s == fw::Status::NotReady) break;  // no more matching devices
    if (s != fw::Status::Ok) {
      last = s;
      continue;
    }
    uint8_t raw[kInfoSize];
    uint16_t got = 0;
    hal::TofDeviceInfo info;
    s = link_.controlIn(static_cast<uint8_t>(Request::GetInfo), 0, raw, sizeof raw, got, config_.control_timeout_ms);
    if (s == fw::Status::Ok) s = decodeInfo(raw, got, info);
    // A mode larger than the buffers reserved at start-up cannot be streamed: refuse the device.
    if (s == fw::Status::Ok && uint32_t{info.width} * info.height > slot_->back().capacity())
      s = fw::Status::Unsupported;
    if (s == fw::Status::Ok && config_.serial[0] != 0 &&
        std::strncmp(info.serial, config_.serial, sizeof(info.serial)) != 0) {
      link_.close();  // someone else's camera
      last = fw::Status::NotReady;
      continue;
    }
    if (s == fw::Status::Ok) s = configure();
    if (s == fw::Status::Ok) s = link_.controlOut(static_cast<uint8_t>(Request::Start), 0, config_.control_timeout_ms);
    if (s == fw::Status::Ok) {
      assembler_.reset();
      assembler_.setResolution(info.width, info.height);
      ts_anchored_ = false;
      info_io_ = info;
      s = link_.startStreaming(*this);
    }
    if (s != fw::Status::Ok) {
      link_.close();
      last = s;
      continue;
    }
    {
      std::lock_guard<std::mutex> lock(info_mutex_);
      info_shared_ = info;
    }
    if (ever_connected_.load(std::memory_order_relaxed)) {
      Counters::inc(counters_.reconnects);
      if (attempt_by_hotplug_) Counters::inc(counters_.found_by_hotplug);
      if (attempt_by_timer_) Counters::inc(counters_.found_by_backoff);
    }
    ever_connected_.store(true, std::memory_order_relaxed);
    backoff_ns_ = config_.backoff_initial_ns;
    last_frame_ns_ = clock_.nowNs();
    last_frames_ = counters_.frames.load(std::memory_order_relaxed);
    setState(LinkState::Streaming);
    return fw::Status::Ok;
  }
  Counters::inc(counters_.open_failures);
  return last;
}

void TofStreamer::enterBackoff(int64_t delay_ns) {
  next_attempt_ns_ = clock_.nowNs() + delay_ns;
  setState(LinkState::Backoff);
}

void TofStreamer::failedAttempt() {
  // Wait the current delay, and double it (up to the cap) for the attempt after.
  enterBackoff(backoff_ns_);
  backoff_ns_ = (backoff_ns_ > config_.backoff_max_ns / 2) ? config_.backoff_max_ns : backoff_ns_ * 2;
}

void TofStreamer::teardown(bool device_present) {
  // Bounded: on a Timeout the transfers are abandoned to the close that follows.
  if (link_.stopStreaming(config_.cancel_bound_ms) == fw::Status::Timeout) Counters::inc(counters_.cancel_timeouts);
  if (device_present) (void)link_.controlOut(static_cast<uint8_t>(Request::Stop), 0, config_.control_timeout_ms);
  link_.close();
}

void TofStreamer::step() {
  switch (state()) {
    case LinkState::Idle:
    case LinkState::Stopped: clock_.sleepUntilNs(clock_.nowNs() + int64_t{config_.pump_timeout_ms} * 1'000'000); return;
    case LinkState::Connecting:
    case LinkState::Backoff: {
      const int64_t now = clock_.nowNs();
      const bool backing_off = state() == LinkState::Backoff;
      const bool arrived = backing_off && link_.takeArrival();
      if (arrived) Counters::inc(counters_.hotplug_arrivals);
      if (backing_off && now < next_attempt_ns_ && !arrived) {
        const int64_t wake = now + int64_t{config_.pump_timeout_ms} * 1'000'000;
        clock_.sleepUntilNs(wake < next_attempt_ns_ ? wake : next_attempt_ns_);
        return;
      }
      attempt_by_hotplug_ = arrived;
      attempt_by_timer_ = backing_off && !arrived;  // a stall's reopen is neither
      setState(LinkState::Connecting);
      if (connectOnce() != fw::Status::Ok) failedAttempt();
      return;
    }
    case LinkState::Streaming: {
      const fw::Status s = link_.pump(config_.pump_timeout_ms);
      const int64_t now = clock_.nowNs();
      if (s == fw::Status::Disconnected) {
        Counters::inc(counters_.disconnects);
        teardown(false);
        backoff_ns_ = config_.backoff_initial_ns;
        failedAttempt();
        return;
      }
      const uint64_t frames = counters_.frames.load(std::memory_order_relaxed);
      if (frames != last_frames_) {
        last_frames_ = frames;
        last_frame_ns_ = now;
      } else if (now - last_frame_ns_ > config_.stall_timeout_ns) {
        // A stalled device: reset the port, then reopen at once (backoff only if that fails).
        Counters::inc(counters_.stalls);
        if (link_.stopStreaming(config_.cancel_bound_ms) == fw::Status::Timeout)
          Counters::inc(counters_.cancel_timeouts);
        (void)link_.resetDevice();
        link_.close();
        backoff_ns_ = config_.backoff_initial_ns;
        setState(LinkState::Connecting);
      }
      return;
    }
  }
}

void TofStreamer::shutdown() {
  const LinkState s = state();
  if (s == LinkState::Streaming) teardown(true);
  if (s == LinkState::Backoff || s == LinkState::Connecting) link_.close();
  if (s != LinkState::Idle) setState(LinkState::Stopped);
}

fw::Status TofStreamer::poll(hal::TofFrame& out) {
  if (slot_->update()) {
    if (out.capacity() < slot_->front().pixels()) return fw::Status::NoSpace;  // `out` reserved too small
    out = slot_->front();
    return fw::Status::Ok;
  }
  const LinkState s = state();
  const bool gone =
      (s == LinkState::Backoff || s == LinkState::Connecting) && ever_connected_.load(std::memory_order_relaxed);
  return gone ? fw::Status::Disconnected : fw::Status::NotReady;
}

void TofStreamer::onChunk(const uint8_t* data, size_t n, bool short_packet) { assembler_.feed(data, n, short_packet); }

void TofStreamer::onTransferError() { Counters::inc(counters_.transfer_errors); }

void TofStreamer::frameComplete(const FrameHeader& h) {
  hal::TofFrame& f = slot_->back();
  const int64_t now = clock_.nowNs();
  const int64_t ts_ns = static_cast<int64_t>(h.timestamp_us) * 1000;
  if (!ts_anchored_ || h.timestamp_us < last_ts_us_) {
    ts_offset_ns_ = now - ts_ns;
    ts_anchored_ = true;
  }
  last_ts_us_ = h.timestamp_us;
  f.t_capture_ns = ts_offset_ns_ + ts_ns;
  f.intrinsics = info_io_.intrinsics;
  slot_->publish();
}

}  // namespace drv::usbtof
