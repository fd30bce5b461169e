#include "firmware/base/error_text.hpp"

#include <cstdio>
#include <cstring>

namespace fw {

void ErrorText::clear() {
  status = Status::Ok;
  text[0] = '\0';
}

Status ErrorText::vset(Status s, const char* fmt, va_list args) {
  status = s;
  std::vsnprintf(text, sizeof text, fmt, args);
  return s;
}

Status ErrorText::set(Status s, const char* fmt, ...) {
  va_list args;
  va_start(args, fmt);
  (void)vset(s, fmt, args);
  va_end(args);
  return s;
}

void ErrorText::vappend(const char* fmt, va_list args) {
  const std::size_t n = std::strlen(text);
  if (n + 1 < sizeof text) std::vsnprintf(text + n, sizeof text - n, fmt, args);
}

void ErrorText::append(const char* fmt, ...) {
  va_list args;
  va_start(args, fmt);
  vappend(fmt, args);
  va_end(args);
}

void ErrorText::prefix(const char* fmt, ...) {
  char old[kCapacity];
  std::memcpy(old, text, sizeof old);
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(text, sizeof text, fmt, args);
  va_end(args);
  append("%s", old);
}

Status fail(ErrorText* err, Status s, const char* fmt, ...) {
  if (err != nullptr) {
    va_list args;
    va_start(args, fmt);
    (void)err->vset(s, fmt, args);
    va_end(args);
  }
  return s;
}

}  // namespace fw
