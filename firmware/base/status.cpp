#include "firmware/base/status.hpp"

#include <cstdio>
#include <cstdlib>

namespace fw {

const char* statusName(Status s) {
  switch (s) {
    case Status::Ok: return "ok";
    case Status::NotReady: return "not_ready";
    case Status::Timeout: return "timeout";
    case Status::Disconnected: return "disconnected";
    case Status::Busy: return "busy";
    case Status::InvalidArg: return "invalid_arg";
    case Status::NoSpace: return "no_space";
    case Status::IoError: return "io_error";
    case Status::BadData: return "bad_data";
    case Status::Unsupported: return "unsupported";
  }
  return "unknown";
}

void assertFailed(const char* file, int line, const char* expr) {
  // stderr is unbuffered; this is the last thing the process says.
  std::fprintf(stderr, "FW_ASSERT failed: %s at %s:%d\n", expr, file, line);
  std::abort();
}

}  // namespace fw
