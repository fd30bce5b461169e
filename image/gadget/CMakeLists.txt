# The virtual kiosk's USB ToF module: a FunctionFS gadget program run in the guest (image/guest/tof-gadget.sh),
# not part of the firmware's package.
find_package(Threads REQUIRED)
add_executable(backreach-tof-gadget tof_gadget.cpp)
target_link_libraries(backreach-tof-gadget PRIVATE drivers_usb_tof_core drivers_sim fw_flags Threads::Threads)
# The virtual kiosk's UVC depth camera: a gadgetfs program run in the guest (image/guest/uvc-gadget.sh), so that
# the guest's uvcvideo makes the V4L2 node the UVC depth driver opens. Not part of the package either.
add_executable(backreach-uvc-gadget uvc_gadget.cpp)
target_link_libraries(backreach-uvc-gadget PRIVATE fw_flags Threads::Threads)
