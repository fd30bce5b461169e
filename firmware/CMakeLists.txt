add_library(fw_base STATIC base/status.cpp)
target_link_libraries(fw_base PUBLIC fw_flags)

add_subdirectory(io)
# Firmware services in their own folders (built when present).
foreach(area log record)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt AND NOT area IN_LIST BACKREACH_SKIP_AREAS)
    add_subdirectory(${area})
  endif()
endforeach()
add_subdirectory(board)
add_subdirectory(config)  # fw_config: the TOML configuration file
add_subdirectory(cli)
add_subdirectory(dist)
