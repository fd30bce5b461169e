// The renderer's error report: a fw::Status for the caller's logic and one human-readable line for the
// maintainer ("EGL: eglInitialize on the surfaceless Mesa platform failed: EGL_NOT_INITIALIZED ...").
#pragma once

#include "firmware/base/status.hpp"

namespace render {

//! One error line; empty (text[0] == 0) when nothing failed.
struct Error {
  char text[256] = {};
};

//! Formats `fmt` into `err` (when not null, truncating safely) and returns `s`.
fw::Status fail(Error* err, fw::Status s, const char* fmt, ...) __attribute__((format(printf, 3, 4)));

//! The name of an EGL error code ("EGL_BAD_DISPLAY"), or "EGL error 0x...." for an unknown one.
const char* eglErrorName(int code);
//! The name of a GL error code ("GL_INVALID_ENUM").
const char* glErrorName(unsigned code);

}  // namespace render
