#include "drivers/kinect2/usb3_link.hpp"

namespace kinect2 {

namespace {

enum class Op : uint8_t { Control, AltSetting };
struct LinkStep {
  StartStep step;
  Op op;
  uint8_t request;
  uint16_t value;
};

}  // namespace

fw::Status runLinkSetup(ControlPipe& pipe, const CommandPolicy& policy, uint8_t depth_interface, uint8_t idle_alt,
                        LinkResult& out) {
  out = LinkResult{};
  if (policy.attempts == 0 || policy.timeout_ms == 0) return fw::Status::InvalidArg;
  const LinkStep steps[] = {
      {StartStep::IsochDelay, Op::Control, kRequestSetIsochDelay, kIsochDelayNs},
      {StartStep::DepthIdle, Op::AltSetting, 0, idle_alt},
      {StartStep::U1Enable, Op::Control, kRequestSetFeature, kFeatureU1Enable},
      {StartStep::U2Enable, Op::Control, kRequestSetFeature, kFeatureU2Enable},
  };
  for (const LinkStep& s : steps) {
    fw::Status r = fw::Status::IoError;
    for (uint32_t a = 0; a < policy.attempts; ++a) {
      ++out.attempts;
      r = s.op == Op::Control ? pipe.controlOut(kRequestTypeStandardDevice, s.request, s.value, 0, policy.timeout_ms)
                              : pipe.setAltSetting(depth_interface, static_cast<uint8_t>(s.value));
      if (r == fw::Status::Ok || r == fw::Status::Disconnected) break;
      if (r == fw::Status::Timeout) ++out.timeouts;
    }
    if (r != fw::Status::Ok) {
      out.failed = s.step;
      out.failed_status = r;
      return r;
    }
  }
  return fw::Status::Ok;
}

}  // namespace kinect2
