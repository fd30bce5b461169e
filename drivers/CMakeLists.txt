add_library(drivers_posix STATIC posix/posix_clock.cpp)
target_link_libraries(drivers_posix PUBLIC hal fw_base)

add_subdirectory(sim)

# Device drivers behind the HAL, each in its own folder.
add_subdirectory(libusb)
add_subdirectory(usb_tof)
add_subdirectory(v4l2)
add_subdirectory(uvc_depth)
add_subdirectory(kinect2)
add_subdirectory(linux)
