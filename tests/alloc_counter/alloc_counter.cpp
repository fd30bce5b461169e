// The counting allocation entry points behind tests/alloc_counter/alloc_counter.hpp.
#include "tests/alloc_counter/alloc_counter.hpp"

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <new>

namespace {
std::atomic<bool> g_armed{false};
std::atomic<uint64_t> g_all{0};
std::atomic<uint64_t> g_marked{0};
thread_local bool t_marked = false;

void count() {
  if (!g_armed.load(std::memory_order_relaxed)) return;
  g_all.fetch_add(1, std::memory_order_relaxed);
  if (t_marked) g_marked.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

namespace alloc_counter {
void arm() {
  reset();
  g_armed = true;
}
void disarm() { g_armed = false; }
bool armed() { return g_armed.load(); }
void reset() {
  g_all = 0;
  g_marked = 0;
}
uint64_t count() { return g_all.load(); }
uint64_t markedCount() { return g_marked.load(); }
void markThisThread(bool on) { t_marked = on; }
bool thisThreadMarked() { return t_marked; }
}  // namespace alloc_counter

// ---- The wrapped C allocators (the link options come with the library: -Wl,--wrap=malloc,calloc,realloc)
extern "C" {
void* __real_malloc(size_t);
void* __real_calloc(size_t, size_t);
void* __real_realloc(void*, size_t);
void* __wrap_malloc(size_t n) {
  count();
  return __real_malloc(n);
}
void* __wrap_calloc(size_t a, size_t b) {
  count();
  return __real_calloc(a, b);
}
void* __wrap_realloc(void* p, size_t n) {
  count();
  return __real_realloc(p, n);
}
}

// ---- The replaced global operator new / delete ------------------------------------------------------------
// operator new counts itself and takes its memory from the real malloc, so that one new is one allocation.
void* operator new(size_t n) {
  count();
  void* p = __real_malloc(n ? n : 1);
  if (!p) std::abort();
  return p;
}
void* operator new[](size_t n) { return operator new(n); }
void* operator new(size_t n, std::align_val_t a) {
  count();
  const size_t al = static_cast<size_t>(a);
  void* p = std::aligned_alloc(al, (n + al - 1) & ~(al - 1));  // not wrapped: counted once, here
  if (!p) std::abort();
  return p;
}
void* operator new[](size_t n, std::align_val_t a) { return operator new(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { std::free(p); }
