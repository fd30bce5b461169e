# The Kinect v2 driver: its data formats and the depth decoder (no USB library).
add_library(drivers_kinect2_core STATIC kinect2_format.cpp depth_decoder.cpp)
target_link_libraries(drivers_kinect2_core PUBLIC hal fw_base)
