add_library(fw_board STATIC sim_board.cpp)
target_link_libraries(fw_board PUBLIC fw_base rt_pipeline rt_exec fw_log drivers_sim drivers_posix rt_health drivers_linux rt_physics fw_record render fw_io drivers_usb_tof drivers_uvc_depth drivers_v4l2 rt_face)
