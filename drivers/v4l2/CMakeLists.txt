# hal::VideoCamera over V4L2 (the kiosk's webcam). Linux headers only; no libv4l2.
add_library(drivers_v4l2 STATIC v4l2_io.cpp v4l2_modes.cpp v4l2_camera.cpp)
target_link_libraries(drivers_v4l2 PUBLIC hal fw_base)
