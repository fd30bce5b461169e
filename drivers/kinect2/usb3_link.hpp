// The USB 3 link settings the sensor needs before its depth stream runs, on the default control pipe:
//   1. SET_ISOCH_DELAY (request 0x31, wValue 40: the delay in ns from the host to the device when no
//      SuperSpeed hub sits in between; USB 3.1 section 9.4.11),
//   2. the depth interface in its zero-bandwidth alternate setting,
//   3. SET_FEATURE U1_ENABLE (selector 48) and 4. SET_FEATURE U2_ENABLE (selector 49), both to the device
//      (USB 3.1 section 9.4.9): the link may enter its low-power states between isochronous bursts.
// Each is a start-up step of its own (kinect2::StartStep) with the command policy's timeout and attempts; a
// timeout or a stalled request is retried, a disconnect is not. No USB library: the transport is a
// ControlPipe (libusb in the driver, a script in the tests).
#pragma once

#include <cstdint>

#include "drivers/kinect2/command_channel.hpp"
#include "firmware/base/status.hpp"

namespace kinect2 {

inline constexpr uint8_t kRequestSetFeature = 0x03;
inline constexpr uint8_t kRequestSetIsochDelay = 0x31;
inline constexpr uint16_t kFeatureU1Enable = 48;
inline constexpr uint16_t kFeatureU2Enable = 49;
inline constexpr uint16_t kIsochDelayNs = 40;
inline constexpr uint8_t kRequestTypeStandardDevice = 0x00;  //!< host to device, standard, device

//! The default control pipe and the interface selection. Statuses: Timeout, Disconnected, IoError (a
//! stalled request).
class ControlPipe {
 public:
  virtual ~ControlPipe() = default;
  //! A control request without a data stage.
  virtual fw::Status controlOut(uint8_t request_type, uint8_t request, uint16_t value, uint16_t index,
                                uint32_t timeout_ms) = 0;
  virtual fw::Status setAltSetting(uint8_t interface, uint8_t alt) = 0;
};

struct LinkResult {
  StartStep failed = StartStep::None;
  fw::Status failed_status = fw::Status::Ok;
  uint32_t attempts = 0;  //!< requests sent (first tries and retries)
  uint32_t timeouts = 0;
};

//! Runs the four link steps in order; `depth_interface` / `idle_alt` name the depth interface's
//! zero-bandwidth setting. On failure `out.failed` names the step and the later steps are not run.
[[nodiscard]] fw::Status runLinkSetup(ControlPipe& pipe, const CommandPolicy& policy, uint8_t depth_interface,
                                      uint8_t idle_alt, LinkResult& out);

}  // namespace kinect2
