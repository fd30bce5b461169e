# The health supervisor on a fake clock (test_health); the Linux drivers it drives (systemd notifications,
# watchdog, GPIO) are tested in tests/drivers/linux.
backreach_test(test_health SOURCES test_supervisor.cpp LIBS rt_health test_alloc_counter_process)
find_package(Threads REQUIRED)
target_link_libraries(test_health PRIVATE Threads::Threads)

# The health stage's cost (Google Benchmark).
if(BACKREACH_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_health bench_health.cpp)
  target_link_libraries(bench_health PRIVATE rt_health benchmark::benchmark fw_flags)
endif()
