// A minimal streaming JSON writer for the maintainer tool's machine-readable output (one object per line
// where it streams). Writes straight to a FILE*; no allocation; the caller nests objects and arrays.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdio>

#include "hal/geometry.hpp"

namespace cli {

class Json {
 public:
  explicit Json(FILE* f) : f_(f) {}
  Json& beginObject(const char* key = nullptr) { return open(key, '{'); }
  Json& endObject() { return close('}'); }
  Json& beginArray(const char* key = nullptr) { return open(key, '['); }
  Json& endArray() { return close(']'); }
  Json& kv(const char* key, const char* v) {
    sep(key);
    str(v);
    return *this;
  }
  Json& kv(const char* key, bool v) {
    sep(key);
    std::fputs(v ? "true" : "false", f_);
    return *this;
  }
  Json& kv(const char* key, int64_t v) {
    sep(key);
    std::fprintf(f_, "%lld", static_cast<long long>(v));
    return *this;
  }
  Json& kv(const char* key, uint32_t v) { return kv(key, int64_t{v}); }
  Json& kv(const char* key, int32_t v) { return kv(key, int64_t{v}); }
  Json& kv(const char* key, uint64_t v) { return kv(key, static_cast<int64_t>(v)); }
  Json& kv(const char* key, double v) {
    sep(key);
    num(v);
    return *this;
  }
  Json& kv(const char* key, float v) { return kv(key, double(v)); }
  Json& kv(const char* key, hal::Vec3 v) {
    sep(key);
    std::fputc('[', f_);
    num(v.x);
    std::fputc(',', f_);
    num(v.y);
    std::fputc(',', f_);
    num(v.z);
    std::fputc(']', f_);
    return *this;
  }
  //! An array element (inside beginArray).
  Json& value(double v) {
    sep(nullptr);
    num(v);
    return *this;
  }
  Json& value(hal::Vec3 v) { return kv(nullptr, v); }
  //! Ends the top-level object's line.
  void line() {
    std::fputc('\n', f_);
    std::fflush(f_);
    first_ = true;
  }

 private:
  Json& open(const char* key, char c) {
    sep(key);
    std::fputc(c, f_);
    first_ = true;
    return *this;
  }
  Json& close(char c) {
    std::fputc(c, f_);
    first_ = false;
    return *this;
  }
  void sep(const char* key) {
    if (!first_) std::fputc(',', f_);
    first_ = false;
    if (key) {
      str(key);
      std::fputc(':', f_);
    }
  }
  void num(double v) {
    if (!std::isfinite(v)) {
      std::fputs("null", f_);
      return;
    }
    std::fprintf(f_, "%.6g", v);
  }
  void str(const char* s) {
    std::fputc('"', f_);
    for (; *s; ++s) {
      const unsigned char c = static_cast<unsigned char>(*s);
      if (c == '"' || c == '\\') {
        std::fputc('\\', f_);
        std::fputc(c, f_);
      } else if (c < 0x20) {
        std::fprintf(f_, "\\u%04x", c);
      } else {
        std::fputc(c, f_);
      }
    }
    std::fputc('"', f_);
  }
  FILE* f_;
  bool first_ = true;
};

}  // namespace cli
