// Counts every heap allocation of the process while armed: this test binary replaces malloc, calloc,
// realloc and the aligned allocators (glibc supports replacing them; the replacements forward to
// __libc_malloc and friends), so allocations inside libc (printf) and inside shared libraries (libsystemd)
// are counted too, not only those of the statically linked firmware code. operator new goes through malloc.
#pragma once

#include <cstdint>

namespace health_test {

void armAllocCounter();
//! Stops counting and returns the allocations seen since armAllocCounter().
uint64_t disarmAllocCounter();

}  // namespace health_test
