# Kinect v2 driver: the data formats and the depth decoder against a forward model of the sensor (ground
# truth) and against the reference's CPU decoder (compiled from the shared reference sources when present).
add_library(kinect2_test_scene STATIC kinect2_scene.cpp)
target_link_libraries(kinect2_test_scene PUBLIC drivers_kinect2_core fw_flags)
# The simulated kiosk's scene (drivers/sim) seen by the Kinect, for the kiosk's run on the emulated sensor.
add_library(kinect2_kiosk_scene STATIC kinect2_kiosk_scene.cpp)
target_link_libraries(kinect2_kiosk_scene PUBLIC kinect2_test_scene drivers_sim drivers_posix fw_flags)

set(BACKREACH_REFERENCE_DIR "${CMAKE_SOURCE_DIR}/../shared/reference" CACHE PATH "Third-party reference sources")
set(_lf2 ${BACKREACH_REFERENCE_DIR}/libfreenect2)
if(EXISTS ${_lf2}/src/cpu_depth_packet_processor.cpp AND EXISTS ${_lf2}/include/libfreenect2/config.h.in)
  # The reference's generated headers, for a CPU-only build with the standard library's threads.
  set(_gen ${CMAKE_CURRENT_BINARY_DIR}/lf2_gen/libfreenect2)
  file(WRITE ${_gen}/export.h "#pragma once\n#define LIBFREENECT2_EXPORT\n")
  file(WRITE ${_gen}/config.h "#pragma once\n#define LIBFREENECT2_VERSION \"ref\"\n#define LIBFREENECT2_API_VERSION 0\n#define LIBFREENECT2_PACK(D) D __attribute__((__packed__))\n#include <libfreenect2/export.h>\n#define LIBFREENECT2_API LIBFREENECT2_EXPORT\n#define LIBFREENECT2_THREADING_STDLIB\n#define LIBFREENECT2_WITH_CXX11_SUPPORT\n")
  add_library(kinect2_reference_oracle STATIC ${_lf2}/src/cpu_depth_packet_processor.cpp
              ${_lf2}/src/depth_packet_processor.cpp ${_lf2}/src/allocator.cpp ${_lf2}/src/logging.cpp ${_lf2}/src/frame_listener_impl.cpp
              reference_oracle.cpp)
  target_include_directories(kinect2_reference_oracle SYSTEM PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/lf2_gen
                             ${_lf2}/include ${_lf2}/include/internal)
  target_include_directories(kinect2_reference_oracle PRIVATE ${CMAKE_SOURCE_DIR})
  target_compile_options(kinect2_reference_oracle PRIVATE -w ${BACKREACH_FP_FLAGS})
  # The reference is the oracle, not under test: its own sources are built without the sanitizers in the
  # sanitizer run (its Mat's default constructor leaves the owns-buffer flag unset, with a null buffer, so
  # its first deallocate() reads an indeterminate bool: UndefinedBehaviorSanitizer stops there; harmless,
  # since the buffer is null). Our side of the oracle (reference_oracle.cpp) stays instrumented.
  set_source_files_properties(${_lf2}/src/cpu_depth_packet_processor.cpp ${_lf2}/src/depth_packet_processor.cpp
                              ${_lf2}/src/allocator.cpp ${_lf2}/src/logging.cpp ${_lf2}/src/frame_listener_impl.cpp
                              PROPERTIES COMPILE_OPTIONS "-fno-sanitize=all")
  find_package(Threads REQUIRED)
  target_link_libraries(kinect2_reference_oracle PUBLIC Threads::Threads)
else()
  message(STATUS "kinect2: reference sources not found under ${_lf2}; the oracle test will skip")
  add_library(kinect2_reference_oracle STATIC reference_absent.cpp)
  target_include_directories(kinect2_reference_oracle PRIVATE ${CMAKE_SOURCE_DIR})
endif()

backreach_test(test_kinect2_decoder SOURCES test_kinect2_decoder.cpp
               LIBS drivers_kinect2_core kinect2_test_scene kinect2_reference_oracle test_alloc_counter)
backreach_test(test_kinect2_assembler SOURCES test_kinect2_assembler.cpp LIBS drivers_kinect2_core test_alloc_counter)

if(BACKREACH_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_kinect2 bench_kinect2.cpp)
  target_link_libraries(bench_kinect2 PRIVATE drivers_kinect2_core kinect2_test_scene benchmark::benchmark fw_flags)
endif()
backreach_test(test_kinect2_commands SOURCES test_kinect2_commands.cpp LIBS drivers_kinect2_core kinect2_test_scene)
backreach_test(test_kinect2_stream SOURCES test_kinect2_stream.cpp
               LIBS drivers_kinect2_core kinect2_test_scene test_alloc_counter)

# The driver with the real libusb against the emulated sensor under umockdev (commands, isochronous stream,
# faults; cmake/Umockdev.cmake), each executable one ctest entry (the emulated bus is set up once a process).
set(_cli ${CMAKE_SOURCE_DIR}/firmware/cli)
backreach_umockdev_test(test_kinect2_emulated SOURCES test_kinect2_emulated.cpp kinect2_emulator.cpp ../usbfs_emulator.cpp
                        LIBS drivers_kinect2 kinect2_test_scene drivers_posix rt_health test_alloc_counter_process
                        TIMEOUT 300 ONE_ENTRY kinect2_emulated LABELS unit usb SKIP_REGEX KINECT2_EMULATION_UNAVAILABLE)
# `backreach tof --driver kinect2` against the emulated sensor, in-process (the command's sources compiled in).
backreach_umockdev_test(test_kinect2_cli
                        SOURCES test_kinect2_cli.cpp kinect2_emulator.cpp ../usbfs_emulator.cpp ${_cli}/cmd_tof.cpp ${_cli}/options.cpp ${_cli}/report.cpp
                        ${_cli}/pacing.cpp ${_cli}/camera_counters.cpp
                        LIBS drivers_kinect2 drivers_usb_tof drivers_uvc_depth drivers_sim drivers_posix rt_pipeline kinect2_test_scene
                        TIMEOUT 300 ONE_ENTRY kinect2_cli LABELS cli usb SKIP_REGEX KINECT2_EMULATION_UNAVAILABLE)
# `backreach run --board kiosk` (tof.driver = "kinect2") against the emulated sensor, then --record / replay.
backreach_umockdev_test(test_run_kinect2_kiosk SOURCES test_run_kinect2_kiosk.cpp kinect2_emulator.cpp ../usbfs_emulator.cpp
                        LIBS backreach_cli kinect2_kiosk_scene
                        TIMEOUT 300 ONE_ENTRY kinect2_run_kiosk LABELS cli usb SKIP_REGEX KINECT2_EMULATION_UNAVAILABLE)
# The package's udev rules name each product id the driver enumerates.
backreach_test(test_kinect2_udev_rules SOURCES test_kinect2_udev_rules.cpp LIBS drivers_kinect2)
target_compile_definitions(test_kinect2_udev_rules PRIVATE BACKREACH_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
