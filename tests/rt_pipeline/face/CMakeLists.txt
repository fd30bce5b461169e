# Face detection, tracking and head position (the V4L2 webcam driver: tests/drivers/v4l2).
backreach_test(test_face_detect SOURCES test_face_detect.cpp LIBS rt_face fw_io)
backreach_test(test_face_track SOURCES test_face_track.cpp LIBS rt_face fw_io drivers_sim drivers_posix test_alloc_counter)
if(CMAKE_CROSSCOMPILING)
  # Under qemu: the slowest cascade's accuracy run is left to the host build, and the still-face run is
  # shorter (the tests say so).
  target_compile_definitions(test_face_detect PRIVATE BACKREACH_EMULATED)
  target_compile_definitions(test_face_track PRIVATE BACKREACH_EMULATED)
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
