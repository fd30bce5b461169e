#include "firmware/calib/runner.hpp"

namespace fw::calib {

hal::Pose inversePose(const hal::Pose& p) {
  hal::Pose q;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) q.r[i][j] = p.r[j][i];
  q.t = -1.0f * q.rotate(p.t);
  return q;
}

uint32_t firstTargetOutOfView(std::span<const hal::Vec3> targets, const hal::Pose& prior,
                              const hal::TofIntrinsics& intr, uint32_t width, uint32_t height) {
  const hal::Pose disp_to_cam = inversePose(prior);
  const float m = 0.08f * float(width);
  for (uint32_t i = 0; i < targets.size(); ++i) {
    const hal::Vec3 q = disp_to_cam.apply(targets[i]);
    const float u = q.z > 0 ? intr.fx * q.x / q.z + intr.cx : -1;
    const float v = q.z > 0 ? intr.fy * q.y / q.z + intr.cy : -1;
    if (!(u >= m && u <= float(width) - m && v >= m && v <= float(height) - m)) return i;
  }
  return uint32_t(targets.size());
}

Runner::Runner(rt::Pipeline& pipeline, Procedure& procedure, const FingertipParams& fp, const hal::Pose& prior)
    : pipeline_(pipeline), procedure_(procedure), fp_(fp), reach_(inversePose(prior).rotate({0, 0, 1})) {}

fw::Status Runner::step(const hal::TofFrameView& frame, int64_t t_ns, RunStep& out) {
  out = RunStep{};
  if (const fw::Status s = pipeline_.processFrame(frame, res_); s != fw::Status::Ok) return s;
  if (learning_) {
    if (res_.reason == rt::NoHandReason::LearningBackground) {
      out.learning = true;
      return fw::Status::Ok;
    }
    learning_ = false;
    out.learned = true;
    return fw::Status::Ok;
  }
  // A down-sampled cloud leaves too few points on the fingertip: its cap at the frame's resolution.
  const CapSource source{frame, &pipeline_.pixels(), res_.counts.downsample_stride};
  out.hand = res_.detected &&
             fingertipCap(pipeline_.cloud(), pipeline_.clusters().labels(), static_cast<uint32_t>(res_.cluster_index),
                          res_.raw, reach_, fp_, out.tip, nullptr, &source);
  out.event = procedure_.feed(t_ns, out.hand, out.tip);
  return fw::Status::Ok;
}

}  // namespace fw::calib
