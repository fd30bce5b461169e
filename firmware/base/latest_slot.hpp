// LatestSlot<T>: a lock-free single-writer / single-reader hand-off of the latest value (a triple buffer).
//
// The writer fills the back buffer and publishes it with one atomic exchange; the reader takes the newest
// published buffer with one atomic exchange. Neither side ever blocks or waits for the other, no value is
// torn, and a slow reader simply skips values (it always sees the latest one published before its read).
// Used for the ToF I/O thread -> executive frame hand-off, the physics scene -> renderer snapshot and the
// face tracker -> renderer eye positions. T must be copyable; all storage is inside the object.
#pragma once

#include <atomic>
#include <cstdint>

#include "firmware/base/status.hpp"

namespace fw {

template <typename T>
class LatestSlot {
 public:
  LatestSlot() = default;
  LatestSlot(const LatestSlot&) = delete;
  LatestSlot& operator=(const LatestSlot&) = delete;

  //! Start-up only, before either side runs: calls `fn` on each of the three buffers (to reserve a
  //! frame's planes for the camera's mode, say). Stops at, and returns, the first non-Ok Status.
  template <typename Fn>
  Status forEachBuffer(Fn&& fn) {
    for (T& b : buf_) FW_TRY(fn(b));
    return Status::Ok;
  }

  //! Writer side: the buffer to fill. Stays the writer's until publish().
  T& back() { return buf_[back_]; }
  //! Writer side: makes back() the latest value; back() then refers to a fresh (stale-content) buffer.
  void publish() {
    const uint8_t prev = middle_.exchange(static_cast<uint8_t>(back_ | kFresh), std::memory_order_acq_rel);
    back_ = prev & kIndexMask;
    published_.fetch_add(1, std::memory_order_relaxed);
  }
  //! Writer side: copies `value` in and publishes it.
  void publish(const T& value) {
    back() = value;
    publish();
  }

  //! Reader side: true when a value newer than the last read was published; front() then holds it.
  bool update() {
    if (!(middle_.load(std::memory_order_relaxed) & kFresh)) return false;
    const uint8_t prev = middle_.exchange(front_, std::memory_order_acq_rel);
    front_ = prev & kIndexMask;
    return true;
  }
  //! Reader side: the newest value taken by update() (value-initialised before the first publish).
  const T& front() const { return buf_[front_]; }
  //! Values published so far (any thread; relaxed).
  uint64_t published() const { return published_.load(std::memory_order_relaxed); }

 private:
  static constexpr uint8_t kIndexMask = 0x03;
  static constexpr uint8_t kFresh = 0x04;
  T buf_[3]{};
  uint8_t back_ = 0;                // writer-owned
  uint8_t front_ = 1;               // reader-owned
  std::atomic<uint8_t> middle_{2};  // shared: index | kFresh
  std::atomic<uint64_t> published_{0};
};

}  // namespace fw
