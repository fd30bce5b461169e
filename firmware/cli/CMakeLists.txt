add_library(backreach_cli STATIC options.cpp report.cpp cmd_detect.cpp cmd_sim.cpp)
target_link_libraries(backreach_cli PUBLIC fw_flags fw_base rt_pipeline fw_io drivers_sim drivers_posix)

add_executable(backreach main.cpp)
target_link_libraries(backreach PRIVATE backreach_cli)
