# The kiosk application: the frame path, threads and supervision against the HAL (no driver here).
add_library(fw_app STATIC kiosk_app.cpp)
target_link_libraries(fw_app PUBLIC fw_flags fw_base hal rt_pipeline rt_exec fw_log rt_health rt_physics fw_record render fw_io rt_face)
