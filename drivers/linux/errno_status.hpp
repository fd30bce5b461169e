// errno -> fw::Status, the only place the Linux drivers translate error numbers.
#pragma once

#include "firmware/base/status.hpp"

namespace drv::lnx {

//! Maps an errno value (positive) to the firmware's Status. 0 maps to Ok.
fw::Status statusFromErrno(int err);

}  // namespace drv::lnx
