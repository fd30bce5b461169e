// The renderer's error names. A failure is reported as everywhere in the firmware: a fw::Status for the
// caller's logic and one human-readable line in a fw::ErrorText for the maintainer ("EGL: eglInitialize on the
// surfaceless Mesa platform failed: EGL_NOT_INITIALIZED ...").
#pragma once

#include "firmware/base/error_text.hpp"

namespace render {

//! The name of an EGL error code ("EGL_BAD_DISPLAY"), or "EGL error 0x...." for an unknown one.
const char* eglErrorName(int code);
//! The name of a GL error code ("GL_INVALID_ENUM").
const char* glErrorName(unsigned code);

}  // namespace render
