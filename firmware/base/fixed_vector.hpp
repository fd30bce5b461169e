// FixedVector: a vector with its capacity fixed at compile time and its storage inline.
// A full vector refuses the push and counts the drop (the count is exported as telemetry).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <type_traits>

#include "firmware/base/fw_assert.hpp"

namespace fw {

template <typename T, std::size_t N>
class FixedVector {
  static_assert(std::is_trivially_copyable_v<T>, "keep RT payloads trivially copyable");

 public:
  [[nodiscard]] bool push(const T& v) {
    if (size_ == N) {
      ++dropped_;
      return false;
    }
    items_[size_++] = v;
    return true;
  }
  void clear() { size_ = 0; }
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  static constexpr std::size_t capacity() { return N; }
  uint32_t dropped() const { return dropped_; }
  T& operator[](std::size_t i) {
    FW_ASSERT(i < size_);
    return items_[i];
  }
  const T& operator[](std::size_t i) const {
    FW_ASSERT(i < size_);
    return items_[i];
  }
  std::span<const T> view() const { return {items_.data(), size_}; }
  std::span<T> span() { return {items_.data(), size_}; }

 private:
  std::array<T, N> items_{};
  std::size_t size_ = 0;
  uint32_t dropped_ = 0;
};

}  // namespace fw
