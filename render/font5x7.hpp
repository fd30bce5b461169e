// A 5x7 bitmap font for the maintainer overlay: digits, upper-case letters (lower case maps to upper) and
// " .:-/%_?()". Row r of a glyph is one byte whose bits 4..0 are the columns from left to right.
#pragma once

#include <cstdint>

namespace render {

inline constexpr int kGlyphWidth = 5;
inline constexpr int kGlyphHeight = 7;

//! The glyph for `c`; '?' for a character the font does not have, all zero for a space.
const uint8_t* glyph(char c);

}  // namespace render
