# Linux drivers behind hal::Watchdog (/dev/watchdog), hal::GpioLine (libgpiod 1.6, C API) and
# hal::ServiceManager (systemd's sd_notify).
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
add_library(drivers_linux STATIC errno_status.cpp linux_watchdog.cpp gpiod_line.cpp systemd_notifier.cpp)
target_link_libraries(drivers_linux PUBLIC hal fw_base PRIVATE PkgConfig::GPIOD PkgConfig::SYSTEMD)
