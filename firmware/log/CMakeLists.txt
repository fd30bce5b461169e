pkg_check_modules(BR_LOG_SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
add_library(fw_log STATIC miss_log.cpp miss_log_writer.cpp log_review.cpp)
target_link_libraries(fw_log PUBLIC fw_base rt_exec ZLIB::ZLIB PkgConfig::BR_LOG_SYSTEMD)
