# GoogleTest from Debian's source package (googletest), built with this project's compiler, so the same
# suite builds for the host and for arm64 (run there under qemu through CMAKE_CROSSCOMPILING_EMULATOR).
set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
add_subdirectory(/usr/src/googletest ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
include(GoogleTest)
include(Umockdev)  # backreach_umockdev_test(): the emulated-device tests

# The heap allocation counter of the zero-allocation tests (an OBJECT library: link it, once per test).
add_subdirectory(alloc_counter)

# backreach_test(<name> SOURCES ... LIBS ...): one gtest binary, its tests discovered at test time.
function(backreach_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main fw_flags)
  # Test code itself may use gtest's macros freely, but stays free of exceptions like the firmware.
  target_compile_definitions(${name} PRIVATE BACKREACH_DATA_DIR="${BACKREACH_DATA_DIR}")
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
                       PROPERTIES TIMEOUT 600 LABELS unit)
endfunction()

backreach_test(test_base SOURCES test_base.cpp LIBS fw_base)
backreach_test(test_io SOURCES test_io.cpp LIBS fw_io)
backreach_test(test_sim_tof SOURCES test_sim_tof.cpp LIBS drivers_sim drivers_posix test_alloc_counter)
backreach_test(test_knn SOURCES test_knn.cpp LIBS rt_pipeline fw_io)
backreach_test(test_clusterer SOURCES test_clusterer.cpp LIBS rt_pipeline)
backreach_test(test_pixel_stage SOURCES test_pixel_stage.cpp LIBS rt_pipeline)
backreach_test(test_hand_tracker SOURCES test_hand_tracker.cpp LIBS rt_pipeline)
backreach_test(test_pipeline SOURCES test_pipeline.cpp LIBS rt_pipeline fw_io drivers_sim drivers_posix)
# detect at full resolution on a PCL-sized cloud against PCL's outlier removal (runs the tool).
backreach_test(test_detect_pcl SOURCES test_detect_pcl.cpp LIBS fw_io)
string(REPLACE ";" " " BACKREACH_EMULATOR_CMD "${CMAKE_CROSSCOMPILING_EMULATOR}")
target_compile_definitions(test_detect_pcl PRIVATE BACKREACH_CLI="$<TARGET_FILE:backreach>"
                                                   BACKREACH_EMULATOR="${BACKREACH_EMULATOR_CMD}")
add_dependencies(test_detect_pcl backreach)
# The worker pool of the search and the statistics: bit-identical results (and physics) for 1-3 workers,
# no allocation, stalls.
backreach_test(test_workers SOURCES test_workers.cpp LIBS rt_pipeline rt_physics fw_io drivers_sim drivers_posix
               test_alloc_counter)
# The adaptive point budget's controller on injected measurements (no clock: the same under emulation).
backreach_test(test_point_budget SOURCES test_point_budget.cpp LIBS rt_pipeline)
backreach_test(test_alloc SOURCES test_alloc.cpp LIBS rt_pipeline drivers_sim drivers_posix test_alloc_counter)
if(CMAKE_CROSSCOMPILING)
  target_compile_definitions(test_alloc PRIVATE BACKREACH_EMULATED)  # a sampled frame span under qemu (see the test)
endif()

# Each component's tests in their own folder, named like the source (tests/drivers/v4l2 tests drivers/v4l2).
add_subdirectory(physics)
add_subdirectory(render)
add_subdirectory(usb_tof)
add_subdirectory(uvc_depth)
add_subdirectory(kinect2)
add_subdirectory(face)
add_subdirectory(exec)
add_subdirectory(health)
add_subdirectory(drivers/v4l2)
add_subdirectory(drivers/linux)
add_subdirectory(firmware/boards)
add_subdirectory(firmware/log)
add_subdirectory(firmware/app)
add_subdirectory(firmware/cli)  # the command-line tool end to end
add_subdirectory(record)
add_subdirectory(calib)
add_subdirectory(config)  # the configuration file (firmware/config)
add_subdirectory(fuzz)    # the fuzz targets' corpora as regression tests (and, with BACKREACH_FUZZ, libFuzzer)

# The layer rules on every #include of the firmware (tests/layers): the tree, and a copy with injected breaks.
add_test(NAME layers COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layers/layers_test.sh ${CMAKE_SOURCE_DIR})
set_tests_properties(layers PROPERTIES TIMEOUT 60 LABELS unit)


# Benchmarks (Google Benchmark; nanoflann is a benchmark-only dependency, the reference k-d tree).
if(BACKREACH_BENCHMARKS)
  find_package(benchmark REQUIRED)
  find_path(NANOFLANN_INCLUDE nanoflann.hpp REQUIRED)
  add_executable(bench_detect bench/bench_detect.cpp)
  target_include_directories(bench_detect SYSTEM PRIVATE ${NANOFLANN_INCLUDE})
  target_link_libraries(bench_detect PRIVATE rt_pipeline drivers_sim drivers_posix benchmark::benchmark fw_flags)
  # nanoflann (the reference only) throws on allocation failure: the benchmark, not firmware, allows it.
  set_target_properties(bench_detect PROPERTIES BACKREACH_HOST_EXCEPTIONS ON)
endif()
