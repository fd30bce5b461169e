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

# Each component's tests in the folder named like its source: tests/<path> tests <path>/ (tests/README.md).
add_subdirectory(firmware/base)
add_subdirectory(firmware/io)
add_subdirectory(drivers/sim)
add_subdirectory(rt_pipeline)  # the pipeline's core
add_subdirectory(rt_pipeline/physics)
add_subdirectory(render)
add_subdirectory(drivers/usb_tof)
add_subdirectory(drivers/uvc_depth)
add_subdirectory(drivers/kinect2)
add_subdirectory(rt_pipeline/face)
add_subdirectory(rt_pipeline/exec)
add_subdirectory(toolchains)  # the soak script (toolchains/soak.sh), short
add_subdirectory(rt_pipeline/health)
add_subdirectory(drivers/v4l2)
add_subdirectory(drivers/linux)
add_subdirectory(firmware/boards)
add_subdirectory(firmware/log)
add_subdirectory(firmware/app)
add_subdirectory(firmware/cli)  # the command-line tool end to end
add_subdirectory(firmware/record)
add_subdirectory(firmware/calib)
add_subdirectory(firmware/config)  # the configuration file
add_subdirectory(fuzz)    # the fuzz targets' corpora as regression tests (and, with BACKREACH_FUZZ, libFuzzer)

# The layer rules on every #include of the firmware (tests/layers): the tree, and a copy with injected breaks.
add_test(NAME layers COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layers/layers_test.sh ${CMAKE_SOURCE_DIR})
set_tests_properties(layers PROPERTIES TIMEOUT 60 LABELS unit)

# The layout of the C++ sources (clang-format 14, .clang-format) but the listed remainder (tests/format);
# skipped without clang-format-14 or git.
add_test(NAME format COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/format/format_test.sh ${CMAKE_SOURCE_DIR})
set_tests_properties(format PROPERTIES TIMEOUT 120 LABELS unit SKIP_RETURN_CODE 77)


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
