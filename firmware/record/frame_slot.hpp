// FrameSlot and copyFrame: a ToF frame as the recorder and the black box take it over from the I/O side,
// one slot of their fw::SlotRing.
#pragma once

#include <cstdint>

#include "hal/tof_frame.hpp"

namespace fw::rec {

//! A frame as the feeding side handed it over: its planes, which of them it had, and when it arrived.
struct FrameSlot {
  hal::TofFrame frame;
  uint8_t planes = 0;
  int64_t t_receive_ns = 0;
};

//! Copies the view's planes (width * height entries each) into `slot`. False for a view the recording
//! cannot hold (no x/y/z, no pixels, more pixels than the slot's frame was reserved for). Bounded: at most
//! one frame's bytes.
bool copyFrame(const hal::TofFrameView& f, int64_t t_receive_ns, FrameSlot& slot);

}  // namespace fw::rec
