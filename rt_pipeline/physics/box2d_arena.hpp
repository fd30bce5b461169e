// The static arena that serves Box2D's memory.
//
// Box2D 2.4 routes every allocation of its own (block-allocator chunks, broad-phase trees and buffers,
// solver scratch beyond its 100 KiB stack) through b2Alloc_Default / b2Free_Default. Debian's libbox2d.so
// calls them through its PLT, so the definitions in box2d_arena.cpp, linked into the executable, take
// precedence over the library's own (malloc-based) ones; test_physics_alloc checks that they really do.
//
// The arena is one static block of kArenaBytes + kArenaReserveBytes, managed as an address-ordered
// first-fit free list with coalescing (Box2D holds a few dozen blocks: the walk is short and bounded by
// the block count). The limit applies to the footprint (the highest offset in use, fragmentation
// included). Allocations past the configured limit still succeed from the reserve but set the
// `exhausted` flag, which the physics stage turns into a counted error and a scene reset after the step.
// Only when the reserve too is spent does it fall back to malloc (counted as heap_fallbacks), because
// Box2D cannot handle a null return; the stage treats that the same way.
//
// One arena per process (b2Alloc_Default is a global function). Single-threaded: only the RT executive
// thread runs Box2D.
#pragma once

#include <cstddef>
#include <cstdint>

namespace rt::phys {

struct ArenaStats {
  uint64_t allocs = 0;  //!< b2Alloc calls served (arena, reserve or fallback)
  uint64_t frees = 0;
  uint64_t heap_fallbacks = 0;  //!< served by malloc because the reserve was spent too
  uint64_t exhaustions = 0;     //!< allocations that ran past the limit
  size_t live_bytes = 0;        //!< bytes in use now (headers included)
  size_t high_water = 0;        //!< footprint: the highest arena offset in use since the last resetHighWater()
  size_t limit = 0;             //!< usable bytes
  size_t capacity = 0;          //!< usable + reserve
};

class Box2dArena {
 public:
  //! Sets the usable size (clamped to kArenaBytes); takes effect for allocations from now on.
  static void setLimit(size_t bytes);
  static void* allocate(size_t n);
  static void release(void* p);
  //! True once an allocation ran past the limit (or fell back to malloc); cleared by clearExhausted().
  static bool exhausted();
  static void clearExhausted();
  static void resetHighWater();
  static ArenaStats stats();
  //! Whether `p` lies inside the static block.
  static bool owns(const void* p);
};

}  // namespace rt::phys
