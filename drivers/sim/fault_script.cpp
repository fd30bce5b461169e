#include "drivers/sim/fault_script.hpp"

#include <cmath>

#include "drivers/sim/sim_rng.hpp"

namespace drv::sim {

const SensorFault* faultFor(const SensorFault* faults, uint32_t n, uint64_t i, SensorFault::Kind k) {
  for (uint32_t f = 0; f < n; ++f) {
    const SensorFault& s = faults[f];
    if (s.kind != k || i < s.first_frame) continue;
    if (s.every ? (i - s.first_frame) % s.every < s.count : i < s.first_frame + s.count) return &s;
  }
  return nullptr;
}

FaultyTofCamera::FaultyTofCamera(hal::TofCamera& inner, hal::TofTrigger* inner_trigger, hal::Clock& clock,
                                 uint64_t noise_seed)
    : inner_(inner), inner_trigger_(inner_trigger), clock_(clock), seed_(noise_seed) {}

fw::Status FaultyTofCamera::init(const SensorFault* faults, uint32_t n, uint16_t w, uint16_t h, fw::ErrorText* what) {
  if (n > kMaxSensorFaults) {
    return fw::fail(what, fw::Status::InvalidArg, "too many sensor faults (at most 32)");
  }
  for (uint32_t f = 0; f < n; ++f)
    if (faults[f].count == 0 || (faults[f].every != 0 && faults[f].every < faults[f].count)) {
      return fw::fail(what, fw::Status::InvalidArg,
                      "a sensor fault needs a count of at least 1 and a period of at least its count");
    }
  n_ = n;
  for (uint32_t f = 0; f < n; ++f) faults_[f] = faults[f];
  bool delays = false;
  for (uint32_t f = 0; f < n; ++f) delays = delays || faults_[f].kind == SensorFault::kDelay;
  if (delays && held_.reserve(w, h) != fw::Status::Ok) {
    return fw::fail(what, fw::Status::NoSpace, "no memory for the fault script's held frame");
  }
  return fw::Status::Ok;
}

fw::Status FaultyTofCamera::trigger(uint64_t frame, int64_t* handed_over_ns) {
  if (!inner_trigger_) return fw::Status::NotReady;
  triggered_ = true;
  const fw::Status s = inner_trigger_->trigger(frame, handed_over_ns);
  const SensorFault* d = find(frame, SensorFault::kDelay);
  if (s == fw::Status::Ok && d && handed_over_ns) {
    *handed_over_ns -= d->delay_ns;
    delayed_.fetch_add(1, std::memory_order_relaxed);
  }
  return s;
}

fw::Status FaultyTofCamera::poll(hal::TofFrame& out) {
  fw::Status s = inner_.poll(out);
  if (s != fw::Status::Ok) {
    // Nothing new from the camera: a held (delayed) frame may have come due.
    if (holding_ && clock_.nowNs() >= held_due_ns_) {
      holding_ = false;
      out = held_;
      handed_over_.fetch_add(1, std::memory_order_relaxed);
      return fw::Status::Ok;
    }
    return s;
  }
  const uint64_t i = out.seq;
  if (find(i, SensorFault::kUnplug)) {
    if (!unplugged_) disconnects_.fetch_add(1, std::memory_order_relaxed);
    unplugged_ = true;
    holding_ = false;
    unplugged_frames_.fetch_add(1, std::memory_order_relaxed);
    return fw::Status::Disconnected;
  }
  if (unplugged_) {
    unplugged_ = false;
    reconnects_.fetch_add(1, std::memory_order_relaxed);
  }
  if (find(i, SensorFault::kDrop)) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return fw::Status::NotReady;
  }
  if (const SensorFault* b = find(i, SensorFault::kBad)) {
    damage(out, i, b->first_frame);
    bad_frames_.fetch_add(1, std::memory_order_relaxed);
  }
  holding_ = false;  // a newer frame supersedes a held one
  const SensorFault* d = triggered_ ? nullptr : find(i, SensorFault::kDelay);
  if (d && clock_.nowNs() < out.t_capture_ns + d->delay_ns && held_.capacity() >= out.pixels()) {
    held_ = out;
    holding_ = true;
    held_due_ns_ = out.t_capture_ns + d->delay_ns;
    delayed_.fetch_add(1, std::memory_order_relaxed);
    return fw::Status::NotReady;
  }
  handed_over_.fetch_add(1, std::memory_order_relaxed);
  return fw::Status::Ok;
}

void FaultyTofCamera::damage(hal::TofFrame& f, uint64_t i, uint64_t first) const {
  const uint32_t n = uint32_t{f.width} * f.height;
  switch ((i - first) % 4) {
    case 0:  // a torn header: no geometry
      f.width = 0;
      break;
    case 1:  // a stale timestamp: ten seconds back
      f.t_capture_ns -= 10'000'000'000;
      break;
    case 2:  // nothing measured: every pixel invalid
      for (uint32_t p = 0; p < n; ++p) {
        f.z[p] = 0.0f;
        f.amplitude[p] = 0;
      }
      break;
    default: {  // full-amplitude noise at random depths (the worst case for the point budget)
      SplitMix64 rng(frameSeed(seed_ ^ 0xbadull, i));
      const hal::TofIntrinsics& k = f.intrinsics;
      for (uint32_t p = 0; p < n; ++p) {
        const float z = 0.2f + 2.5f * rng.uniform();
        const float u = static_cast<float>(p % f.width), v = static_cast<float>(p / f.width);
        f.x[p] = (u - k.cx) * z / k.fx;
        f.y[p] = (v - k.cy) * z / k.fy;
        f.z[p] = z;
        f.distance_m[p] = std::sqrt(f.x[p] * f.x[p] + f.y[p] * f.y[p] + z * z);
        f.amplitude[p] = static_cast<uint16_t>(2000 + (rng.next() & 0x3ff));
      }
      break;
    }
  }
}

FaultCounters FaultyTofCamera::counters() const {
  FaultCounters c;
  c.handed_over = handed_over_.load(std::memory_order_relaxed);
  c.dropped = dropped_.load(std::memory_order_relaxed);
  c.delayed = delayed_.load(std::memory_order_relaxed);
  c.disconnects = disconnects_.load(std::memory_order_relaxed);
  c.reconnects = reconnects_.load(std::memory_order_relaxed);
  c.unplugged_frames = unplugged_frames_.load(std::memory_order_relaxed);
  c.bad_frames = bad_frames_.load(std::memory_order_relaxed);
  return c;
}

}  // namespace drv::sim
