add_library(drivers_posix STATIC posix/posix_clock.cpp)
target_link_libraries(drivers_posix PUBLIC hal fw_base)

add_subdirectory(sim)

# Device drivers behind the HAL, each in its own folder (built when present).
foreach(area libusb usb_tof v4l2 uvc_depth kinect2 linux)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt AND NOT area IN_LIST BACKREACH_SKIP_AREAS)
    add_subdirectory(${area})
  endif()
endforeach()
