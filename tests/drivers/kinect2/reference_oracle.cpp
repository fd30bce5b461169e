// Glue to the reference decoder: only its public processor interface is used.
#include "tests/drivers/kinect2/reference_oracle.hpp"

#include <cstring>

#include <libfreenect2/depth_packet_processor.h>
#include <libfreenect2/frame_listener.hpp>

// Defined in the reference's device code, which the oracle does not compile.
libfreenect2::Freenect2Device::Config::Config()
    : MinDepth(0.5f), MaxDepth(4.5f), EnableBilateralFilter(true), EnableEdgeAwareFilter(true) {}

namespace {

class Capture : public libfreenect2::FrameListener {
 public:
  float* depth = nullptr;
  float* ir = nullptr;
  bool got_depth = false;
  bool onNewFrame(libfreenect2::Frame::Type type, libfreenect2::Frame* frame) override {
    const std::size_t n = 512 * 424 * sizeof(float);
    if (type == libfreenect2::Frame::Depth) {
      std::memcpy(depth, frame->data, n);
      got_depth = true;
    } else if (type == libfreenect2::Frame::Ir) {
      std::memcpy(ir, frame->data, n);
    }
    return false;  // the processor keeps its frames
  }
};

}  // namespace

namespace kinect2_oracle {

bool available() { return true; }

bool decode(const uint8_t* p0_answer, std::size_t p0_len, const float* xtable, const float* ztable, const int16_t* lut,
            const uint8_t* raw, std::size_t raw_len, float* depth_mm, float* ir) {
  libfreenect2::CpuDepthPacketProcessor proc;
  libfreenect2::DepthPacketProcessor::Config cfg;
  cfg.EnableBilateralFilter = false;
  cfg.EnableEdgeAwareFilter = false;
  proc.setConfiguration(cfg);
  Capture cap;
  cap.depth = depth_mm;
  cap.ir = ir;
  proc.setFrameListener(&cap);
  proc.loadP0TablesFromCommandResponse(const_cast<unsigned char*>(p0_answer), p0_len);
  proc.loadXZTables(xtable, ztable);
  proc.loadLookupTable(lut);
  libfreenect2::DepthPacket pkt{};
  pkt.buffer = const_cast<unsigned char*>(raw);
  pkt.buffer_length = raw_len;
  proc.process(pkt);
  return cap.got_depth;
}

}  // namespace kinect2_oracle
