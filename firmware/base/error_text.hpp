// ErrorText: the one carrier of an error's Status and its human-readable line, everywhere in the firmware.
//
// A function that can fail returns fw::Status and, when the caller passes one, fills an ErrorText with one
// line that says what failed and why ("bun0.pcd:11: DATA 'foo' is not ascii, binary or binary_compressed",
// "EGL: eglInitialize ... failed: EGL_NOT_INITIALIZED"). Fixed capacity, no allocation, truncation is safe
// (the text always ends in NUL), so it may live on the frame loop's stack. Typical use:
//
//   return fw::fail(err, Status::BadData, "%s:%u: bad header", name, line);  // err may be null
#pragma once

#include <cstdarg>
#include <cstddef>

#include "firmware/base/status.hpp"

namespace fw {

struct ErrorText {
  //! Room for the text, the terminating NUL included; a longer message is cut.
  static constexpr std::size_t kCapacity = 320;

  Status status = Status::Ok;  //!< the Status of the last set(); Ok when nothing failed
  char text[kCapacity] = {};   //!< the line; empty (text[0] == 0) when nothing failed

  bool empty() const { return text[0] == '\0'; }
  const char* c_str() const { return text; }
  void clear();

  //! Replaces the text with `fmt` formatted, records `s` and returns it.
  Status set(Status s, const char* fmt, ...) __attribute__((format(printf, 3, 4)));
  Status vset(Status s, const char* fmt, va_list args) __attribute__((format(printf, 3, 0)));
  //! Appends `fmt` formatted to the text (cut at the capacity); the status stays.
  void append(const char* fmt, ...) __attribute__((format(printf, 2, 3)));
  void vappend(const char* fmt, va_list args) __attribute__((format(printf, 2, 0)));
  //! Puts `fmt` formatted in front of the text ("file.pcd: " + "line 3: ..."); the status stays.
  void prefix(const char* fmt, ...) __attribute__((format(printf, 2, 3)));
};

//! Formats `fmt` into `err` when it is not null and returns `s`, so that a failing path reads
//! `return fail(err, Status::InvalidArg, "...");`.
Status fail(ErrorText* err, Status s, const char* fmt, ...) __attribute__((format(printf, 3, 4)));

}  // namespace fw
