# The UVC depth camera driver against an emulated camera under umockdev (as the webcam's tests: umockdev's
# library in the test, its preload library around the process; under qemu the arm64 guest's loader applies
# LD_PRELOAD). Without umockdev the tests are not built; without the preload library they SKIP.
find_path(UVCTEST_UMOCKDEV_INCLUDE umockdev.h PATH_SUFFIXES umockdev-1.0)
find_library(UVCTEST_UMOCKDEV_LIBRARY NAMES umockdev libumockdev.so.0
             PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE} NO_DEFAULT_PATH)
find_file(UVCTEST_UMOCKDEV_PRELOAD NAMES libumockdev-preload.so.0
          PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE} /usr/local/lib/${CMAKE_LIBRARY_ARCHITECTURE} NO_DEFAULT_PATH)
pkg_check_modules(UVCTEST_GOBJECT IMPORTED_TARGET gobject-2.0)
if(UVCTEST_UMOCKDEV_INCLUDE AND UVCTEST_UMOCKDEV_LIBRARY AND UVCTEST_GOBJECT_FOUND)
  if(UVCTEST_UMOCKDEV_PRELOAD)
    set(_uvc_env "LD_PRELOAD=${UVCTEST_UMOCKDEV_PRELOAD}")
  else()
    set(_uvc_env "BACKREACH_NO_UMOCKDEV_PRELOAD=1")  # the tests SKIP, saying why
  endif()
  add_executable(test_uvc_depth test_uvc_depth.cpp)
  target_include_directories(test_uvc_depth SYSTEM PRIVATE ${UVCTEST_UMOCKDEV_INCLUDE})
  target_compile_definitions(test_uvc_depth PRIVATE BACKREACH_DATA_DIR="${BACKREACH_DATA_DIR}")
  target_link_libraries(test_uvc_depth PRIVATE drivers_uvc_depth drivers_posix fw_io rt_pipeline test_alloc_counter ${UVCTEST_UMOCKDEV_LIBRARY}
                        PkgConfig::UVCTEST_GOBJECT GTest::gtest GTest::gtest_main fw_flags)
  gtest_discover_tests(test_uvc_depth DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
                       PROPERTIES TIMEOUT 120 LABELS unit ENVIRONMENT "${_uvc_env}")
  # The kiosk board with tof = Uvc against the emulated camera streaming in real time.
  add_executable(test_board_uvc test_board_uvc.cpp)
  target_include_directories(test_board_uvc SYSTEM PRIVATE ${UVCTEST_UMOCKDEV_INCLUDE})
  target_compile_definitions(test_board_uvc PRIVATE BACKREACH_DATA_DIR="${BACKREACH_DATA_DIR}")
  target_link_libraries(test_board_uvc PRIVATE fw_boards drivers_uvc_depth drivers_posix fw_io rt_pipeline
                        ${UVCTEST_UMOCKDEV_LIBRARY} PkgConfig::UVCTEST_GOBJECT GTest::gtest GTest::gtest_main fw_flags)
  gtest_discover_tests(test_board_uvc DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
                       PROPERTIES TIMEOUT 120 LABELS unit ENVIRONMENT "${_uvc_env}")
  # `backreach run --board kiosk` (tof.driver = "uvc") --record, then `backreach replay`: the same results.
  add_executable(test_run_uvc_record test_run_uvc_record.cpp)
  target_include_directories(test_run_uvc_record SYSTEM PRIVATE ${UVCTEST_UMOCKDEV_INCLUDE})
  target_compile_definitions(test_run_uvc_record PRIVATE BACKREACH_DATA_DIR="${BACKREACH_DATA_DIR}")
  target_link_libraries(test_run_uvc_record PRIVATE backreach_cli ${UVCTEST_UMOCKDEV_LIBRARY} PkgConfig::UVCTEST_GOBJECT
                        GTest::gtest GTest::gtest_main fw_flags)
  # The whole kiosk at 640x480 and 1280x720: minutes under qemu.
  gtest_discover_tests(test_run_uvc_record DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
                       PROPERTIES TIMEOUT 600 LABELS unit ENVIRONMENT "${_uvc_env}")
else()
  message(STATUS "test_uvc_depth: umockdev or gobject not found, the UVC depth driver tests are not built")
endif()
