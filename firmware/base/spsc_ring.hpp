// SpscRing<T, N>: a bounded lock-free single-producer / single-consumer queue with storage inside the
// object. push() never blocks: on a full ring it refuses the value and counts the drop, so a real-time
// producer is never held up by a slow consumer. N must be a power of two. Values too large to
// copy (frames) go through a SlotRing (slot_ring.hpp) instead, filled and read in place.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>

namespace fw {

template <typename T, uint32_t N>
class SpscRing {
  static_assert(N >= 2 && (N & (N - 1)) == 0, "capacity must be a power of two");

 public:
  SpscRing() = default;
  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  //! Producer: false (and one more drop counted) when the ring is full.
  bool push(const T& v) {
    const uint32_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_.load(std::memory_order_acquire) >= N) {
      drops_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    buf_[head & (N - 1)] = v;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }
  //! Consumer: false when empty.
  bool pop(T& out) {
    const uint32_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_.load(std::memory_order_acquire)) return false;
    out = buf_[tail & (N - 1)];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }
  uint32_t size() const { return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire); }
  static constexpr uint32_t capacity() { return N; }
  //! Values refused because the ring was full (any thread).
  uint64_t drops() const { return drops_.load(std::memory_order_relaxed); }

 private:
  alignas(64) std::atomic<uint32_t> head_{0};  // written by the producer
  alignas(64) std::atomic<uint32_t> tail_{0};  // written by the consumer
  alignas(64) std::atomic<uint64_t> drops_{0};
  T buf_[N]{};
};

}  // namespace fw
