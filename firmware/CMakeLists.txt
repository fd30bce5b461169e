add_library(fw_base STATIC base/status.cpp)
target_link_libraries(fw_base PUBLIC fw_flags)

add_subdirectory(io)
add_subdirectory(cli)
