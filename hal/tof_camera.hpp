// The ToF camera as the firmware sees it. No device library types above this line.
#pragma once

#include "firmware/base/status.hpp"
#include "hal/tof_frame.hpp"

namespace hal {

struct TofDeviceInfo {
  char serial[32] = {};
  char firmware[16] = {};
  uint16_t width = 0;
  uint16_t height = 0;
  TofIntrinsics intrinsics{};
  //! The camera's frames carry its native depth counts (TofFrame::depth, Z16): recordings and the black
  //! box store those (4 bytes a pixel at most: counts and infrared) instead of the float planes (20).
  bool depth_counts = false;
};

class TofCamera {
 public:
  virtual ~TofCamera() = default;
  //! Slow (enumerate, claim, configure); only the driver's I/O thread or start-up calls it.
  virtual fw::Status open() = 0;
  virtual void close() = 0;
  virtual fw::Status startStream() = 0;
  virtual void stopStream() = 0;
  virtual TofDeviceInfo info() const = 0;
  //! Copies the newest complete frame into `out`. Never blocks: NotReady when there is no new frame,
  //! Disconnected when the device is gone.
  virtual fw::Status poll(TofFrame& out) = 0;
};

}  // namespace hal
