// What this build is, for the records it writes and the recordings it replays: the firmware version, the
// architecture it was compiled for and the floating-point build rules (BACKREACH_FP_RULES in the top
// CMakeLists.txt). Two builds with the same rules give bit-identical detection and physics results for the
// same input, whatever their architecture (README "Floating-point rules").
#pragma once

namespace fw {

struct BuildInfo {
  const char* firmware_version;  //!< the project's version ("0.1.0")
  const char* arch;              //!< CMAKE_SYSTEM_PROCESSOR of the build ("x86_64", "aarch64")
  const char* fp_rules;          //!< identifier of the floating-point rules and of the maths routines
};

const BuildInfo& buildInfo();

}  // namespace fw
