# The Kinect v2 driver: its data formats, the isochronous frame assembler and the depth decoder (no USB library).
add_library(drivers_kinect2_core STATIC kinect2_format.cpp depth_decoder.cpp iso_assembler.cpp command_channel.cpp depth_stream.cpp
            usb3_link.cpp)
target_link_libraries(drivers_kinect2_core PUBLIC hal fw_base)

# The libusb transport and the hal::TofCamera on top.
pkg_check_modules(KINECT2_LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
find_package(Threads REQUIRED)
add_library(drivers_kinect2 STATIC kinect2_camera.cpp)
target_link_libraries(drivers_kinect2 PUBLIC drivers_kinect2_core drivers_libusb PkgConfig::KINECT2_LIBUSB Threads::Threads)
