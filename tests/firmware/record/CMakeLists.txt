backreach_test(test_record SOURCES test_record.cpp LIBS fw_record drivers_sim drivers_posix)
target_compile_definitions(test_record PRIVATE BACKREACH_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
backreach_test(test_record_alloc SOURCES test_record_alloc.cpp LIBS fw_record drivers_sim drivers_posix test_alloc_counter)
if(BACKREACH_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_record bench_record.cpp)
  target_link_libraries(bench_record PRIVATE fw_record drivers_sim drivers_posix benchmark::benchmark fw_flags)
  target_compile_definitions(bench_record PRIVATE BACKREACH_DATA_DIR="${BACKREACH_DATA_DIR}")
endif()
# The record/replay commands end to end (through qemu for the arm64 build).
if(TARGET backreach)
  add_test(NAME record_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/record_cli_test.sh $<TARGET_FILE:backreach>
                                   ${CMAKE_CROSSCOMPILING_EMULATOR})
  set_tests_properties(record_cli PROPERTIES TIMEOUT 600 LABELS cli)
endif()
# Field replay across architectures (host build only: it runs the arm64 build's backreach under qemu too).
# Recordings and black-box dumps made on each architecture replay on the other with the same per-frame
# results and hashes. Skipped (exit 77) when the arm64 build is absent, unless BACKREACH_CROSS_REQUIRED=1.
if(TARGET backreach AND NOT CMAKE_CROSSCOMPILING)
  set(BACKREACH_ARM64_BACKREACH "${CMAKE_SOURCE_DIR}/build-arm64/bin/backreach" CACHE FILEPATH
      "The arm64 build's backreach, for the cross-architecture replay test")
  find_program(BACKREACH_QEMU_AARCH64_HOST NAMES qemu-aarch64-static qemu-aarch64)
  add_test(NAME cross_arch_replay COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cross_arch_replay_test.sh
           $<TARGET_FILE:backreach> ${BACKREACH_ARM64_BACKREACH} ${BACKREACH_QEMU_AARCH64_HOST})
  set_tests_properties(cross_arch_replay PROPERTIES TIMEOUT 600 LABELS cli SKIP_RETURN_CODE 77)
endif()
