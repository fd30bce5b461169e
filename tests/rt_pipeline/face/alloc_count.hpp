// Counts malloc/calloc/realloc (linker --wrap) and operator new while armed, on every thread: the face
// tests' names for tests/alloc_counter (which test_face_track links).
#pragma once

#include <cstdint>

#include "tests/alloc_counter/alloc_counter.hpp"

namespace facetest {
//! Arming resets the count; disarming stops counting.
inline void armAllocCount(bool on) { on ? alloc_counter::arm() : alloc_counter::disarm(); }
inline uint64_t allocCount() { return alloc_counter::count(); }
}  // namespace facetest
