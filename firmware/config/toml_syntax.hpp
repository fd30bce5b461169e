// A strict recogniser of TOML 1.0 syntax, run on a configuration file before toml++ parses it.
//
// Why it exists: toml++ 3.3.0 (Debian 12's libtomlplusplus-dev) guards its parser with internal assertions
// that some malformed files reach ("[" alone on a line, "[.pose]", "a=[}", a date-time cut after its "T" or
// after the space that stands for it): with asserts on the firmware aborts, with NDEBUG the same lines are
// compiler assumptions (undefined behaviour). Its Unicode whitespace tables also reach
// __builtin_unreachable() for many non-ASCII characters wherever it tests for whitespace (outside strings
// and comments, and after a multi-line string's line-ending backslash). So the firmware only hands toml++
// text that this recogniser accepts; what it accepts is a subset of TOML 1.0 on which toml++ has been
// fuzzed (tests/fuzz/fuzz_config.cpp). Semantics (duplicate keys, redefined tables, integer overflow) stay
// with toml++, which reports them as errors.
//
// The recogniser is our own code: no allocation, no exceptions, linear in the input, recursion bounded by
// kMaxTomlNesting. It is stricter than TOML 1.0 in these ways only:
//  - arrays and inline tables nest at most kMaxTomlNesting deep;
//  - a number or date-time is at most kMaxTomlTokenChars characters long;
//  - in a multi-line basic string, the first character after a line-ending backslash (and the whitespace
//    and newlines it swallows) must be ASCII.
#pragma once

#include <cstdint>
#include <string_view>

namespace fw::config {

inline constexpr uint32_t kMaxTomlNesting = 32;     //!< arrays / inline tables within one another
inline constexpr uint32_t kMaxTomlTokenChars = 64;  //!< characters of one number or date-time

//! Where and why the text is not TOML (line and column from 1; the column counts code points).
struct TomlSyntaxError {
  uint32_t line = 0;
  uint32_t col = 0;
  const char* what = "";  //!< a static string
};

//! True when `text` is TOML 1.0 syntax (the subset above); otherwise false with the first error in `err`.
bool checkTomlSyntax(std::string_view text, TomlSyntaxError& err);

}  // namespace fw::config
