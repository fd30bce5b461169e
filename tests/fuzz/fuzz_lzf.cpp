// LZF (firmware/io/lzf, PCD's binary_compressed): decompression of any input stays inside its output
// buffer and either fails or gives bytes that compress and decompress back to themselves; any input
// compresses within lzfMaxCompressedSize and decompresses back to itself.
#include <cstring>
#include <vector>

#include "firmware/io/lzf.hpp"
#include "tests/fuzz/fuzz_target.hpp"

FUZZ_ENTRY(fuzzLzf) {
  if (size > (1u << 16)) return 0;
  constexpr size_t kOut = 1u << 17;
  // Allocated once (zeroing 400 kB per input would be most of the time).
  static std::vector<uint8_t> out(kOut), again(kOut), packed(fw::io::lzfMaxCompressedSize(kOut));
  const auto d = fw::io::lzfDecompress(data, size, out.data(), out.size());
  if (d.ok()) {
    FUZZ_CHECK(d.value() <= out.size());
    const auto c = fw::io::lzfCompress(out.data(), d.value(), packed.data(), packed.size());
    FUZZ_CHECK(c.ok());
    const auto d2 = fw::io::lzfDecompress(packed.data(), c.value(), again.data(), again.size());
    FUZZ_CHECK(d2.ok() && d2.value() == d.value());
    FUZZ_CHECK(std::memcmp(again.data(), out.data(), d.value()) == 0);
  }
  const auto c = fw::io::lzfCompress(data, size, packed.data(), packed.size());
  FUZZ_CHECK(c.ok() && c.value() <= fw::io::lzfMaxCompressedSize(size));
  const auto d3 = fw::io::lzfDecompress(packed.data(), c.value(), again.data(), again.size());
  FUZZ_CHECK(d3.ok() && d3.value() == size);
  FUZZ_CHECK(size == 0 || std::memcmp(again.data(), data, size) == 0);
  return 0;
}
