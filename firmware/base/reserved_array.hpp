// ReservedArray<T>: an array whose length is chosen once at start-up (from the camera's mode, a
// configured capacity) and never changes afterwards.
//
// reserve(n) allocates n value-initialised elements; it is the only operation that allocates, and it is
// for start-up only (before the frame loop). After it, size() is the reserved length, data() and
// operator[] reach the storage, and nothing ever reallocates: copy-assignment copies the other array's
// elements into this one's existing storage (no allocation), which must be at least as long (an
// assertion: the caller reserved both from the same mode). Copy construction is deleted so that a frame
// is never duplicated by accident (that would allocate); move keeps the storage.
#pragma once

#include <cstddef>
#include <cstring>
#include <memory>
#include <new>
#include <type_traits>

#include "firmware/base/fw_assert.hpp"
#include "firmware/base/status.hpp"

namespace fw {

template <typename T>
class ReservedArray {
  static_assert(std::is_trivially_copyable_v<T>, "keep RT payloads trivially copyable");

 public:
  ReservedArray() = default;
  ReservedArray(const ReservedArray&) = delete;
  ReservedArray(ReservedArray&& o) noexcept : data_(std::move(o.data_)), size_(o.size_) { o.size_ = 0; }
  ReservedArray& operator=(ReservedArray&& o) noexcept {
    data_ = std::move(o.data_);
    size_ = o.size_;
    o.size_ = 0;
    return *this;
  }
  //! Copies `o`'s elements into this array's storage (no allocation). This array must hold at least as
  //! many; elements past o.size() keep their values.
  ReservedArray& operator=(const ReservedArray& o) {
    if (this == &o) return *this;
    FW_ASSERT(o.size_ <= size_);
    if (o.size_) std::memcpy(data_.get(), o.data_.get(), o.size_ * sizeof(T));
    return *this;
  }

  //! Start-up only: allocates `n` zeroed elements, replacing any earlier storage. NoSpace when the
  //! allocation fails.
  [[nodiscard]] Status reserve(std::size_t n) {
    if (n == size_) {
      clear();
      return Status::Ok;
    }
    data_.reset();
    size_ = 0;
    if (n == 0) return Status::Ok;
    T* p = new (std::nothrow) T[n]();
    if (p == nullptr) return Status::NoSpace;
    data_.reset(p);
    size_ = n;
    return Status::Ok;
  }
  //! Copies `n` elements from `src` into the storage (no allocation). NoSpace when `n` exceeds size().
  [[nodiscard]] Status copyFrom(const T* src, std::size_t n) {
    if (n > size_) return Status::NoSpace;
    if (n) std::memcpy(data_.get(), src, n * sizeof(T));
    return Status::Ok;
  }
  //! Sets every element to `v`.
  void fill(const T& v) {
    for (std::size_t i = 0; i < size_; ++i) data_[i] = v;
  }
  //! Sets every element to zero bits.
  void clear() {
    if (size_) std::memset(static_cast<void*>(data_.get()), 0, size_ * sizeof(T));
  }

  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  T* data() { return data_.get(); }
  const T* data() const { return data_.get(); }
  T* begin() { return data_.get(); }
  T* end() { return data_.get() + size_; }
  const T* begin() const { return data_.get(); }
  const T* end() const { return data_.get() + size_; }
  //! Unchecked, as std::array's (the hot loops of the pipeline index through it); i < size().
  T& operator[](std::size_t i) { return data_[i]; }
  const T& operator[](std::size_t i) const { return data_[i]; }

 private:
  std::unique_ptr<T[]> data_;
  std::size_t size_ = 0;
};

}  // namespace fw
