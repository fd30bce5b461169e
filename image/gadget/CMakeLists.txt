# The virtual kiosk's USB ToF module: a FunctionFS gadget program run in the guest (image/guest/tof-gadget.sh),
# not part of the firmware's package.
find_package(Threads REQUIRED)
add_executable(backreach-tof-gadget tof_gadget.cpp)
target_link_libraries(backreach-tof-gadget PRIVATE drivers_usb_tof_core drivers_sim fw_flags Threads::Threads)
