// The counting allocation entry points behind tests/alloc_counter/alloc_counter.hpp: the --wrap allocators
// and the replaced operator new (test_alloc_counter), or, compiled with ALLOC_COUNTER_WHOLE_PROCESS, the
// replaced C allocators of the whole process (test_alloc_counter_process), and with ALLOC_COUNTER_OWN as
// well, the executable's own calls told apart (test_alloc_counter_own).
#include "tests/alloc_counter/alloc_counter.hpp"

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <new>

#include <malloc.h>

namespace {
std::atomic<bool> g_armed{false};
std::atomic<uint64_t> g_all{0};
std::atomic<uint64_t> g_marked{0};
thread_local bool t_marked = false;

std::atomic<int64_t> g_held{0};
std::atomic<int64_t> g_peak{0};
std::atomic<uint64_t> g_bytes{0};  // bytes asked for while armed

void count(size_t n) {
  if (!g_armed.load(std::memory_order_relaxed)) return;
  g_all.fetch_add(1, std::memory_order_relaxed);
  g_bytes.fetch_add(n, std::memory_order_relaxed);
  if (t_marked) g_marked.fetch_add(1, std::memory_order_relaxed);
}
// Bytes held (the blocks' usable sizes): + on allocation, - on free, while armed.
[[maybe_unused]] void held(void* p, bool alloc) {
  if (!p || !g_armed.load(std::memory_order_relaxed)) return;
  const int64_t n = static_cast<int64_t>(malloc_usable_size(p));
  if (!alloc) {
    g_held.fetch_sub(n, std::memory_order_relaxed);
    return;
  }
  const int64_t now = g_held.fetch_add(n, std::memory_order_relaxed) + n;
  int64_t peak = g_peak.load(std::memory_order_relaxed);
  while (now > peak && !g_peak.compare_exchange_weak(peak, now, std::memory_order_relaxed)) {
  }
}
}  // namespace

#if defined(ALLOC_COUNTER_OWN)
namespace {
std::atomic<uint64_t> g_own{0};
std::atomic<const void*> g_own_callers[alloc_counter::kOwnCallerSlots];
void noteOwn(const void* caller) {
  const uint64_t n = g_own.fetch_add(1, std::memory_order_relaxed);
  if (n < alloc_counter::kOwnCallerSlots) g_own_callers[n].store(caller, std::memory_order_relaxed);
}
void resetOwn() {
  g_own = 0;
  for (auto& c : g_own_callers) c.store(nullptr, std::memory_order_relaxed);
}
}  // namespace
extern "C" {
extern char __executable_start;
extern char etext;
}
namespace alloc_counter {
uint64_t ownCount() { return g_own.load(); }
const void* ownCaller(uint32_t i) { return i < kOwnCallerSlots ? g_own_callers[i].load() : nullptr; }
const void* executableStart() { return &__executable_start; }
}  // namespace alloc_counter
#else
namespace {
void resetOwn() {}
}  // namespace
#endif

namespace alloc_counter {
void arm() {
  reset();
  g_armed = true;
}
void disarm() { g_armed = false; }
bool armed() { return g_armed.load(); }
void reset() {
  resetOwn();
  g_bytes = 0;
  g_all = 0;
  g_marked = 0;
  g_held = 0;
  g_peak = 0;
}
int64_t bytesHeld() { return g_held.load(); }
int64_t peakBytesHeld() { return g_peak.load(); }
uint64_t count() { return g_all.load(); }
uint64_t bytesAllocated() { return g_bytes.load(); }
uint64_t markedCount() { return g_marked.load(); }
void markThisThread(bool on) { t_marked = on; }
bool thisThreadMarked() { return t_marked; }
}  // namespace alloc_counter

#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define ALLOC_COUNTER_SANITIZER 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define ALLOC_COUNTER_SANITIZER 1
#endif

#if defined(ALLOC_COUNTER_WHOLE_PROCESS) && defined(ALLOC_COUNTER_SANITIZER)
// ---- test_alloc_counter_process in a sanitizer build ------------------------------------------------------
// AddressSanitizer and ThreadSanitizer bring their own allocator: replacing malloc with glibc's __libc_*
// would hand the sanitizer blocks it never made (ASan aborts in munmap_chunk). Instead the counter rides on
// the sanitizer's allocation hooks (sanitizer/allocator_interface.h), which see every malloc, calloc,
// realloc, aligned allocation and operator new of the process, shared libraries included: the same counts
// as the replaced allocators below (a realloc is one allocation and one free).
#include <sanitizer/allocator_interface.h>

namespace {
void onAlloc(const volatile void* p, size_t n) {
  if (!g_armed.load(std::memory_order_relaxed)) return;
  count(n);
  if (!p) return;
  const int64_t now = g_held.fetch_add(static_cast<int64_t>(n), std::memory_order_relaxed) + static_cast<int64_t>(n);
  int64_t peak = g_peak.load(std::memory_order_relaxed);
  while (now > peak && !g_peak.compare_exchange_weak(peak, now, std::memory_order_relaxed)) {
  }
}
void onFree(const volatile void* p) {
  if (!p || !g_armed.load(std::memory_order_relaxed)) return;
  g_held.fetch_sub(static_cast<int64_t>(__sanitizer_get_allocated_size(p)), std::memory_order_relaxed);
}
// Installed before main (and before any test starts a thread), as the hooks' contract asks.
__attribute__((constructor)) void installHooks() { __sanitizer_install_malloc_and_free_hooks(onAlloc, onFree); }
}  // namespace
#elif defined(ALLOC_COUNTER_WHOLE_PROCESS)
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
  count(n);
  void* p = __libc_malloc(n);
  held(p, true);
  return p;
}
void* calloc(size_t a, size_t b) noexcept {
  count(a * b);
  void* p = __libc_calloc(a, b);
  held(p, true);
  return p;
}
void* realloc(void* p, size_t n) noexcept {
  count(n);
  held(p, false);
  void* q = __libc_realloc(p, n);
  held(q ? q : (n ? p : nullptr), true);  // a failed realloc keeps the old block
  return q;
}
void free(void* p) noexcept {
  held(p, false);
  __libc_free(p);
}
void* memalign(size_t align, size_t n) noexcept {
  count(n);
  void* p = __libc_memalign(align, n);
  held(p, true);
  return p;
}
void* aligned_alloc(size_t align, size_t n) noexcept {
  count(n);
  void* p = __libc_memalign(align, n);
  held(p, true);
  return p;
}
int posix_memalign(void** out, size_t align, size_t n) noexcept {
  count(n);
  void* p = __libc_memalign(align, n);
  if (p == nullptr) return 12;  // ENOMEM
  held(p, true);
  *out = p;
  return 0;
}
}
#else
// ---- The wrapped C allocators (the link options come with the library: -Wl,--wrap=malloc,calloc,realloc,free)
extern "C" {
void* __real_malloc(size_t);
void* __real_calloc(size_t, size_t);
void* __real_realloc(void*, size_t);
void __real_free(void*);
void* __wrap_malloc(size_t n) {
  count(n);
  void* p = __real_malloc(n);
  held(p, true);
  return p;
}
void* __wrap_calloc(size_t a, size_t b) {
  count(a * b);
  void* p = __real_calloc(a, b);
  held(p, true);
  return p;
}
void* __wrap_realloc(void* p, size_t n) {
  count(n);
  held(p, false);
  void* q = __real_realloc(p, n);
  held(q ? q : (n ? p : nullptr), true);  // a failed realloc keeps the old block
  return q;
}
void __wrap_free(void* p) {
  held(p, false);
  __real_free(p);
}
}

// ---- The replaced global operator new / delete ------------------------------------------------------------
// operator new counts itself and takes its memory from the real malloc, so that one new is one allocation.
void* operator new(size_t n) {
  count(n);
  void* p = __real_malloc(n ? n : 1);
  if (!p) std::abort();
  held(p, true);
  return p;
}
void* operator new[](size_t n) { return operator new(n); }
void* operator new(size_t n, std::align_val_t a) {
  count(n);
  const size_t al = static_cast<size_t>(a);
  void* p = std::aligned_alloc(al, (n + al - 1) & ~(al - 1));  // not wrapped: counted once, here
  if (!p) std::abort();
  held(p, true);
  return p;
}
void* operator new[](size_t n, std::align_val_t a) { return operator new(n, a); }
// The nothrow forms too (fw::ReservedArray reserves with them): one new, one count, and every delete below
// matches every new here (a sanitizer's own nothrow new would not match this file's delete).
void* operator new(size_t n, const std::nothrow_t&) noexcept {
  count(n);
  void* p = __real_malloc(n ? n : 1);
  if (p) held(p, true);
  return p;
}
void* operator new[](size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void* operator new(size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  count(n);
  const size_t al = static_cast<size_t>(a);
  void* p = std::aligned_alloc(al, (n + al - 1) & ~(al - 1));
  if (p) held(p, true);
  return p;
}
void* operator new[](size_t n, std::align_val_t a, const std::nothrow_t& t) noexcept { return operator new(n, a, t); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { std::free(p); }
#endif  // ALLOC_COUNTER_WHOLE_PROCESS

#if defined(ALLOC_COUNTER_OWN)
// ---- test_alloc_counter_own: the whole process (above), and the executable's own calls apart ---------------
// Every object of the executable is linked with --wrap=malloc/calloc/realloc (the library's link options), so
// its own calls reach __wrap_* ("own", with the caller's address), which forward to __real_* (the counting
// malloc above, or the sanitizer's, whose hook counts: every allocation also counts once in count()). Calls
// made inside shared libraries (libc's strdup, Mesa) reach malloc directly: count() only. operator new counts
// as own when its caller lies in this executable's text; that errs towards counting too much, never too
// little (library templates instantiated in this executable are exported and may then serve a shared
// library too).
extern "C" {
void* __real_malloc(size_t);
void* __real_calloc(size_t, size_t);
void* __real_realloc(void*, size_t);
void* __wrap_malloc(size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) noteOwn(__builtin_return_address(0));
  return __real_malloc(n);
}
void* __wrap_calloc(size_t a, size_t b) {
  if (g_armed.load(std::memory_order_relaxed)) noteOwn(__builtin_return_address(0));
  return __real_calloc(a, b);
}
void* __wrap_realloc(void* p, size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) noteOwn(__builtin_return_address(0));
  return __real_realloc(p, n);
}
}
__attribute__((noinline)) void* operator new(size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) {
    const char* caller = static_cast<const char*>(__builtin_return_address(0));
    if (caller >= &__executable_start && caller < &etext) noteOwn(caller);
  }
  void* p = __real_malloc(n ? n : 1);  // counted in count() there
  if (!p) std::abort();
  return p;
}
void* operator new[](size_t n) { return operator new(n); }
// The nothrow forms and every plain delete too: they must match (a sanitizer's own nothrow new or delete
// would not match this file's new).
void* operator new(size_t n, const std::nothrow_t&) noexcept { return __real_malloc(n ? n : 1); }
void* operator new[](size_t n, const std::nothrow_t&) noexcept { return __real_malloc(n ? n : 1); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
#endif  // ALLOC_COUNTER_OWN
