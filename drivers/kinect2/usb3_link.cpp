#include "drivers/kinect2/usb3_link.hpp"

namespace kinect2 {

namespace {

enum class Op : uint8_t { Control, AltSetting };
struct LinkStep {
  StartStep step;
  Op op;
  uint8_t type;
  uint8_t request;
  uint16_t value;
  uint16_t index;
  const uint8_t* data;
  uint16_t length;
};

// One step within the policy: retried on a timeout or a stall, never on a disconnect. A stalled SET_SEL
// is taken as the device's answer (counted in `refused`).
fw::Status runStep(ControlPipe& pipe, const CommandPolicy& policy, uint8_t interface, const LinkStep& s,
                   LinkResult& out) {
  fw::Status r = fw::Status::IoError;
  for (uint32_t a = 0; a < policy.attempts; ++a) {
    ++out.attempts;
    r = s.op == Op::Control ? pipe.controlOut(s.type, s.request, s.value, s.index, s.data, s.length, policy.timeout_ms)
                            : pipe.setAltSetting(interface, static_cast<uint8_t>(s.value));
    if (r == fw::Status::IoError && s.step == StartStep::SetSel) {
      ++out.refused;
      return fw::Status::Ok;
    }
    if (r == fw::Status::Ok || r == fw::Status::Disconnected) break;
    if (r == fw::Status::Timeout) ++out.timeouts;
  }
  if (r != fw::Status::Ok) {
    out.failed = s.step;
    out.failed_status = r;
  }
  return r;
}

}  // namespace

void encodeSel(uint8_t (&out)[kSelBytes]) {
  out[0] = kSelU1ExitUs;
  out[1] = 0;  // U1 path exit latency
  out[2] = static_cast<uint8_t>(kSelU2ExitUs & 0xff);
  out[3] = static_cast<uint8_t>(kSelU2ExitUs >> 8);
  out[4] = out[5] = 0;  // U2 path exit latency
}

fw::Status runLinkSetup(ControlPipe& pipe, const CommandPolicy& policy, uint8_t depth_interface, uint8_t idle_alt,
                        LinkResult& out) {
  out = LinkResult{};
  if (policy.attempts == 0 || policy.timeout_ms == 0) return fw::Status::InvalidArg;
  uint8_t sel[kSelBytes];
  encodeSel(sel);
  constexpr uint8_t kDev = kRequestTypeStandardDevice, kIf = kRequestTypeStandardInterface;
  constexpr uint8_t kFeature = kRequestSetFeature;
  const uint16_t suspend = uint16_t{kSuspendLowPower | kSuspendRemoteWake} << 8 | kVideoFunctionInterface;
  const LinkStep steps[] = {
      {StartStep::IsochDelay,      Op::Control,    kDev, kRequestSetIsochDelay, kIsochDelayNs,           0,       nullptr, 0        },
      {StartStep::SetSel,          Op::Control,    kDev, kRequestSetSel,        0,                       0,       sel,     kSelBytes},
      {StartStep::DepthIdle,       Op::AltSetting, 0,    0,                     idle_alt,                0,       nullptr, 0        },
      {StartStep::U1Enable,        Op::Control,    kDev, kFeature,              kFeatureU1Enable,        0,       nullptr, 0        },
      {StartStep::U2Enable,        Op::Control,    kDev, kFeature,              kFeatureU2Enable,        0,       nullptr, 0        },
      {StartStep::FunctionSuspend, Op::Control,    kIf,  kFeature,              kFeatureFunctionSuspend, suspend, nullptr, 0        },
  };
  for (const LinkStep& s : steps) FW_TRY(runStep(pipe, policy, depth_interface, s, out));
  return fw::Status::Ok;
}

fw::Status setFunctionSuspended(ControlPipe& pipe, const CommandPolicy& policy, bool suspend, LinkResult& out) {
  if (policy.attempts == 0 || policy.timeout_ms == 0) return fw::Status::InvalidArg;
  const uint16_t options = suspend ? uint16_t{kSuspendLowPower | kSuspendRemoteWake} : uint16_t{0};
  const LinkStep s = {suspend ? StartStep::FunctionSuspend : StartStep::FunctionResume,
                      Op::Control,
                      kRequestTypeStandardInterface,
                      kRequestSetFeature,
                      kFeatureFunctionSuspend,
                      static_cast<uint16_t>(options << 8 | kVideoFunctionInterface),
                      nullptr,
                      0};
  return runStep(pipe, policy, 0, s, out);
}

}  // namespace kinect2
