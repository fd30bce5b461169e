// The small file helpers shared by the fw::io readers and writers.
//
// Errors are values here as everywhere in the firmware: every function returns fw::Status and, when it
// fails, fills a caller-provided fw::ErrorText with one line that names the file and, where it helps, the line
// or byte offset and what was expected, e.g. "bun0.pcd:11: DATA 'foo' is not ascii, binary or
// binary_compressed". No exceptions (the code builds with -fno-exceptions); a failed std::vector
// allocation aborts, which is acceptable for these host-tool readers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "firmware/base/error_text.hpp"
#include "firmware/base/status.hpp"

namespace fw::io {

//! Largest file the readers load into memory (4 GiB); larger files are refused with Unsupported.
inline constexpr uint64_t kMaxFileBytes = uint64_t{4} << 30;

//! Reads the whole file at `path` into `bytes`. IoError (with strerror) when it cannot be opened or
//! read, Unsupported when it exceeds kMaxFileBytes.
Status readFileBytes(const char* path, std::vector<uint8_t>* bytes, fw::ErrorText* err);

//! Finishes a writer: when `encoded` failed, prefixes its message in `err` with `path` and returns it;
//! otherwise writes `bytes` to `path`.
Status writeEncoded(const char* path, Status encoded, const std::vector<uint8_t>& bytes, fw::ErrorText* err);

//! Writes `size` bytes to `path` (created or truncated). IoError when opening, writing or closing
//! fails (a full disk shows up at fclose).
Status writeFileBytes(const char* path, const uint8_t* data, std::size_t size, fw::ErrorText* err);

}  // namespace fw::io
