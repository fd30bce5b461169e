// SlotRing<T>: a lock-free single-producer / single-consumer ring of slots allocated once by the
// constructor, for values too large to copy through a queue (the recorder's frames). Unlike SpscRing<T, N>
// (spsc_ring.hpp: values copied in and out, capacity fixed at compile time) the capacity is chosen at
// start-up and each side works on its slot in place. The producer fills a slot (tryAcquire, then commit)
// and never waits: a full ring returns null, and the caller counts the drop. The consumer reads the oldest
// slot (peek, then release). Indices are free-running 32-bit counters; each side writes only its own.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>

#include "firmware/base/fw_assert.hpp"
#include "firmware/base/status.hpp"

namespace fw {

template <typename T>
class SlotRing {
 public:
  explicit SlotRing(uint32_t capacity) : cap_(capacity < 1 ? 1 : capacity), slots_(std::make_unique<T[]>(cap_)) {}
  SlotRing(const SlotRing&) = delete;
  SlotRing& operator=(const SlotRing&) = delete;

  //! Producer: the slot to fill, or null when the ring is full.
  T* tryAcquire() {
    const uint32_t h = head_.load(std::memory_order_relaxed);
    if (h - tail_.load(std::memory_order_acquire) >= cap_) return nullptr;
    return &slots_[h % cap_];
  }
  //! Producer: publishes the slot returned by tryAcquire().
  void commit() { head_.store(head_.load(std::memory_order_relaxed) + 1, std::memory_order_release); }

  //! Consumer: the oldest committed slot, or null when empty.
  T* peek() {
    const uint32_t t = tail_.load(std::memory_order_relaxed);
    if (head_.load(std::memory_order_acquire) == t) return nullptr;
    return &slots_[t % cap_];
  }
  //! Consumer: frees the slot returned by peek().
  void release() { tail_.store(tail_.load(std::memory_order_relaxed) + 1, std::memory_order_release); }

  uint32_t capacity() const { return cap_; }
  //! Start-up only, before either side runs: calls `fn` on every slot (to reserve a frame's planes).
  template <typename Fn>
  Status forEachSlot(Fn&& fn) {
    for (uint32_t i = 0; i < cap_; ++i) FW_TRY(fn(slots_[i]));
    return Status::Ok;
  }
  //! Slots in use (either side; a snapshot).
  uint32_t size() const { return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire); }

 private:
  const uint32_t cap_;
  std::unique_ptr<T[]> slots_;
  alignas(64) std::atomic<uint32_t> head_{0};
  alignas(64) std::atomic<uint32_t> tail_{0};
};

}  // namespace fw
