#include "drivers/kinect2/depth_stream.hpp"

namespace kinect2 {

fw::Status DepthStream::start(const DepthParams& cam, const uint8_t* p0_answer, std::size_t p0_len,
                              const DecoderOptions& opt) {
  started_ = false;
  FW_TRY(asm_.reserve());
  // The decoder reserves the frame it is given; the slot's other two buffers get the same mode.
  FW_TRY(dec_.start(cam, p0_answer, p0_len, opt, slot_.back()));
  const uint16_t w = dec_.width(), h = dec_.height();
  const hal::TofIntrinsics in = dec_.intrinsics();
  const fw::Status s = slot_.forEachBuffer([w, h, in](hal::TofFrame& f) {
    if (f.capacity() < uint32_t{w} * h) {
      const fw::Status r = f.reserve(w, h);
      if (r != fw::Status::Ok) return r;
    }
    f.intrinsics = in;
    return fw::Status::Ok;
  });
  if (s != fw::Status::Ok) return s;
  started_ = true;
  return fw::Status::Ok;
}

void DepthStream::onPacket(const uint8_t* p, std::size_t len, int64_t now_ns) {
  if (!started_) return;
  if (!asm_.feed(p, len)) return;
  hal::TofFrame& f = slot_.back();
  if (dec_.decode(asm_.frame(), kFrameBytes, f) != fw::Status::Ok) {
    ++c_.decode_errors;
    return;
  }
  f.seq = asm_.frameSequence();
  f.t_capture_ns = now_ns;
  slot_.publish();
  ++c_.decoded;
}

fw::Status DepthStream::poll(hal::TofFrame& out) {
  if (!started_) return fw::Status::NotReady;
  if (!slot_.update()) return fw::Status::NotReady;
  const hal::TofFrame& f = slot_.front();
  if (out.capacity() < f.pixels()) return fw::Status::InvalidArg;
  out = f;
  return fw::Status::Ok;
}

}  // namespace kinect2
