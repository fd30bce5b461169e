// LZF over Debian's liblzf (liblzf-dev; the reference implementation PCL embeds): lzf_compress and
// lzf_decompress, with their errors mapped to fw::Status. liblzf's decoder checks every read and write
// against its bounds (CHECK_INPUT, the library's default) and reports a problem as 0 with errno set:
// E2BIG when the output would exceed its capacity, EINVAL for a malformed stream.
#include "firmware/io/lzf.hpp"

#include <cerrno>
#include <climits>

extern "C" {
#include <lzf.h>
}

namespace fw::io {

Result<std::size_t> lzfCompress(const uint8_t* in, std::size_t in_size, uint8_t* out, std::size_t out_cap) {
  if (in_size == 0) return std::size_t{0};
  if (in_size > UINT_MAX) return Status::InvalidArg;  // liblzf counts in unsigned int
  const unsigned cap = out_cap > UINT_MAX ? UINT_MAX : static_cast<unsigned>(out_cap);
  const unsigned n = lzf_compress(in, static_cast<unsigned>(in_size), out, cap);
  if (n == 0) return Status::NoSpace;  // the only failure lzf_compress has: the output did not fit
  return std::size_t{n};
}

Result<std::size_t> lzfDecompress(const uint8_t* in, std::size_t in_size, uint8_t* out, std::size_t out_cap,
                                  fw::ErrorText* err) {
  if (in_size == 0) return std::size_t{0};
  if (in_size > UINT_MAX)
    return fw::fail(err, Status::BadData, "LZF: a %zu-byte stream is past liblzf's limit", in_size);
  const unsigned cap = out_cap > UINT_MAX ? UINT_MAX : static_cast<unsigned>(out_cap);
  errno = 0;
  const unsigned n = lzf_decompress(in, static_cast<unsigned>(in_size), out, cap);
  if (n != 0) return std::size_t{n};
  if (errno == E2BIG) {
    return fw::fail(err, Status::NoSpace, "LZF: the %zu-byte stream decompresses to more than the expected %zu bytes",
                    in_size, out_cap);
  }
  return fw::fail(err, Status::BadData,
                  "LZF: malformed %zu-byte stream (a truncated literal run or back-reference, or a back-reference "
                  "before the start of the output)",
                  in_size);
}

}  // namespace fw::io
