// The counters of alloc_hooks.cpp: armed around the measured frames.
#pragma once

#include <atomic>
#include <cstdint>

extern std::atomic<bool> g_armed;
extern std::atomic<uint64_t> g_ours, g_all, g_all_bytes;
//! Return addresses of the first allocations counted as ours since g_ours was last zeroed (for the report).
inline constexpr uint32_t kCallerSlots = 8;
extern std::atomic<const void*> g_ours_callers[kCallerSlots];
//! Where this executable is loaded (offsets from it are what addr2line takes).
const void* executableStart();
