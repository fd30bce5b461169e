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


const void* executableStart() { return &__executable_start; }
