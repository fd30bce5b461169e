// The shared part of the fuzz targets (tests/fuzz/fuzz_*.cpp). Each target is one entry point over one
// parser that checks properties of what the parser returns, not only that it returns:
//  - built with clang and -fsanitize=fuzzer,address,undefined (BACKREACH_FUZZ=ON, toolchains/fuzz.sh) the
//    entry point is libFuzzer's LLVMFuzzerTestOneInput, and a broken property aborts (a libFuzzer crash);
//  - in the normal build (gcc, host and arm64) the same file is compiled with BACKREACH_FUZZ_REPLAY and the
//    entry point gets its own name, which test_fuzz_corpus (replay_corpus.cpp) calls on every file of the
//    target's checked-in corpus, with a broken property a GoogleTest failure.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#ifdef BACKREACH_FUZZ_REPLAY
#define FUZZ_ENTRY(name) int name(const uint8_t* data, size_t size)
//! Defined by the replay test: records a GoogleTest failure.
void fuzzPropertyFailed(const char* file, int line, const char* what);
#else
#define FUZZ_ENTRY(name) extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
inline void fuzzPropertyFailed(const char* file, int line, const char* what) {
  std::fprintf(stderr, "%s:%d: property broken: %s\n", file, line, what);
  std::abort();
}
#endif

#define FUZZ_CHECK(cond)                                        \
  do {                                                          \
    if (!(cond)) fuzzPropertyFailed(__FILE__, __LINE__, #cond); \
  } while (0)
