// FW_ASSERT: for the firmware's own invariants only, never for hardware results or input
// (those are Status values). A failed assertion logs file and line, then aborts so that the
// supervisor's watchdog strokes stop and the kiosk is restarted by systemd or the hardware watchdog.
#pragma once

namespace fw {
[[noreturn]] void assertFailed(const char* file, int line, const char* expr);
}  // namespace fw

#define FW_ASSERT(cond)                                                              \
  do {                                                                               \
    if (__builtin_expect(!(cond), 0)) ::fw::assertFailed(__FILE__, __LINE__, #cond); \
  } while (0)
