add_library(backreach_cli STATIC options.cpp report.cpp pacing.cpp cmd_detect.cpp cmd_sim.cpp cmd_run.cpp cmd_log.cpp)
target_link_libraries(backreach_cli PUBLIC fw_flags fw_base rt_pipeline fw_io drivers_sim drivers_posix fw_boards fw_log)
target_link_libraries(backreach_cli PUBLIC rt_physics)
target_sources(backreach_cli PRIVATE cmd_render.cpp)
target_link_libraries(backreach_cli PUBLIC render)

target_sources(backreach_cli PRIVATE cmd_record.cpp cmd_replay.cpp)
target_link_libraries(backreach_cli PUBLIC fw_record)

target_sources(backreach_cli PRIVATE cmd_face.cpp)
target_link_libraries(backreach_cli PUBLIC rt_face)

target_sources(backreach_cli PRIVATE cmd_tof.cpp camera_counters.cpp)
target_link_libraries(backreach_cli PUBLIC drivers_usb_tof drivers_uvc_depth drivers_kinect2)

target_sources(backreach_cli PRIVATE cmd_config.cpp)
target_link_libraries(backreach_cli PUBLIC fw_config)

add_executable(backreach main.cpp)
target_link_libraries(backreach PRIVATE backreach_cli)

target_sources(backreach_cli PRIVATE calibration_output.cpp cmd_calibrate.cpp cmd_calibrate_webcam.cpp)
target_link_libraries(backreach_cli PUBLIC fw_calib)
