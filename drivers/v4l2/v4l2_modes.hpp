// What a V4L2 capture node offers: VIDIOC_ENUM_FMT, VIDIOC_ENUM_FRAMESIZES and VIDIOC_ENUM_FRAMEINTERVALS
// through the V4l2Io seam, into a fixed-size table (no allocation), and the choice of the supported mode
// nearest to a requested one. Stepwise and continuous sizes and intervals are kept as ranges.
#pragma once

#include <cstddef>
#include <cstdint>

#include "drivers/v4l2/v4l2_io.hpp"
#include "firmware/config/capacities.hpp"

namespace drv::v4l2 {

inline constexpr uint32_t kMaxListedModes = cfg::kMaxV4l2ListedModes;

//! One (format, size) the node offers with its frame rates: discrete rates in fps[], or a range.
struct ListedMode {
  uint32_t fourcc = 0;
  uint32_t width = 0, height = 0;
  uint32_t fps[8] = {};  //!< discrete rates (whole fps, highest first as the device lists them)
  uint32_t fps_count = 0;
  uint32_t fps_min = 0, fps_max = 0;  //!< stepwise/continuous intervals: the range (fps_count = 0)
};

struct ModeList {
  ListedMode modes[kMaxListedModes];
  uint32_t count = 0;
  bool truncated = false;  //!< the node listed more than kMaxListedModes
  bool hasFormat(uint32_t fourcc) const;
};

//! Fills `out` from the open node `fd`. 0, or -errno of the first failing VIDIOC_ENUM_FMT (the size and
//! interval enumerations are optional: a node that refuses them lists the format with size 0).
int listModes(V4l2Io& io, int fd, ModeList& out);

//! The mode of `fourcc` nearest to width x height at fps: the smallest |dw| + |dh|, then the nearest rate
//! (ties: the higher). False when the node offers no such format (or only with unknown sizes).
//! `max_pixels` (0: no limit) leaves out larger sizes.
bool nearestMode(const ModeList& list, uint32_t fourcc, uint32_t width, uint32_t height, uint32_t fps,
                 uint32_t max_pixels, uint32_t* out_width, uint32_t* out_height, uint32_t* out_fps);

//! "Z16 " etc.: the fourcc as four printable characters (NUL-terminated into out[5]).
void fourccName(uint32_t fourcc, char out[5]);

//! "YUYV 640x480@30/15, GREY 320x240@30, ..." into `out` (truncated with "..." when it does not fit).
void describeModes(const ModeList& list, char* out, size_t cap);

}  // namespace drv::v4l2
