// Finding a UVC camera's video nodes by USB vendor/product id and serial number in sysfs, never by
// /dev/videoN order (which changes with plug order and ports):
//
//   <sysfs>/class/video4linux/videoN/device      -> the USB interface the node belongs to
//   <sysfs>/class/video4linux/videoN/device/../idVendor, idProduct, serial   (the USB device)
//
// All video nodes of one camera share that USB device (its canonical path tells them apart from another
// camera's). The sysfs root is a parameter, so tests can lay out a tree of their own. Reads a handful of
// small files; called at connect time on the driver's I/O thread, never on the frame path.
#pragma once

#include <cstdint>

namespace drv::uvc {

inline constexpr uint32_t kMaxNodes = 16;

struct VideoNode {
  char name[16] = {};       //!< "video2"
  char usb_path[192] = {};  //!< canonical path of the USB device directory
  uint16_t vid = 0, pid = 0;
  char serial[32] = {};  //!< "" when the device has none
};

//! The video4linux nodes under `sysfs_root` whose USB device is vid:pid (and has `serial`, unless it is
//! empty), sorted by USB device path, then by node number. Returns how many were written (at most cap).
uint32_t findNodes(const char* sysfs_root, uint16_t vid, uint16_t pid, const char* serial, VideoNode* out,
                   uint32_t cap);

}  // namespace drv::uvc
