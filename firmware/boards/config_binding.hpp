// A loaded configuration file (fw::config::LoadedConfig: plain values) as the boards' configuration, and
// back. The configuration library knows no board, driver or renderer type; this is where its settings meet
// them (tests/firmware/boards/test_config_binding.cpp checks that the defaults agree field by field).
#pragma once

#include "firmware/boards/board_config.hpp"
#include "firmware/config/config_file.hpp"

namespace boards {

//! The ToF camera a board name ("sim" | "kiosk") and a kiosk's tof.driver ("usb" | "uvc" | "kinect2") name.
BoardConfig::Tof tofOf(const char* board_name, const char* tof_driver);

//! The board configuration `c` describes. Its path fields point into `c`'s buffers (null for ""), so `c`
//! must outlive it and stay where it is; the Kinect v2 is picked by camera.serial, as the USB module is.
BoardConfig boardConfigOf(const fw::config::LoadedConfig& c);

//! The file's settings a board configuration holds (the reverse of boardConfigOf for every key of the
//! schema that is not a path, a board name or a driver name).
fw::config::BoardSettings settingsOf(const BoardConfig& b);

}  // namespace boards
