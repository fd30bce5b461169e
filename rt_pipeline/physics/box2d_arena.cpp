// The static arena behind Box2D's b2Alloc_Default / b2Free_Default (see box2d_arena.hpp).
#include "rt_pipeline/physics/box2d_arena.hpp"

#include <box2d/b2_settings.h>

#include <cstdlib>

#include "firmware/base/fw_assert.hpp"
#include "rt_pipeline/physics/physics_config.hpp"

namespace rt::phys {
namespace {

constexpr uint32_t kAlign = 16;
constexpr uint32_t kNone = 0xFFFFFFFFu;
constexpr size_t kCapacity = size_t{kArenaBytes} + kArenaReserveBytes;

// Every block starts with this header; blocks tile [0, top) without gaps.
struct Header {
  uint32_t size;       // whole block, header included, a multiple of kAlign
  uint32_t prev_size;  // size of the block physically before (0 for the first)
  uint32_t used;
  uint32_t pad;
};
static_assert(sizeof(Header) == kAlign);
// A free block's payload links it into the address-ordered free list.
struct FreeLinks {
  uint32_t next, prev;
};
constexpr uint32_t kMinBlock = sizeof(Header) + kAlign;

alignas(kAlign) unsigned char g_mem[kCapacity];
uint32_t g_top = 0;            // end of the tiled region
uint32_t g_last_size = 0;      // size of the block that ends at g_top (0: none)
uint32_t g_free_head = kNone;  // lowest free block
size_t g_limit = kArenaBytes;
bool g_exhausted = false;
ArenaStats g_stats;

Header* hdr(uint32_t off) { return reinterpret_cast<Header*>(g_mem + off); }
FreeLinks* links(uint32_t off) { return reinterpret_cast<FreeLinks*>(g_mem + off + sizeof(Header)); }

void unlinkFree(uint32_t off) {
  FreeLinks* l = links(off);
  if (l->prev != kNone) links(l->prev)->next = l->next;
  else g_free_head = l->next;
  if (l->next != kNone) links(l->next)->prev = l->prev;
}

// Address-ordered insertion: the walk is bounded by the number of free blocks.
void linkFree(uint32_t off) {
  uint32_t prev = kNone, cur = g_free_head;
  while (cur != kNone && cur < off) {
    prev = cur;
    cur = links(cur)->next;
  }
  FreeLinks* l = links(off);
  l->prev = prev;
  l->next = cur;
  if (prev != kNone) links(prev)->next = off;
  else g_free_head = off;
  if (cur != kNone) links(cur)->prev = off;
}

void noteAlloc(uint32_t block_end, uint32_t size) {
  ++g_stats.allocs;
  g_stats.live_bytes += size;
  if (g_top > g_stats.high_water) g_stats.high_water = g_top;
  if (block_end > g_limit) {
    ++g_stats.exhaustions;
    g_exhausted = true;
  }
}

}  // namespace

void Box2dArena::setLimit(size_t bytes) { g_limit = bytes < kArenaBytes ? bytes : kArenaBytes; }

void* Box2dArena::allocate(size_t n) {
  const size_t want = (n ? n : 1) + sizeof(Header);
  if (want > kCapacity) {  // larger than the whole arena: nothing else could serve it
    ++g_stats.allocs;
    ++g_stats.heap_fallbacks;
    g_exhausted = true;
    return std::malloc(n);
  }
  uint32_t size = uint32_t((want + kAlign - 1) / kAlign * kAlign);
  if (size < kMinBlock) size = kMinBlock;
  // First fit over the free list.
  for (uint32_t off = g_free_head; off != kNone; off = links(off)->next) {
    Header* h = hdr(off);
    if (h->size < size) continue;
    unlinkFree(off);
    if (h->size - size >= kMinBlock) {  // split: the tail stays free
      const uint32_t rest = off + size;
      Header* r = hdr(rest);
      r->size = h->size - size;
      r->prev_size = size;
      r->used = 0;
      if (rest + r->size < g_top) hdr(rest + r->size)->prev_size = r->size;
      else g_last_size = r->size;
      h->size = size;
      linkFree(rest);
    }
    h->used = 1;
    noteAlloc(off + h->size, h->size);
    return g_mem + off + sizeof(Header);
  }
  // Then from the untouched top.
  if (size_t{g_top} + size <= g_limit + kArenaReserveBytes) {
    const uint32_t off = g_top;
    Header* h = hdr(off);
    h->size = size;
    h->prev_size = g_last_size;
    h->used = 1;
    g_top += size;
    g_last_size = size;
    noteAlloc(g_top, size);
    return g_mem + off + sizeof(Header);
  }
  ++g_stats.allocs;
  ++g_stats.heap_fallbacks;
  g_exhausted = true;
  return std::malloc(n);
}

void Box2dArena::release(void* p) {
  if (!p) return;
  if (!owns(p)) {
    ++g_stats.frees;
    std::free(p);
    return;
  }
  uint32_t off = uint32_t(static_cast<unsigned char*>(p) - g_mem) - uint32_t(sizeof(Header));
  Header* h = hdr(off);
  FW_ASSERT(h->used == 1);  // a double free or a foreign pointer would be a Box2D or arena defect
  ++g_stats.frees;
  g_stats.live_bytes -= h->size;
  h->used = 0;
  // Merge with the following block when it is free.
  const uint32_t next = off + h->size;
  if (next < g_top && !hdr(next)->used) {
    unlinkFree(next);
    h->size += hdr(next)->size;
  }
  // Merge into the preceding block when it is free.
  if (h->prev_size) {
    const uint32_t prev = off - h->prev_size;
    if (!hdr(prev)->used) {
      unlinkFree(prev);
      hdr(prev)->size += h->size;
      off = prev;
      h = hdr(off);
    }
  }
  const uint32_t end = off + h->size;
  if (end >= g_top) {
    g_top = off;  // the top block returns to the untouched region
    g_last_size = h->prev_size;
  } else {
    hdr(end)->prev_size = h->size;
    linkFree(off);
  }
}

bool Box2dArena::exhausted() { return g_exhausted; }
void Box2dArena::clearExhausted() { g_exhausted = false; }
void Box2dArena::resetHighWater() { g_stats.high_water = g_top; }

ArenaStats Box2dArena::stats() {
  ArenaStats s = g_stats;
  s.limit = g_limit;
  s.capacity = g_limit + kArenaReserveBytes;
  return s;
}

bool Box2dArena::owns(const void* p) {
  const unsigned char* c = static_cast<const unsigned char*>(p);
  return c >= g_mem && c < g_mem + kCapacity;
}

}  // namespace rt::phys

// Box2D's allocation hooks, defined here so that the executable's definitions win over libbox2d.so's.
void* b2Alloc_Default(int32 size) { return rt::phys::Box2dArena::allocate(size > 0 ? size_t(size) : 0); }
void b2Free_Default(void* mem) { rt::phys::Box2dArena::release(mem); }
