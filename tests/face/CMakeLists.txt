# Face detection, tracking and head position; the V4L2 webcam driver.
backreach_test(test_face_detect SOURCES test_face_detect.cpp LIBS rt_face fw_io)
backreach_test(test_face_track SOURCES test_face_track.cpp LIBS rt_face fw_io drivers_sim drivers_posix test_alloc_counter)
if(CMAKE_CROSSCOMPILING)
  # Under qemu: the slowest cascade's accuracy run is left to the host build, and the still-face run is
  # shorter (the tests say so).
  target_compile_definitions(test_face_detect PRIVATE BACKREACH_EMULATED)
  target_compile_definitions(test_face_track PRIVATE BACKREACH_EMULATED)
endif()

# The V4L2 driver against an emulated /dev/video0: umockdev's library in the test, its preload library
# around the test process (LD_PRELOAD; under qemu the static emulator ignores it and the arm64 guest's
# loader applies it). Debian's umockdev package (the preload library) is not multi-arch: for the arm64
# build toolchains/install-deps.sh unpacks umockdev:arm64's preload library into /usr/lib/aarch64-linux-gnu.
find_path(V4L2TEST_UMOCKDEV_INCLUDE umockdev.h PATH_SUFFIXES umockdev-1.0)
find_library(V4L2TEST_UMOCKDEV_LIBRARY NAMES umockdev libumockdev.so.0
             PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE} NO_DEFAULT_PATH)
find_file(V4L2TEST_UMOCKDEV_PRELOAD NAMES libumockdev-preload.so.0
          PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE} /usr/local/lib/${CMAKE_LIBRARY_ARCHITECTURE} NO_DEFAULT_PATH)
pkg_check_modules(GOBJECT IMPORTED_TARGET gobject-2.0)
if(V4L2TEST_UMOCKDEV_INCLUDE AND V4L2TEST_UMOCKDEV_LIBRARY AND GOBJECT_FOUND)
  add_executable(test_v4l2 test_v4l2.cpp)
  target_include_directories(test_v4l2 SYSTEM PRIVATE ${V4L2TEST_UMOCKDEV_INCLUDE})
  target_link_libraries(test_v4l2 PRIVATE drivers_v4l2 drivers_posix ${V4L2TEST_UMOCKDEV_LIBRARY} PkgConfig::GOBJECT
                        GTest::gtest GTest::gtest_main fw_flags)
  if(V4L2TEST_UMOCKDEV_PRELOAD)
    set(_v4l2_env "LD_PRELOAD=${V4L2TEST_UMOCKDEV_PRELOAD}")
  else()
    set(_v4l2_env "BACKREACH_NO_V4L2TEST_UMOCKDEV_PRELOAD=1")  # the tests SKIP, saying why
  endif()
  gtest_discover_tests(test_v4l2 DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
                       PROPERTIES TIMEOUT 300 LABELS unit ENVIRONMENT "${_v4l2_env}")
  # The simulated board's webcam path (face thread, cam_io supervision, renderer) against the same
  # emulated webcam.
  add_executable(test_board_webcam test_board_webcam.cpp)
  target_include_directories(test_board_webcam SYSTEM PRIVATE ${V4L2TEST_UMOCKDEV_INCLUDE})
  target_compile_definitions(test_board_webcam PRIVATE BACKREACH_DATA_DIR="${BACKREACH_DATA_DIR}")
  target_link_libraries(test_board_webcam PRIVATE fw_boards drivers_v4l2 drivers_posix rt_face fw_io
                        ${V4L2TEST_UMOCKDEV_LIBRARY} PkgConfig::GOBJECT GTest::gtest GTest::gtest_main fw_flags)
  if(CMAKE_CROSSCOMPILING)
    target_compile_definitions(test_board_webcam PRIVATE BACKREACH_EMULATED)  # shorter runs, see the test
  endif()
  gtest_discover_tests(test_board_webcam DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
                       PROPERTIES TIMEOUT 300 LABELS unit ENVIRONMENT "${_v4l2_env}")
else()
  message(STATUS "test_v4l2: umockdev or gobject not found, the V4L2 driver tests are not built")
endif()

# Time per webcam frame, full-frame and tracking, 640x480 and 320x240 (Google Benchmark).
if(BACKREACH_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_face bench_face.cpp)
  target_compile_definitions(bench_face PRIVATE BACKREACH_DATA_DIR="${BACKREACH_DATA_DIR}")
  target_link_libraries(bench_face PRIVATE rt_face fw_io benchmark::benchmark fw_flags)
endif()

# backreach face end to end (through qemu for the arm64 build).
add_test(NAME face_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/face_cli_test.sh $<TARGET_FILE:backreach>
                               ${BACKREACH_DATA_DIR} ${CMAKE_CROSSCOMPILING_EMULATOR})
set_tests_properties(face_cli PROPERTIES TIMEOUT 600 LABELS cli)
