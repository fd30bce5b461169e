// Status and Result: errors as values (no exceptions anywhere in firmware code).
//
// Drivers map errno / library codes to Status at their edge; everything above the HAL sees only these.
#pragma once

#include <cstdint>

#include "firmware/base/fw_assert.hpp"

namespace fw {

//! Outcome of an operation. Add values at the end only: they appear in logs.
enum class [[nodiscard]] Status : uint8_t{
    Ok = 0,
    NotReady,      //!< nothing available yet (no new frame); try again later
    Timeout,       //!< a bounded wait ran out
    Disconnected,  //!< the device went away
    Busy,          //!< resource held elsewhere
    InvalidArg,    //!< a parameter or input value is out of its documented range
    NoSpace,       //!< a fixed-capacity buffer is full
    IoError,       //!< a read or write failed
    BadData,       //!< input is malformed (file, USB frame)
    Unsupported,   //!< a valid request this build cannot serve
};

//! Short stable name for logs and JSON.
const char* statusName(Status s);

//! A value or the Status explaining why there is none.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T v) : value_(v) {}                                     // NOLINT: `return value;`
  Result(Status s) : status_(s) { FW_ASSERT(s != Status::Ok); }  // NOLINT: `return Status::X;`
  bool ok() const { return status_ == Status::Ok; }
  Status status() const { return status_; }
  const T& value() const {
    FW_ASSERT(ok());
    return value_;
  }

 private:
  T value_{};
  Status status_ = Status::Ok;
};

}  // namespace fw

//! Return early with the Status of `expr` when it is not Ok.
#define FW_TRY(expr)                                     \
  do {                                                   \
    const ::fw::Status fw_try_s_ = (expr);               \
    if (fw_try_s_ != ::fw::Status::Ok) return fw_try_s_; \
  } while (0)
