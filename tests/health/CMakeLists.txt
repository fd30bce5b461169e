# Health supervision tests: the supervisor on a fake clock (test_health), systemd notifications against a
# socket the test binds (test_health_notify), and the Linux watchdog and GPIO drivers against devices
# emulated with umockdev (test_health_devices).
backreach_test(test_health SOURCES test_supervisor.cpp LIBS rt_health test_alloc_counter_process)
find_package(Threads REQUIRED)
target_link_libraries(test_health PRIVATE Threads::Threads)

backreach_test(test_health_notify SOURCES test_notify.cpp LIBS rt_health drivers_linux test_alloc_counter_process)

# Device emulation with umockdev. Debian 12 ships the unversioned libumockdev.so only in libumockdev-dev,
# installed for one architecture at a time: accept the runtime soname too.
pkg_check_modules(HEALTH_GOBJECT IMPORTED_TARGET gobject-2.0 glib-2.0)
find_path(HEALTH_UMOCKDEV_INCLUDE umockdev.h PATH_SUFFIXES umockdev-1.0)
find_library(HEALTH_UMOCKDEV_LIB NAMES umockdev libumockdev.so.0)
if(HEALTH_GOBJECT_FOUND AND HEALTH_UMOCKDEV_INCLUDE AND HEALTH_UMOCKDEV_LIB)
  add_executable(test_health_devices test_devices.cpp)
  target_include_directories(test_health_devices SYSTEM PRIVATE ${HEALTH_UMOCKDEV_INCLUDE})
  target_link_libraries(test_health_devices PRIVATE rt_health drivers_linux ${HEALTH_UMOCKDEV_LIB}
                        PkgConfig::HEALTH_GOBJECT GTest::gtest GTest::gtest_main fw_flags)
  # The preload must be in the process from its start. On the host each test gets what umockdev-wrapper
  # sets (LD_PRELOAD=libumockdev-preload.so.0). Under qemu, qemu's -E puts the arm64 build of the preload
  # (toolchains/install-deps.sh) into the guest's environment only, for the discovery and every test.
  set(health_env "")
  if(CMAKE_CROSSCOMPILING)
    find_file(HEALTH_UMOCKDEV_PRELOAD libumockdev-preload.so.0
              PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE} /usr/local/lib/${CMAKE_LIBRARY_ARCHITECTURE}
              NO_DEFAULT_PATH NO_CMAKE_FIND_ROOT_PATH)
    if(HEALTH_UMOCKDEV_PRELOAD)
      set_target_properties(test_health_devices PROPERTIES CROSSCOMPILING_EMULATOR
                            "${CMAKE_CROSSCOMPILING_EMULATOR};-E;LD_PRELOAD=${HEALTH_UMOCKDEV_PRELOAD}")
    else()
      message(STATUS "health: no arm64 libumockdev-preload.so.0; the emulated-device tests will SKIP")
    endif()
  else()
    set(health_env ENVIRONMENT "LD_PRELOAD=libumockdev-preload.so.0")
  endif()
  gtest_discover_tests(test_health_devices DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
                       PROPERTIES TIMEOUT 300 LABELS unit ${health_env})
else()
  message(STATUS "health: libumockdev/GLib not found; the emulated-device tests are not built")
endif()

# The health stage's cost (Google Benchmark).
if(BACKREACH_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_health bench_health.cpp)
  target_link_libraries(bench_health PRIVATE rt_health benchmark::benchmark fw_flags)
endif()
