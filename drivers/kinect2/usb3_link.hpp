// The USB 3 link and power settings the sensor needs before its depth stream runs, on the default control
// pipe, in the sensor's order:
//   1. SET_ISOCH_DELAY (request 0x31, wValue 40: the delay in ns from the host to the device when no
//      SuperSpeed hub sits in between; USB 3.1 section 9.4.11),
//   2. SET_SEL (request 0x30, a 6-byte data stage: the U1 and U2 system exit latencies, 85 us each, and
//      their path exit latencies, 0; section 9.4.12),
//   3. the depth interface in its zero-bandwidth alternate setting,
//   4. SET_FEATURE U1_ENABLE (selector 48) and 5. SET_FEATURE U2_ENABLE (selector 49), both to the device
//      (section 9.4.9): the link may enter its low-power states between isochronous bursts,
//   6. SET_FEATURE FUNCTION_SUSPEND (selector 0) to the video function's first interface (0), low-power
//      suspend and remote wake on (wIndex's high byte 0x03): the function rests while nothing runs;
// then, before the command transactions, 7. FUNCTION_SUSPEND again with the options cleared (the function
// resumed), and on stop the function suspended once more (best effort).
//
// Each is a start-up step of its own (kinect2::StartStep) with the command policy's timeout and attempts; a
// timeout or a stalled request is retried, a disconnect is not. One exception: a SET_SEL the device stalls
// is not retried and does not stop the start-up (some sensors refuse the request; the link then keeps the
// device's own exit latencies): it is counted (LinkResult::refused). No USB library: the transport is a
// ControlPipe (libusb in the driver, a script in the tests).
#pragma once

#include <cstddef>
#include <cstdint>

#include "drivers/kinect2/command_channel.hpp"
#include "firmware/base/status.hpp"

namespace kinect2 {

inline constexpr uint8_t kRequestSetInterface = 0x0B;  //!< what an alternate setting sends on the wire
inline constexpr uint8_t kRequestSetFeature = 0x03;
inline constexpr uint8_t kRequestSetSel = 0x30;
inline constexpr uint8_t kRequestSetIsochDelay = 0x31;
inline constexpr uint16_t kFeatureFunctionSuspend = 0;  //!< interface feature selector
inline constexpr uint16_t kFeatureU1Enable = 48;
inline constexpr uint16_t kFeatureU2Enable = 49;
inline constexpr uint16_t kIsochDelayNs = 40;
inline constexpr uint8_t kSelU1ExitUs = 85;   //!< U1 system exit latency sent (SET_SEL's first byte)
inline constexpr uint16_t kSelU2ExitUs = 85;  //!< U2 system exit latency sent (SET_SEL's bytes 2..3)
inline constexpr std::size_t kSelBytes = 6;
inline constexpr uint8_t kSuspendLowPower = 0x01;               //!< FUNCTION_SUSPEND option: low-power suspend
inline constexpr uint8_t kSuspendRemoteWake = 0x02;             //!< FUNCTION_SUSPEND option: remote wake enabled
inline constexpr uint8_t kVideoFunctionInterface = 0;           //!< the video function's first interface
inline constexpr uint8_t kRequestTypeStandardDevice = 0x00;     //!< host to device, standard, device
inline constexpr uint8_t kRequestTypeStandardInterface = 0x01;  //!< host to device, standard, interface

//! SET_SEL's data stage: U1SEL, U1PEL (one byte each), U2SEL, U2PEL (16 bits little-endian each).
void encodeSel(uint8_t (&out)[kSelBytes]);

//! The default control pipe and the interface selection. Statuses: Timeout, Disconnected, IoError (a
//! stalled request).
class ControlPipe {
 public:
  virtual ~ControlPipe() = default;
  //! A control request from the host: `length` bytes of `data` in its data stage (none when 0).
  virtual fw::Status controlOut(uint8_t request_type, uint8_t request, uint16_t value, uint16_t index,
                                const uint8_t* data, uint16_t length, uint32_t timeout_ms) = 0;
  virtual fw::Status setAltSetting(uint8_t interface, uint8_t alt) = 0;
};

struct LinkResult {
  StartStep failed = StartStep::None;
  fw::Status failed_status = fw::Status::Ok;
  uint32_t attempts = 0;  //!< requests sent (first tries and retries)
  uint32_t timeouts = 0;
  uint32_t refused = 0;  //!< SET_SEL requests the device stalled (not retried, not a failure)
};

//! Runs the six link steps in order (1-6 above); `depth_interface` / `idle_alt` name the depth interface's
//! zero-bandwidth setting. On failure `out.failed` names the step and the later steps are not run.
[[nodiscard]] fw::Status runLinkSetup(ControlPipe& pipe, const CommandPolicy& policy, uint8_t depth_interface,
                                      uint8_t idle_alt, LinkResult& out);

//! FUNCTION_SUSPEND to the video function: `suspend` true (low-power suspend, remote wake) or false
//! (resumed), within the policy (step FunctionSuspend / FunctionResume). Adds to `out`'s counts; on
//! failure `out.failed` names the step.
[[nodiscard]] fw::Status setFunctionSuspended(ControlPipe& pipe, const CommandPolicy& policy, bool suspend,
                                              LinkResult& out);

}  // namespace kinect2
