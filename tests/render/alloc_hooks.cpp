// Allocation counters for test_render_alloc, in their own object file so that the test's own malloc calls
// are undefined references there and go through --wrap like the firmware's.
//
// Two counters: this executable defines malloc/calloc/realloc/free (forwarding to glibc's __libc_*), which
// interposes them for every library in the process, Mesa included ("all"); and every object linked into the
// executable is built with --wrap=malloc/calloc/realloc, which routes only their calls through __wrap_*
// ("ours"). operator new counts as ours when its caller lies in this executable's text. That errs towards
// counting too much, never too little: library templates instantiated in this executable (std::string's
// members, say) are exported and then also serve libLLVM, so a shader compiled by llvmpipe inside the
// measured frames shows up as ours; the test warms every state combination up first.
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>

#include "tests/render/alloc_hooks.hpp"

std::atomic<bool> g_armed{false};
std::atomic<uint64_t> g_ours{0}, g_all{0}, g_all_bytes{0};
std::atomic<const void*> g_ours_callers[kCallerSlots];

namespace {
void noteOurs(const void* caller) {
  const uint64_t n = g_ours.fetch_add(1, std::memory_order_relaxed);
  if (n < kCallerSlots) g_ours_callers[n].store(caller, std::memory_order_relaxed);
}
}  // namespace

#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define ALLOC_HOOKS_SANITIZER 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define ALLOC_HOOKS_SANITIZER 1
#endif

#if defined(ALLOC_HOOKS_SANITIZER)
// A sanitizer build: the sanitizer's allocator must own every block, so malloc is not replaced; "all" counts
// through the sanitizer's allocation hooks (every allocation of the process, Mesa's included), "ours" through
// --wrap as below, and operator new takes its memory from the sanitizer's malloc (__real_malloc).
#include <sanitizer/allocator_interface.h>

extern "C" {
void* __real_malloc(size_t);
void* __real_calloc(size_t, size_t);
void* __real_realloc(void*, size_t);
extern char __executable_start;
extern char etext;
}
namespace {
void onAlloc(const volatile void*, size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) {
    g_all.fetch_add(1, std::memory_order_relaxed);
    g_all_bytes.fetch_add(n, std::memory_order_relaxed);
  }
}
void onFree(const volatile void*) {}
__attribute__((constructor)) void installHooks() { __sanitizer_install_malloc_and_free_hooks(onAlloc, onFree); }
}  // namespace
extern "C" {
void* __wrap_malloc(size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) noteOurs(__builtin_return_address(0));
  return __real_malloc(n);
}
void* __wrap_calloc(size_t a, size_t b) {
  if (g_armed.load(std::memory_order_relaxed)) noteOurs(__builtin_return_address(0));
  return __real_calloc(a, b);
}
void* __wrap_realloc(void* p, size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) noteOurs(__builtin_return_address(0));
  return __real_realloc(p, n);
}
}
__attribute__((noinline)) void* operator new(size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) {
    const char* caller = static_cast<const char*>(__builtin_return_address(0));
    if (caller >= &__executable_start && caller < &etext) noteOurs(caller);
  }
  void* p = __real_malloc(n ? n : 1);  // counted in "all" by the hook
  if (!p) std::abort();
  return p;
}
void* operator new[](size_t n) { return operator new(n); }
// The nothrow forms too: a sanitizer's own nothrow new would not match the delete below.
void* operator new(size_t n, const std::nothrow_t&) noexcept { return __real_malloc(n ? n : 1); }
void* operator new[](size_t n, const std::nothrow_t&) noexcept { return __real_malloc(n ? n : 1); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
#else
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void __libc_free(void*);
extern char __executable_start;
extern char etext;

void* malloc(size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) {
    g_all.fetch_add(1, std::memory_order_relaxed);
    g_all_bytes.fetch_add(n, std::memory_order_relaxed);
  }
  return __libc_malloc(n);
}
void* calloc(size_t a, size_t b) {
  if (g_armed.load(std::memory_order_relaxed)) {
    g_all.fetch_add(1, std::memory_order_relaxed);
    g_all_bytes.fetch_add(a * b, std::memory_order_relaxed);
  }
  return __libc_calloc(a, b);
}
void* realloc(void* p, size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) {
    g_all.fetch_add(1, std::memory_order_relaxed);
    g_all_bytes.fetch_add(n, std::memory_order_relaxed);
  }
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }

void* __real_malloc(size_t);
void* __real_calloc(size_t, size_t);
void* __real_realloc(void*, size_t);
void* __wrap_malloc(size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) noteOurs(__builtin_return_address(0));
  return __real_malloc(n);
}
void* __wrap_calloc(size_t a, size_t b) {
  if (g_armed.load(std::memory_order_relaxed)) noteOurs(__builtin_return_address(0));
  return __real_calloc(a, b);
}
void* __wrap_realloc(void* p, size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) noteOurs(__builtin_return_address(0));
  return __real_realloc(p, n);
}
}

__attribute__((noinline)) void* operator new(size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) {
    const char* caller = static_cast<const char*>(__builtin_return_address(0));
    if (caller >= &__executable_start && caller < &etext) noteOurs(caller);
    g_all.fetch_add(1, std::memory_order_relaxed);
    g_all_bytes.fetch_add(n, std::memory_order_relaxed);
  }
  void* p = __libc_malloc(n ? n : 1);
  if (!p) std::abort();
  return p;
}
void* operator new[](size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { __libc_free(p); }
void operator delete[](void* p) noexcept { __libc_free(p); }
void operator delete(void* p, size_t) noexcept { __libc_free(p); }
void operator delete[](void* p, size_t) noexcept { __libc_free(p); }
#endif  // ALLOC_HOOKS_SANITIZER


const void* executableStart() { return &__executable_start; }
