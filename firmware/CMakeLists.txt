add_library(fw_base STATIC base/status.cpp base/build_info.cpp base/error_text.cpp)
target_link_libraries(fw_base PUBLIC fw_flags)
# The build's identity, carried by recordings (firmware/record/FORMAT.md, BILD): only this file sees it.
set_source_files_properties(base/build_info.cpp PROPERTIES COMPILE_DEFINITIONS
  "BACKREACH_VERSION=\"${PROJECT_VERSION}\";BACKREACH_ARCH=\"${CMAKE_SYSTEM_PROCESSOR}\";BACKREACH_FP_RULES=\"${BACKREACH_FP_RULES}\"")

add_subdirectory(io)
# Firmware services in their own folders.
add_subdirectory(log)
add_subdirectory(record)
add_subdirectory(app)     # fw_app: the kiosk application (HAL only)
add_subdirectory(boards)  # fw_boards: the sim and kiosk boards
add_subdirectory(config)  # fw_config: the TOML configuration file
add_subdirectory(calib)   # fw_calib: the installer's ToF camera calibration
add_subdirectory(cli)
add_subdirectory(dist)
