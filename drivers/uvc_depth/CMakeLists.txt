# UVC depth cameras (Z16 over V4L2): Linux headers only, the webcam driver's V4L2 seam and mode listing.
find_package(Threads REQUIRED)
add_library(drivers_uvc_depth STATIC uvc_sysfs.cpp uvc_depth_camera.cpp)
target_link_libraries(drivers_uvc_depth PUBLIC drivers_v4l2 hal fw_base Threads::Threads)
