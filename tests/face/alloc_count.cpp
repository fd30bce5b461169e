// Heap allocation counting for the face tests (the pattern of tests/test_alloc.cpp), in its own
// translation unit so that the replaced operators are never inlined into the code they measure.
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>

#include "tests/face/alloc_count.hpp"

// Allocation counting (as tests/test_alloc.cpp): --wrap=malloc/calloc/realloc and operator new, armed
// only around the measured frames.
namespace {
std::atomic<bool> g_armed{false};
std::atomic<uint64_t> g_allocs{0};
}  // namespace

namespace facetest {
void armAllocCount(bool on) {
  if (on) g_allocs = 0;
  g_armed = on;
}
uint64_t allocCount() { return g_allocs.load(); }
}  // namespace facetest

namespace {
void countAlloc() {
  if (g_armed.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

extern "C" {
void* __real_malloc(size_t);
void* __real_calloc(size_t, size_t);
void* __real_realloc(void*, size_t);
void* __wrap_malloc(size_t n) {
  countAlloc();
  return __real_malloc(n);
}
void* __wrap_calloc(size_t a, size_t b) {
  countAlloc();
  return __real_calloc(a, b);
}
void* __wrap_realloc(void* p, size_t n) {
  countAlloc();
  return __real_realloc(p, n);
}
}

void* operator new(size_t n) {
  countAlloc();
  void* p = std::malloc(n ? n : 1);
  if (!p) std::abort();
  return p;
}
void* operator new[](size_t n) { return operator new(n); }
void* operator new(size_t n, std::align_val_t a) {
  countAlloc();
  void* p = std::aligned_alloc(static_cast<size_t>(a), (n + static_cast<size_t>(a) - 1) & ~(static_cast<size_t>(a) - 1));
  if (!p) std::abort();
  return p;
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { std::free(p); }

