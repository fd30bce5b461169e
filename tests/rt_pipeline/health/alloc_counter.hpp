// Counts every heap allocation of the process while armed: the health tests' names for tests/alloc_counter
// in its whole-process form (test_alloc_counter_process, which test_health and test_health_notify link). It
// replaces malloc, calloc, realloc and the aligned allocators (glibc supports replacing them; the
// replacements forward to __libc_malloc and friends), so allocations inside libc (printf) and inside shared
// libraries (libsystemd) are counted too, not only those of the statically linked firmware code. operator
// new goes through malloc.
#pragma once

#include <cstdint>

#include "tests/alloc_counter/alloc_counter.hpp"

namespace health_test {

inline void armAllocCounter() { alloc_counter::arm(); }
//! Stops counting and returns the allocations seen since armAllocCounter().
inline uint64_t disarmAllocCounter() {
  alloc_counter::disarm();
  return alloc_counter::count();
}

}  // namespace health_test
