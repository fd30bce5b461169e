add_library(drivers_posix STATIC posix/posix_clock.cpp)
target_link_libraries(drivers_posix PUBLIC hal fw_base)

add_subdirectory(sim)
