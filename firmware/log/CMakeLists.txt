pkg_check_modules(BR_LOG_SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
add_library(fw_log STATIC miss_log.cpp miss_log_writer.cpp log_review.cpp html_report.cpp)
target_link_libraries(fw_log PUBLIC fw_base rt_exec ZLIB::ZLIB PkgConfig::BR_LOG_SYSTEMD)
# The firmware version the deadline log's identity records carry.
set(BACKREACH_FIRMWARE_VERSION "${PROJECT_VERSION}" CACHE STRING "Firmware version written into the deadline log")
set_property(SOURCE miss_log_writer.cpp APPEND PROPERTY COMPILE_DEFINITIONS BR_FIRMWARE_VERSION="${BACKREACH_FIRMWARE_VERSION}")
