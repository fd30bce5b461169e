#include "firmware/io/lzf.hpp"

#include <cstring>
#include <vector>

namespace fw::io {
namespace {

constexpr std::size_t kMaxLiteral = 32;         // ctrl 0..31 => 1..32 literal bytes
constexpr std::size_t kMaxOffset = 1u << 13;    // 13-bit offset field, stored minus one
constexpr std::size_t kMaxMatch = 255 + 7 + 2;  // len 7 + extra byte 255, plus the implicit 2
constexpr unsigned kHashLog = 14;

inline uint32_t hash3(const uint8_t* p) {
  const uint32_t v = (uint32_t{p[0]} << 16) | (uint32_t{p[1]} << 8) | p[2];
  return (v * 2654435761u) >> (32 - kHashLog);
}

}  // namespace

Result<std::size_t> lzfCompress(const uint8_t* in, std::size_t in_size, uint8_t* out, std::size_t out_cap) {
  if (in_size == 0) return std::size_t{0};
  // Positions + 1 (0 = empty slot) of the last occurrence of each 3-byte hash.
  std::vector<std::size_t> table(std::size_t{1} << kHashLog, 0);
  std::size_t op = 0;
  std::size_t lit_start = 0;  // first input byte of the pending literal run
  std::size_t ip = 0;

  auto flushLiterals = [&](std::size_t end) -> bool {
    while (lit_start < end) {
      const std::size_t n = end - lit_start < kMaxLiteral ? end - lit_start : kMaxLiteral;
      if (out_cap - op < n + 1) return false;
      out[op++] = static_cast<uint8_t>(n - 1);
      std::memcpy(out + op, in + lit_start, n);
      op += n;
      lit_start += n;
    }
    return true;
  };

  while (ip + 2 < in_size) {
    const uint32_t h = hash3(in + ip);
    const std::size_t cand = table[h];
    table[h] = ip + 1;
    if (cand != 0) {
      const std::size_t ref = cand - 1;
      const std::size_t dist = ip - ref;  // >= 1
      if (dist <= kMaxOffset && in[ref] == in[ip] && in[ref + 1] == in[ip + 1] && in[ref + 2] == in[ip + 2]) {
        std::size_t len = 3;
        const std::size_t max_len = in_size - ip < kMaxMatch ? in_size - ip : kMaxMatch;
        while (len < max_len && in[ref + len] == in[ip + len]) ++len;
        if (!flushLiterals(ip)) return Status::NoSpace;
        const std::size_t code_len = len - 2;
        const std::size_t off = dist - 1;
        const std::size_t need = code_len < 7 ? 2 : 3;
        if (out_cap - op < need) return Status::NoSpace;
        if (code_len < 7) {
          out[op++] = static_cast<uint8_t>((code_len << 5) | (off >> 8));
        } else {
          out[op++] = static_cast<uint8_t>((7u << 5) | (off >> 8));
          out[op++] = static_cast<uint8_t>(code_len - 7);
        }
        out[op++] = static_cast<uint8_t>(off & 0xff);
        // Index the positions inside the match so later data can refer into it.
        const std::size_t end = ip + len;
        for (++ip; ip < end && ip + 2 < in_size; ++ip) table[hash3(in + ip)] = ip + 1;
        ip = end;
        lit_start = ip;
        continue;
      }
    }
    ++ip;
  }
  if (!flushLiterals(in_size)) return Status::NoSpace;
  return op;
}

Result<std::size_t> lzfDecompress(const uint8_t* in, std::size_t in_size, uint8_t* out, std::size_t out_cap,
                                  IoError* err) {
  std::size_t ip = 0;
  std::size_t op = 0;
  while (ip < in_size) {
    const std::size_t ctrl_at = ip;
    const unsigned ctrl = in[ip++];
    if (ctrl < 32) {
      const std::size_t n = ctrl + 1u;
      if (in_size - ip < n) {
        return ioFail(err, Status::BadData, "LZF offset %zu: literal run of %zu bytes, only %zu left", ctrl_at, n,
                      in_size - ip);
      }
      if (out_cap - op < n) {
        return ioFail(err, Status::NoSpace, "LZF offset %zu: output exceeds the expected %zu bytes", ctrl_at,
                      out_cap);
      }
      std::memcpy(out + op, in + ip, n);
      ip += n;
      op += n;
      continue;
    }
    std::size_t len = ctrl >> 5;
    if (len == 7) {
      if (ip >= in_size) return ioFail(err, Status::BadData, "LZF offset %zu: truncated back-reference", ctrl_at);
      len += in[ip++];
    }
    if (ip >= in_size) return ioFail(err, Status::BadData, "LZF offset %zu: truncated back-reference", ctrl_at);
    const std::size_t dist = ((std::size_t{ctrl & 31u} << 8) | in[ip++]) + 1;
    len += 2;
    if (dist > op) {
      return ioFail(err, Status::BadData, "LZF offset %zu: back-reference %zu bytes back, only %zu written",
                    ctrl_at, dist, op);
    }
    if (out_cap - op < len) {
      return ioFail(err, Status::NoSpace, "LZF offset %zu: output exceeds the expected %zu bytes", ctrl_at,
                    out_cap);
    }
    const std::size_t ref = op - dist;
    for (std::size_t i = 0; i < len; ++i) out[op + i] = out[ref + i];  // byte-wise: the copy may overlap
    op += len;
  }
  return op;
}

}  // namespace fw::io
