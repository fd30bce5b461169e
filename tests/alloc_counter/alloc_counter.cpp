// The counting allocation entry points behind tests/alloc_counter/alloc_counter.hpp: the --wrap allocators
// and the replaced operator new (test_alloc_counter), or, compiled with ALLOC_COUNTER_WHOLE_PROCESS, the
// replaced C allocators of the whole process (test_alloc_counter_process).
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

#if defined(ALLOC_COUNTER_WHOLE_PROCESS)
// ---- test_alloc_counter_process: the C allocators of the whole process ------------------------------------
// This executable defines malloc and friends itself (glibc supports replacing them; they forward to its
// __libc_* entry points). A definition in the executable takes precedence for every shared library too, so
// allocations inside libc (strdup, printf) and inside other shared libraries (libstdc++'s operator new,
// which is not replaced here and goes through malloc) are counted, not only those of the statically linked
// code. No --wrap: one allocation counts once.
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void __libc_free(void*);
void* malloc(size_t n) noexcept {
  count();
  return __libc_malloc(n);
}
void* calloc(size_t a, size_t b) noexcept {
  count();
  return __libc_calloc(a, b);
}
void* realloc(void* p, size_t n) noexcept {
  count();
  return __libc_realloc(p, n);
}
void free(void* p) noexcept { __libc_free(p); }
void* memalign(size_t align, size_t n) noexcept {
  count();
  return __libc_memalign(align, n);
}
void* aligned_alloc(size_t align, size_t n) noexcept {
  count();
  return __libc_memalign(align, n);
}
int posix_memalign(void** out, size_t align, size_t n) noexcept {
  count();
  void* p = __libc_memalign(align, n);
  if (p == nullptr) return 12;  // ENOMEM
  *out = p;
  return 0;
}
}
#else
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
#endif  // ALLOC_COUNTER_WHOLE_PROCESS
