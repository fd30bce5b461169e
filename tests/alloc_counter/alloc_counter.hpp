// Heap allocation counting for the zero-allocation tests. Linking test_alloc_counter (tests/alloc_counter)
// wraps malloc / calloc / realloc at link time (-Wl,--wrap, which catches every call from the statically
// linked firmware libraries and the test's own code; not calls made inside shared libraries) and replaces
// the global operator new (plain, array and aligned; the nothrow forms reach these through libstdc++).
// Each allocation counts once, and only while the counter is armed.
//
// Two counts: every thread of the process (count()), and only the threads marked with markThisThread()
// (markedCount(): an RT thread, a feeding thread). Marking is per thread and lasts until unmarked.
//
// The whole-process form, test_alloc_counter_process: the same counts, but the executable replaces malloc,
// calloc, realloc, free, memalign, aligned_alloc and posix_memalign themselves (forwarding to glibc's
// __libc_* entry points), which interposes them for every shared library in the process too (libc's own
// strdup, libstdc++'s operator new, which is not replaced in this form, libsystemd, libbox2d). No --wrap.
//
// In a sanitizer build (AddressSanitizer, ThreadSanitizer) the whole-process form counts through the
// sanitizer's allocation hooks instead of replacing malloc (the sanitizer's allocator must own every block):
// the same counts, every allocation of the process. The --wrap form is unchanged there (its wrappers and
// operator new call the sanitizer's malloc).
//
// The split form, test_alloc_counter_own: the whole-process counts, and the executable's own allocations
// apart (ownCount(): calls from this executable's objects, which it links with --wrap=malloc/calloc/realloc,
// and operator new called from its text), with the first callers' addresses for the report. For a test whose
// code under test calls into a library that allocates on its own (Mesa): "our code allocates nothing" is
// ownCount() == 0, while count() says what the process did in total.
//
// The replacement operators live in alloc_counter.cpp, their own translation unit (never inlined into the
// code they measure), and the library is an OBJECT library so that they are always linked in: one of the two
// per test executable, which must not replace operator new or malloc, or wrap malloc, itself.
#pragma once

#include <cstdint>

namespace alloc_counter {

//! Resets every count to zero and starts counting.
void arm();
//! Stops counting; the counts keep their values until the next arm() or reset().
void disarm();
bool armed();
//! Sets every count to zero (armed or not).
void reset();

//! Allocations on every thread while armed.
uint64_t count();
//! Allocations on the marked threads only while armed.
uint64_t markedCount();
//! Bytes asked for by the allocations counted in count() (a realloc counts its new size).
uint64_t bytesAllocated();

//! test_alloc_counter_own only: allocations made by this executable's own code while armed, the return
//! addresses of the first kOwnCallerSlots of them, and where the executable is loaded (an address less this
//! is what addr2line -e <test> takes).
inline constexpr uint32_t kOwnCallerSlots = 8;
uint64_t ownCount();
const void* ownCaller(uint32_t i);
const void* executableStart();

//! Bytes held: the usable size of every block allocated while armed, less that of every block freed while
//! armed (malloc_usable_size), on every thread. A block allocated before arm() and freed after it counts
//! negative, so this is the change in memory held since arm(). peakBytesHeld(): its highest value since
//! arm() (or reset()). Memory bounds are tested with it (bytes, not time).
int64_t bytesHeld();
int64_t peakBytesHeld();

//! Marks (or unmarks) the calling thread: its allocations count in markedCount() as well.
void markThisThread(bool on = true);
bool thisThreadMarked();

//! The allocations the calling thread makes in `f()`: the thread is marked and the counter armed for the
//! call only (every count is reset first, as arm() does).
template <typename F>
uint64_t ofThisThread(F&& f) {
  const bool was = thisThreadMarked();
  markThisThread(true);
  arm();
  f();
  disarm();
  markThisThread(was);
  return markedCount();
}

//! Counts what happens in its lifetime: arms on construction, disarms on destruction (or stop()).
class Scope {
 public:
  Scope() { arm(); }
  ~Scope() { disarm(); }
  Scope(const Scope&) = delete;
  Scope& operator=(const Scope&) = delete;
  //! Disarms early (the counts stay readable).
  void stop() { disarm(); }
  uint64_t count() const { return alloc_counter::count(); }
  uint64_t markedCount() const { return alloc_counter::markedCount(); }
  int64_t peakBytesHeld() const { return alloc_counter::peakBytesHeld(); }
};

}  // namespace alloc_counter
