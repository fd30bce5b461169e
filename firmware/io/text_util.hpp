// Small text helpers shared by the fw::io parsers (internal; not part of the public API).
#pragma once

#include <charconv>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string_view>
#include <vector>

namespace fw::io::detail {

//! A token copied for an error message: at most 40 characters, non-printable bytes shown as '?'.
struct Quoted {
  char s[48];
};
inline Quoted quote(std::string_view t) {
  Quoted q{};
  std::size_t n = 0;
  for (; n < t.size() && n < 40; ++n) {
    const unsigned char c = static_cast<unsigned char>(t[n]);
    q.s[n] = (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (t.size() > 40) {
    q.s[n++] = '.';
    q.s[n++] = '.';
    q.s[n++] = '.';
  }
  q.s[n] = 0;
  return q;
}

inline bool isSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

//! The line starting at `*pos` (without its '\n'); advances `*pos` past it. Call only while *pos < size.
inline std::string_view nextLine(const uint8_t* data, std::size_t size, std::size_t* pos) {
  const std::size_t start = *pos;
  const void* nl = std::memchr(data + start, '\n', size - start);
  const std::size_t eol = nl != nullptr ? static_cast<std::size_t>(static_cast<const uint8_t*>(nl) - data) : size;
  *pos = nl != nullptr ? eol + 1 : size;
  return {reinterpret_cast<const char*>(data + start), eol - start};
}

//! Splits `line` at runs of blanks (space, tab, CR, VT, FF) into `tokens` (cleared first).
inline void tokenize(std::string_view line, std::vector<std::string_view>* tokens) {
  tokens->clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && isSpace(line[i])) ++i;
    const std::size_t start = i;
    while (i < line.size() && !isSpace(line[i])) ++i;
    if (i > start) tokens->push_back(line.substr(start, i - start));
  }
}

//! Whole decimal number (digits only) <= `max`.
inline bool parseUint(std::string_view t, uint64_t max, uint64_t* v) {
  if (t.empty() || t[0] < '0' || t[0] > '9') return false;
  uint64_t x = 0;
  const auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), x);
  if (ec != std::errc() || p != t.data() + t.size() || x > max) return false;
  *v = x;
  return true;
}

// For a number from_chars found out of range: true when it is too small (underflow), not too large.
inline bool isUnderflow(std::string_view t) {
  const std::size_t e = t.find_first_of("eE");
  if (e != std::string_view::npos) return e + 1 < t.size() && t[e + 1] == '-';
  for (const char c : t.substr(0, t.find('.'))) {
    if (c >= '1' && c <= '9') return false;
  }
  return true;
}

//! A floating-point or integer number, as strtod would read it (also "nan", "inf"), with an optional
//! leading '+'; locale-independent. Values too small for F underflow to a signed zero (as strtod does);
//! values too large for F are refused.
template <typename F>
inline bool parseReal(std::string_view t, F* v) {
  const char* b = t.data();
  const char* e = b + t.size();
  if (b != e && *b == '+') {
    ++b;
    if (b != e && *b == '-') return false;
  }
  if (b == e) return false;
  F x{};
  const auto [p, ec] = std::from_chars(b, e, x);
  if (p != e) return false;
  if (ec == std::errc::result_out_of_range) {
    if (!isUnderflow(std::string_view(b, static_cast<std::size_t>(e - b)))) return false;
    *v = *b == '-' ? -F{0} : F{0};
    return true;
  }
  if (ec != std::errc()) return false;
  *v = x;
  return true;
}

}  // namespace fw::io::detail
