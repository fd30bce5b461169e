# The Kinect v2 driver: its data formats, the isochronous frame assembler and the depth decoder (no USB library).
add_library(drivers_kinect2_core STATIC kinect2_format.cpp depth_decoder.cpp iso_assembler.cpp command_channel.cpp depth_stream.cpp)
target_link_libraries(drivers_kinect2_core PUBLIC hal fw_base)
