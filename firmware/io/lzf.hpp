// LZF compression, the codec inside PCD's DATA binary_compressed: Debian's liblzf (liblzf-dev, the reference
// implementation that PCL embeds) behind this firmware's error values (lzf.cpp). The stream format:
//   ctrl < 32:   a literal run of ctrl + 1 bytes follows;
//   ctrl >= 32:  a back-reference: len = ctrl >> 5 (7 means "add the next byte"), then one more byte;
//                offset = ((ctrl & 31) << 8 | that byte) + 1 bytes back; copy len + 2 bytes (may overlap).
// The decoder checks every read and write against its bounds, so a malformed stream gives BadData or
// NoSpace, never an out-of-bounds access. Tested (tests/firmware/io/test_io.cpp, IoLzf*) by round trips,
// streams made by hand and by liblzf 3.6, malformed streams, and through PCD files; fuzzed (tests/fuzz,
// target lzf).
// liblzf's compressor keeps its 64 Ki-entry hash table on the stack (256 kB on a 64-bit machine): call it
// from a thread with an ordinary stack (the maintainer tools do), not a small real-time one.
#pragma once

#include <cstddef>
#include <cstdint>

#include "firmware/base/status.hpp"
#include "firmware/io/file_bytes.hpp"

namespace fw::io {

//! Output capacity that always suffices for lzfCompress of `size` input bytes (literal-only worst case
//! plus slack).
constexpr std::size_t lzfMaxCompressedSize(std::size_t size) { return size + size / 32 + 16; }

//! Compresses `in` into `out` (capacity `out_cap`) in liblzf's format. Returns the compressed size, or
//! NoSpace when `out_cap` is too small (never when out_cap >= lzfMaxCompressedSize(in_size)).
//! Empty input gives 0 bytes.
//! InvalidArg for an input over 4 GiB (liblzf counts in unsigned int).
Result<std::size_t> lzfCompress(const uint8_t* in, std::size_t in_size, uint8_t* out, std::size_t out_cap);

//! Decompresses the whole of `in` into `out` (capacity `out_cap`). Returns the decompressed size;
//! BadData for a truncated stream or a back-reference before the start of the output, NoSpace when the
//! output would exceed `out_cap`. `err` (may be null) gets the reason (liblzf does not say where).
Result<std::size_t> lzfDecompress(const uint8_t* in, std::size_t in_size, uint8_t* out, std::size_t out_cap,
                                  fw::ErrorText* err = nullptr);

}  // namespace fw::io
