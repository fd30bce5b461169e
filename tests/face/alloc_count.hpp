// Counts malloc/calloc/realloc (linker --wrap) and operator new while armed.
#pragma once

#include <cstdint>

namespace facetest {
//! Arming resets the count; disarming stops counting.
void armAllocCount(bool on);
uint64_t allocCount();
}  // namespace facetest
