#include "drivers/kinect2/depth_stream.hpp"

#include <cstring>
#include <ctime>

namespace kinect2 {

namespace {

// CPU time of the calling thread (no allocation, no system call on Linux's vDSO clocks).
int64_t threadCpuNs() {
  timespec ts{};
  if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) != 0) return 0;
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

fw::Status DepthStream::start(const DepthParams& cam, const uint8_t* p0_answer, std::size_t p0_len,
                              const DecoderOptions& opt) {
  started_ = false;
  FW_TRY(asm_.reserve());
  if (raw_.size() != std::size_t{kRawRingFrames} * kFrameBytes)
    FW_TRY(raw_.reserve(std::size_t{kRawRingFrames} * kFrameBytes));
  head_.store(0, std::memory_order_relaxed);
  tail_.store(0, std::memory_order_relaxed);
  // The decoder reserves the frame it is given; the slot's other two buffers get the same mode.
  FW_TRY(dec_.start(cam, p0_answer, p0_len, opt, slot_.back()));
  const uint16_t w = dec_.width(), h = dec_.height();
  const hal::TofIntrinsics in = dec_.intrinsics();
  const fw::Status s = slot_.forEachBuffer([w, h, in](hal::TofFrame& f) {
    if (f.capacity() < uint32_t{w} * h) {
      const fw::Status r = f.reserve(w, h);
      if (r != fw::Status::Ok) return r;
    }
    f.intrinsics = in;
    return fw::Status::Ok;
  });
  if (s != fw::Status::Ok) return s;
  started_ = true;
  return fw::Status::Ok;
}

bool DepthStream::onPacket(const uint8_t* p, std::size_t len, int64_t now_ns) {
  if (!started_) return false;
  if (!asm_.feed(p, len)) return false;
  const uint32_t head = head_.load(std::memory_order_relaxed);
  if (head - tail_.load(std::memory_order_acquire) >= kRawRingFrames) {
    ring_full_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  const uint32_t i = head % kRawRingFrames;
  std::memcpy(raw_.data() + std::size_t{i} * kFrameBytes, asm_.frame(), kFrameBytes);
  meta_[i] = {asm_.frameSequence(), now_ns};
  head_.store(head + 1, std::memory_order_release);
  return true;
}

bool DepthStream::decodePending() {
  if (!started_) return false;
  uint32_t tail = tail_.load(std::memory_order_relaxed);
  const uint32_t head = head_.load(std::memory_order_acquire);
  if (tail == head) return false;
  if (head - tail > 1) {
    // Behind: only the newest queued frame is decoded; the older ones are skipped (and counted).
    skipped_.fetch_add(head - 1 - tail, std::memory_order_relaxed);
    tail = head - 1;
  }
  const uint32_t i = tail % kRawRingFrames;
  hal::TofFrame& f = slot_.back();
  const int64_t cpu0 = threadCpuNs();
  const fw::Status s = dec_.decode(raw_.data() + std::size_t{i} * kFrameBytes, kFrameBytes, f);
  const int64_t cpu = threadCpuNs() - cpu0;
  if (cpu > 0) decode_cpu_ns_.fetch_add(static_cast<uint64_t>(cpu), std::memory_order_relaxed);
  const RawMeta m = meta_[i];
  tail_.store(tail + 1, std::memory_order_release);  // the slot is free again
  if (s != fw::Status::Ok) {
    decode_errors_.fetch_add(1, std::memory_order_relaxed);
    return true;
  }
  f.seq = m.seq;
  f.t_capture_ns = m.t_ns;
  slot_.publish();
  decoded_.fetch_add(1, std::memory_order_relaxed);
  return true;
}

fw::Status DepthStream::poll(hal::TofFrame& out) {
  if (!started_) return fw::Status::NotReady;
  if (!slot_.update()) return fw::Status::NotReady;
  const hal::TofFrame& f = slot_.front();
  if (out.capacity() < f.pixels()) return fw::Status::InvalidArg;
  out = f;
  return fw::Status::Ok;
}

}  // namespace kinect2
