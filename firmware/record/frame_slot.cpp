#include "firmware/record/frame_slot.hpp"

#include <cstring>

#include "firmware/record/codec.hpp"

namespace fw::rec {

bool copyFrame(const hal::TofFrameView& f, int64_t t_receive_ns, FrameSlot& slot) {
  const uint32_t pixels = uint32_t{f.width} * f.height;
  const uint8_t planes = planesOf(f);
  if (pixels == 0 || pixels > slot.frame.capacity() || !planeMaskValid(planes)) return false;
  hal::TofFrame& d = slot.frame;
  d.width = f.width;
  d.height = f.height;
  d.seq = f.seq;
  d.t_capture_ns = f.t_capture_ns;
  d.intrinsics = f.intrinsics;
  d.has_amplitude = f.amplitude != nullptr;
  d.has_grey = f.grey != nullptr;
  d.has_depth = f.depth != nullptr;
  d.depth_unit_mm = f.depth_unit_mm;
  d.amplitude_bits = f.amplitude_bits;
  slot.planes = planes;
  slot.t_receive_ns = t_receive_ns;
  if (f.amplitude) std::memcpy(d.amplitude.data(), f.amplitude, pixels * sizeof(uint16_t));
  if (f.grey) std::memcpy(d.grey.data(), f.grey, pixels * sizeof(uint16_t));
  if (f.depth) {
    // A native frame: the depth counts are what is recorded; the float planes are not copied (the slot's
    // x, y, z, distance are not read for it).
    std::memcpy(d.depth.data(), f.depth, pixels * sizeof(uint16_t));
    return true;
  }
  std::memcpy(d.x.data(), f.x, pixels * sizeof(float));
  std::memcpy(d.y.data(), f.y, pixels * sizeof(float));
  std::memcpy(d.z.data(), f.z, pixels * sizeof(float));
  if (f.distance_m) std::memcpy(d.distance_m.data(), f.distance_m, pixels * sizeof(float));
  return true;
}

}  // namespace fw::rec
