# The boards: each owns its drivers and hands the application (firmware/app) a struct of HAL references.
add_library(fw_boards STATIC board_common.cpp sim.cpp kiosk.cpp system.cpp config_binding.cpp start_calibration.cpp)
target_link_libraries(fw_boards PUBLIC fw_app fw_config fw_calib drivers_sim drivers_posix drivers_linux render drivers_usb_tof drivers_kinect2 drivers_uvc_depth drivers_v4l2 rt_exec)
