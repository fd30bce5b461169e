backreach_test(test_record SOURCES test_record.cpp LIBS fw_record drivers_sim drivers_posix)
backreach_test(test_record_alloc SOURCES test_record_alloc.cpp LIBS fw_record drivers_sim drivers_posix test_alloc_counter)
if(BACKREACH_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_record bench_record.cpp)
  target_link_libraries(bench_record PRIVATE fw_record drivers_sim drivers_posix benchmark::benchmark fw_flags)
endif()
# The record/replay commands end to end (through qemu for the arm64 build).
if(TARGET backreach)
  add_test(NAME record_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/record_cli_test.sh $<TARGET_FILE:backreach>
                                   ${CMAKE_CROSSCOMPILING_EMULATOR})
  set_tests_properties(record_cli PROPERTIES TIMEOUT 600 LABELS cli)
endif()
