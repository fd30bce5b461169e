# The virtual kiosk's USB ToF module: a FunctionFS gadget program run in the guest (image/guest/tof-gadget.sh),
# not part of the firmware's package.
find_package(Threads REQUIRED)
add_executable(backreach-tof-gadget tof_gadget.cpp)
target_link_libraries(backreach-tof-gadget PRIVATE drivers_usb_tof_core drivers_sim fw_flags Threads::Threads)
# The virtual kiosk's UVC depth camera: a USB/IP device program run in the guest (image/guest/uvc-camera.sh), so
# that the guest's uvcvideo makes the V4L2 node the UVC depth driver opens. Not part of the package either.
add_executable(backreach-uvc-camera uvc_camera.cpp)
target_link_libraries(backreach-uvc-camera PRIVATE fw_flags)
