// The UVC camera tests' real frames and camera: a 200x200 window of a real SR305 depth frame (the data
// set's sr305-hands recording, hand and body) in whole millimetres (the PGM's) and as the 1/8 mm Z16 counts
// on the wire, with the window's intrinsics; and an emulated SR305 that streams such frames in real time.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "firmware/io/depth_image.hpp"
#include "hal/tof_frame.hpp"
#include "tests/drivers/uvc_depth/fake_uvc.hpp"

namespace uvctest {

inline constexpr uint32_t kWindowU0 = 220, kWindowV0 = 140, kWindowSize = 200;  //!< in the 640x480 frame

struct Sr305Window {
  fw::io::Image16 mm;         //!< kWindowSize x kWindowSize, millimetres
  std::vector<uint16_t> z16;  //!< the same pixels in 1/8 mm counts
  hal::TofIntrinsics k{};     //!< the SR305's, moved to the window
};

//! Reads the window of the recording's frame `name` (e.g. "110.pgm"). False, with why ("no PATH: the
//! reader's message"), when the file cannot be read.
inline bool readSr305Window(const char* name, Sr305Window* w, std::string* why) {
  const std::string path = std::string(BACKREACH_DATA_DIR) + "/sr305-hands/20210326-230536/" + name;
  fw::io::Image16 img;
  fw::ErrorText err;
  if (fw::io::readDepthImage(path.c_str(), &img, &err) != fw::Status::Ok) {
    *why = "no " + path + ": " + err.text;
    return false;
  }
  w->mm.width = w->mm.height = kWindowSize;
  w->mm.pixels.assign(size_t{kWindowSize} * kWindowSize, 0);
  w->z16.assign(size_t{kWindowSize} * kWindowSize, 0);
  for (uint32_t v = 0; v < kWindowSize; ++v)
    for (uint32_t u = 0; u < kWindowSize; ++u) {
      const uint16_t mm = img.pixels[size_t{v + kWindowV0} * img.width + u + kWindowU0];
      w->mm.pixels[size_t{v} * kWindowSize + u] = mm;
      w->z16[size_t{v} * kWindowSize + u] = static_cast<uint16_t>(mm * 8);
    }
  w->k = {476.007f, 476.007f, 313.683f - float(kWindowU0), 242.755f - float(kWindowV0)};
  return true;
}

//! An emulated SR305 streaming `fake.depth_frames` in real time: its modes are the SR305's (add to them
//! before start), depth and infrared at /dev/video0 and /dev/video1, and the I/O the driver is given.
struct RealTimeSr305 {
  FakeUvcCamera fake;
  EmulatedUvc emu;
  std::unique_ptr<UvcTestIo> io;

  RealTimeSr305() {
    sr305Modes(fake);
    fake.real_time = true;
  }
  //! Sets the testbed up and plugs the camera in as `serial` at USB port `port`. False, with why, when
  //! umockdev cannot.
  bool start(const char* serial, const char* port, std::string* why) {
    if (!emu.setUp(fake, why)) return false;
    const int roles[kSlots] = {0, 1, -1, -1};
    emu.plug(0x8086, 0x0b48, serial, port, roles);
    io = std::make_unique<UvcTestIo>(fake);
    return true;
  }
};

}  // namespace uvctest
