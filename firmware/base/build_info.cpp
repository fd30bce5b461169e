#include "firmware/base/build_info.hpp"

#ifndef BACKREACH_VERSION
#error "BACKREACH_VERSION, BACKREACH_ARCH and BACKREACH_FP_RULES come from firmware/CMakeLists.txt"
#endif

namespace fw {

const BuildInfo& buildInfo() {
  static const BuildInfo info{BACKREACH_VERSION, BACKREACH_ARCH, BACKREACH_FP_RULES};
  return info;
}

}  // namespace fw
