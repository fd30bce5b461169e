# The libusb seam the libusb drivers share (usb_tof, kinect2): bounded event handling, hotplug arrivals.
pkg_check_modules(DRV_LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
add_library(drivers_libusb STATIC libusb_events.cpp libusb_hotplug.cpp)
target_link_libraries(drivers_libusb PUBLIC fw_flags PkgConfig::DRV_LIBUSB)
