# The USB ToF module's driver: protocol, frame assembler and state machine (no USB library), and the
# libusb-1.0 link with the hal::TofCamera on top.
add_library(drivers_usb_tof_core STATIC tof_protocol.cpp frame_assembler.cpp tof_streamer.cpp)
target_link_libraries(drivers_usb_tof_core PUBLIC hal fw_base ZLIB::ZLIB)

pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
find_package(Threads REQUIRED)
add_library(drivers_usb_tof STATIC libusb_link.cpp usb_tof_camera.cpp)
target_link_libraries(drivers_usb_tof PUBLIC drivers_usb_tof_core drivers_libusb PkgConfig::LIBUSB Threads::Threads)
