# Health supervision: heartbeats, the per-frame supervisor check and the watchdog kicks (HAL outputs only;
# drivers/linux has the Linux implementations).
add_library(rt_health STATIC supervisor.cpp)
target_link_libraries(rt_health PUBLIC hal fw_base)
