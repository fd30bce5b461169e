// The TOML 1.0 syntax recogniser (toml_syntax.hpp says why it runs before toml++).
//
// It follows the ABNF of the TOML 1.0.0 specification: expressions one a line (key/value pair, [table],
// [[array of tables]], comment), keys bare or quoted and dotted, and every value form (four string kinds,
// integers in four bases, floats, booleans, the four date-time kinds, arrays, inline tables). Invalid UTF-8
// (overlong forms, surrogates, code points past U+10FFFF) is refused anywhere. A first failure stops it:
// toml++ too reports only its first syntax error.
#include "firmware/config/toml_syntax.hpp"

namespace fw::config {
namespace {

class Recogniser {
 public:
  explicit Recogniser(std::string_view t) : p_(reinterpret_cast<const unsigned char*>(t.data())), end_(p_ + t.size()) {}

  bool run(TomlSyntaxError& err) {
    if (!checkUtf8()) return report(err);
    p_ = begin_;
    line_ = 1, col_ = 1;
    if (end_ - p_ >= 3 && p_[0] == 0xEF && p_[1] == 0xBB && p_[2] == 0xBF) p_ += 3;  // a UTF-8 byte order mark
    while (!eof()) {
      skipWs();
      if (eof()) break;
      const unsigned char c = *p_;
      if (c == '#') {
        if (!comment()) return report(err);
      } else if (c == '\n' || c == '\r') {
        // the newline itself, below
      } else if (c == '[') {
        if (!tableHeader()) return report(err);
      } else if (isBare(c) || c == '"' || c == '\'') {
        if (!keyval(0)) return report(err);
      } else {
        fail("expected a key, a [table], a comment or the end of the line");
        return report(err);
      }
      skipWs();
      if (!eof() && *p_ == '#' && !comment()) return report(err);
      if (!eof() && !newline()) {
        if (!what_) fail("expected the end of the line");
        return report(err);
      }
    }
    return true;
  }

 private:
  // ---- positions and errors --------------------------------------------------------------------------------
  bool eof() const { return p_ >= end_; }
  int peek(long ahead = 0) const { return end_ - p_ > ahead ? p_[ahead] : -1; }
  void step() {  // one ASCII character (never a newline)
    ++p_;
    ++col_;
  }
  bool fail(const char* what) { return failAt(col_, what); }
  bool failAt(uint32_t col, const char* what) {  // on the current line
    if (!what_) {
      what_ = what;
      err_line_ = line_, err_col_ = col;
    }
    return false;
  }
  bool report(TomlSyntaxError& err) const {
    err.line = err_line_;
    err.col = err_col_;
    err.what = what_ ? what_ : "not TOML";
    return false;
  }

  // Validates the whole text as UTF-8 first, so the grammar can step over a multi-byte character by its
  // lead byte alone; the error names the line and column of the bad byte.
  bool checkUtf8() {
    begin_ = p_;
    while (!eof()) {
      const unsigned char c = *p_;
      if (c < 0x80) {
        if (c == '\n') {
          ++line_, col_ = 1, ++p_;
        } else {
          step();
        }
        continue;
      }
      const long n = seqLen(c);
      if (n == 0 || end_ - p_ < n) return fail("invalid UTF-8");
      uint32_t cp = c & (n == 2 ? 0x1Fu : n == 3 ? 0x0Fu : 0x07u);
      for (long i = 1; i < n; ++i) {
        if ((p_[i] & 0xC0) != 0x80) return fail("invalid UTF-8");
        cp = cp << 6 | (p_[i] & 0x3Fu);
      }
      const uint32_t min = n == 2 ? 0x80u : n == 3 ? 0x800u : 0x10000u;
      if (cp < min || cp > 0x10FFFF) return fail("invalid UTF-8 (an overlong or out-of-range sequence)");
      if (cp >= 0xD800 && cp <= 0xDFFF) return fail("invalid UTF-8 (a surrogate)");
      p_ += n;
      ++col_;
    }
    return true;
  }
  static long seqLen(unsigned char c) {
    if (c >= 0xC2 && c <= 0xDF) return 2;
    if (c >= 0xE0 && c <= 0xEF) return 3;
    if (c >= 0xF0 && c <= 0xF4) return 4;
    return 0;
  }
  // Steps over one character inside a string or comment (already validated UTF-8).
  void stepChar() {
    const long n = *p_ < 0x80 ? 1 : seqLen(*p_);
    p_ += n;
    ++col_;
  }

  // ---- lexical pieces --------------------------------------------------------------------------------------
  static bool isBare(int c) {
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
  }
  static bool isDigit(int c) { return c >= '0' && c <= '9'; }
  static bool isHex(int c) { return isDigit(c) || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F'); }
  static bool isOct(int c) { return c >= '0' && c <= '7'; }
  static bool isBin(int c) { return c == '0' || c == '1'; }
  static bool isControl(int c) { return (c < 0x20 && c != '\t') || c == 0x7F; }

  void skipWs() {
    while (!eof() && (*p_ == ' ' || *p_ == '\t')) step();
  }
  // LF or CRLF.
  bool newline() {
    if (peek() == '\n') {
      ++p_, ++line_, col_ = 1;
      return true;
    }
    if (peek() == '\r') {
      if (peek(1) != '\n') return fail("a carriage return must be followed by a line feed");
      p_ += 2, ++line_, col_ = 1;
      return true;
    }
    return false;
  }
  bool comment() {
    step();  // '#'
    while (!eof() && *p_ != '\n') {
      if (*p_ == '\r') {
        if (peek(1) == '\n') return true;
        return fail("a carriage return must be followed by a line feed");
      }
      if (isControl(*p_)) return fail("control character in a comment");
      stepChar();
    }
    return true;
  }
  // Whitespace, comments and newlines (between array elements).
  bool skipWsCommentsNewlines() {
    for (;;) {
      skipWs();
      if (peek() == '#') {
        if (!comment()) return false;
      } else if (peek() == '\n' || peek() == '\r') {
        if (!newline()) return false;
      } else {
        return true;
      }
    }
  }

  // ---- keys and expressions --------------------------------------------------------------------------------
  bool simpleKey() {
    const int c = peek();
    if (isBare(c)) {
      while (isBare(peek())) step();
      return true;
    }
    if (c == '"') {
      if (peek(1) == '"' && peek(2) == '"') return fail("a multi-line string cannot be a key");
      return basicString();
    }
    if (c == '\'') {
      if (peek(1) == '\'' && peek(2) == '\'') return fail("a multi-line string cannot be a key");
      return literalString();
    }
    return fail("expected a key (letters, digits, '_', '-' or a quoted string)");
  }
  bool key() {
    if (!simpleKey()) return false;
    for (;;) {
      const unsigned char* save = p_;
      const uint32_t save_col = col_;
      skipWs();
      if (peek() != '.') {
        p_ = save, col_ = save_col;
        return true;
      }
      step();
      skipWs();
      if (!simpleKey()) return false;
    }
  }
  bool tableHeader() {
    step();  // '['
    const bool array = peek() == '[';
    if (array) step();
    skipWs();
    if (!key()) return false;
    skipWs();
    if (peek() != ']')
      return fail(array ? "expected ']]' after the table's key" : "expected ']' after the table's key");
    step();
    if (array) {
      if (peek() != ']') return fail("expected ']]' after the table's key");
      step();
    }
    return true;
  }
  bool keyval(uint32_t depth) {
    if (!key()) return false;
    skipWs();
    if (peek() != '=') return fail("expected '=' after the key");
    step();
    skipWs();
    return value(depth);
  }

  // ---- values ----------------------------------------------------------------------------------------------
  bool value(uint32_t depth) {
    const int c = peek();
    switch (c) {
      case '"': return peek(1) == '"' && peek(2) == '"' ? mlBasicString() : basicString();
      case '\'': return peek(1) == '\'' && peek(2) == '\'' ? mlLiteralString() : literalString();
      case 't': return word("true");
      case 'f': return word("false");
      case 'i': return word("inf");
      case 'n': return word("nan");
      case '[': return array(depth + 1);
      case '{': return inlineTable(depth + 1);
      case '+':
      case '-':
        step();
        if (peek() == 'i') return word("inf");
        if (peek() == 'n') return word("nan");
        if (!isDigit(peek())) return fail("expected a digit, inf or nan after the sign");
        return decimal(p_ - 1);
      default:
        if (isDigit(c)) return dateOrNumber();
        return fail("expected a value (a string, number, boolean, date-time, array or inline table)");
    }
  }
  bool word(const char* w) {
    for (const char* q = w; *q; ++q) {
      if (peek() != *q) return fail("expected a value (true, false, inf, nan, ...)");
      step();
    }
    return true;
  }
  // A run of digits with single underscores between digits.
  bool digits(bool (*is)(int), const char* what) {
    if (!is(peek())) return fail(what);
    while (true) {
      if (is(peek())) {
        step();
      } else if (peek() == '_' && is(peek(1))) {
        step();
      } else {
        return true;
      }
    }
  }
  bool tokenLength(const unsigned char* start) {
    return static_cast<uint64_t>(p_ - start) <= kMaxTomlTokenChars
               ? true
               : fail("a number or date-time longer than 64 characters");
  }
  // An integer or float in decimal; `start` is its first character (the sign, if any).
  bool decimal(const unsigned char* start) {
    if (peek() == '0') {
      step();
      if (isDigit(peek()) || peek() == '_') return fail("leading zeros are not allowed in a number");
    } else if (!digits(isDigit, "expected a digit")) {
      return false;
    }
    if (peek() == '.') {
      step();
      if (!digits(isDigit, "expected a digit after the decimal point")) return false;
    }
    if (peek() == 'e' || peek() == 'E') {
      step();
      if (peek() == '+' || peek() == '-') step();
      if (!digits(isDigit, "expected the exponent's digits")) return false;
    }
    return tokenLength(start);
  }
  bool twoDigits(uint32_t& v, const char* what) {
    if (!isDigit(peek()) || !isDigit(peek(1))) return fail(what);
    v = static_cast<uint32_t>((peek() - '0') * 10 + (peek(1) - '0'));
    step(), step();
    return true;
  }
  bool expect(char c, const char* what) {
    if (peek() != c) return fail(what);
    step();
    return true;
  }
  // HH:MM:SS[.fraction]
  bool time() {
    const uint32_t col = col_;
    uint32_t h = 0, m = 0, s = 0;
    if (!twoDigits(h, "expected a time HH:MM:SS") || !expect(':', "expected ':' in the time HH:MM:SS") ||
        !twoDigits(m, "expected the minutes of HH:MM:SS") || !expect(':', "expected ':' in the time HH:MM:SS") ||
        !twoDigits(s, "expected the seconds of HH:MM:SS"))
      return false;
    if (h > 23 || m > 59 || s > 59) return failAt(col, "the time is out of range (00:00:00 to 23:59:59)");
    if (peek() == '.') {
      step();
      if (!isDigit(peek())) return fail("expected the fraction of a second after '.'");
      while (isDigit(peek())) step();
    }
    return true;
  }
  static uint32_t daysIn(uint32_t year, uint32_t month) {
    static constexpr uint8_t kDays[12] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
    const bool leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
    return month == 2 && leap ? 29u : kDays[month - 1];
  }
  // A value that starts with a digit: a date-time (YYYY-MM-DD..., HH:MM:SS...) or a number.
  bool dateOrNumber() {
    const unsigned char* start = p_;
    long n = 0;
    while (isDigit(peek(n))) ++n;
    if (n == 2 && peek(2) == ':') return time() && tokenLength(start);  // a local time
    if (n != 4 || peek(4) != '-') {
      if (peek() == '0' && (peek(1) == 'x' || peek(1) == 'o' || peek(1) == 'b')) {
        const int base = peek(1);
        step(), step();
        const bool ok = base == 'x'   ? digits(isHex, "expected a hexadecimal digit after 0x")
                        : base == 'o' ? digits(isOct, "expected an octal digit after 0o")
                                      : digits(isBin, "expected a binary digit after 0b");
        return ok && tokenLength(start);
      }
      return decimal(start);
    }
    const uint32_t year =
        static_cast<uint32_t>((peek() - '0') * 1000 + (peek(1) - '0') * 100 + (peek(2) - '0') * 10 + (peek(3) - '0'));
    step(), step(), step(), step(), step();  // YYYY-
    uint32_t month = 0, day = 0;
    const uint32_t mcol = col_;
    if (!twoDigits(month, "expected the month of YYYY-MM-DD") || !expect('-', "expected '-' in the date YYYY-MM-DD") ||
        !twoDigits(day, "expected the day of YYYY-MM-DD"))
      return false;
    if (month < 1 || month > 12) return failAt(mcol, "the month is out of range (01 to 12)");
    if (day < 1 || day > daysIn(year, month)) return failAt(mcol + 3, "the day is out of range for its month");
    const bool t = peek() == 'T' || peek() == 't';
    if (!t && !(peek() == ' ' && isDigit(peek(1)))) return tokenLength(start);  // a local date
    step();                                                                     // 'T' or the space
    if (!time()) return false;
    if (peek() == 'Z' || peek() == 'z') {
      step();
    } else if (peek() == '+' || peek() == '-') {
      step();
      const uint32_t ocol = col_ - 1;
      uint32_t oh = 0, om = 0;
      if (!twoDigits(oh, "expected the offset's hours (+HH:MM)") || !expect(':', "expected ':' in the offset +HH:MM") ||
          !twoDigits(om, "expected the offset's minutes (+HH:MM)"))
        return false;
      if (oh > 23 || om > 59) return failAt(ocol, "the offset is out of range");
    }
    return tokenLength(start);
  }
  bool array(uint32_t depth) {
    if (depth > kMaxTomlNesting) return fail("arrays and inline tables nested more than 32 deep");
    step();  // '['
    if (!skipWsCommentsNewlines()) return false;
    if (peek() == ']') return step(), true;
    for (;;) {
      if (!value(depth) || !skipWsCommentsNewlines()) return false;
      if (peek() == ']') return step(), true;
      if (peek() != ',') return fail("expected ',' or ']' in the array");
      step();
      if (!skipWsCommentsNewlines()) return false;
      if (peek() == ']') return step(), true;
    }
  }
  bool inlineTable(uint32_t depth) {
    if (depth > kMaxTomlNesting) return fail("arrays and inline tables nested more than 32 deep");
    step();  // '{'
    skipWs();
    if (peek() == '}') return step(), true;
    for (;;) {
      if (!keyval(depth)) return false;
      skipWs();
      if (peek() == '}') return step(), true;
      if (peek() != ',') return fail("expected ',' or '}' in the inline table (on one line)");
      step();
      skipWs();
      if (peek() == '}') return fail("a trailing comma is not allowed in an inline table");
    }
  }

  // ---- strings ---------------------------------------------------------------------------------------------
  bool hexEscape(int count, uint32_t col) {
    uint32_t v = 0;
    for (int i = 0; i < count; ++i) {
      const int c = peek();
      if (!isHex(c)) return fail("expected hexadecimal digits in a \\u or \\U escape");
      v = v * 16 + static_cast<uint32_t>(isDigit(c) ? c - '0' : (c | 0x20) - 'a' + 10);
      step();
    }
    if (v > 0x10FFFF || (v >= 0xD800 && v <= 0xDFFF)) return failAt(col, "the escape is not a Unicode scalar value");
    return true;
  }
  bool escape(bool multi_line) {
    const uint32_t col = col_;
    step();  // '\'
    const int c = peek();
    switch (c) {
      case 'b':
      case 't':
      case 'n':
      case 'f':
      case 'r':
      case '"':
      case '\\': step(); return true;
      case 'u': step(); return hexEscape(4, col);
      case 'U': step(); return hexEscape(8, col);
      default: break;
    }
    if (multi_line && (c == ' ' || c == '\t' || c == '\n' || c == '\r')) {  // a line-ending backslash
      skipWs();
      if (!newline()) return fail("a line-ending backslash must be the last thing on its line");
      if (!skipWsCommentlessNewlines()) return false;
      if (peek() >= 0x80) return fail("a non-ASCII character right after a line-ending backslash");
      return true;
    }
    return fail("unknown escape sequence (allowed: \\b \\t \\n \\f \\r \\\" \\\\ \\uXXXX \\UXXXXXXXX)");
  }
  bool skipWsCommentlessNewlines() {
    for (;;) {
      skipWs();
      if (peek() == '\n' || peek() == '\r') {
        if (!newline()) return false;
      } else {
        return true;
      }
    }
  }
  bool basicString() {
    step();  // '"'
    for (;;) {
      const int c = peek();
      if (c < 0) return fail("unterminated string");
      if (c == '"') return step(), true;
      if (c == '\\') {
        if (!escape(false)) return false;
        continue;
      }
      if (c == '\n' || c == '\r') return fail("a newline in a single-line string");
      if (isControl(c)) return fail("control character in a string");
      stepChar();
    }
  }
  bool literalString() {
    step();  // '\''
    for (;;) {
      const int c = peek();
      if (c < 0) return fail("unterminated string");
      if (c == '\'') return step(), true;
      if (c == '\n' || c == '\r') return fail("a newline in a single-line string");
      if (isControl(c)) return fail("control character in a string");
      stepChar();
    }
  }
  // """...""" and '''...''': up to two quotes in a row inside, up to two more right before the end.
  bool multiLine(char quote, bool escapes) {
    step(), step(), step();
    for (;;) {
      const int c = peek();
      if (c < 0) return fail("unterminated multi-line string");
      if (c == quote) {
        long q = 0;
        while (peek(q) == quote) ++q;
        if (q > 5) return fail("too many quotes at the end of a multi-line string");
        for (long i = 0; i < q; ++i) step();
        if (q >= 3) return true;
        continue;
      }
      if (c == '\\' && escapes) {
        if (!escape(true)) return false;
        continue;
      }
      if (c == '\n' || c == '\r') {
        if (!newline()) return false;
        continue;
      }
      if (isControl(c)) return fail("control character in a string");
      stepChar();
    }
  }
  bool mlBasicString() { return multiLine('"', true); }
  bool mlLiteralString() { return multiLine('\'', false); }

  const unsigned char* p_;
  const unsigned char* end_;
  const unsigned char* begin_ = nullptr;
  uint32_t line_ = 1, col_ = 1;
  const char* what_ = nullptr;
  uint32_t err_line_ = 0, err_col_ = 0;
};

}  // namespace

bool checkTomlSyntax(std::string_view text, TomlSyntaxError& err) {
  Recogniser r(text);
  return r.run(err);
}

}  // namespace fw::config
