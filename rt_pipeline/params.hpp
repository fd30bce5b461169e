// The detection's parameters checked against their documented ranges, and the names of its enums: the
// dependency-free part of rt_pipeline (library rt_params), which the configuration loader links without
// the pipeline itself.
#pragma once

#include "firmware/base/error_text.hpp"
#include "firmware/base/status.hpp"
#include "rt_pipeline/types.hpp"

namespace rt {

//! Checks every parameter against its documented range. InvalidArg with `what` naming the first bad one.
fw::Status validate(const PipelineParams& p, fw::ErrorText* what);

}  // namespace rt
