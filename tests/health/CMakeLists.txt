# Health supervision tests: the supervisor on a fake clock (test_health), systemd notifications against a
# socket the test binds (test_health_notify), and the Linux watchdog and GPIO drivers against devices
# emulated with umockdev (test_health_devices).
backreach_test(test_health SOURCES test_supervisor.cpp LIBS rt_health test_alloc_counter_process)
find_package(Threads REQUIRED)
target_link_libraries(test_health PRIVATE Threads::Threads)

backreach_test(test_health_notify SOURCES test_notify.cpp LIBS rt_health drivers_linux test_alloc_counter_process)

# The watchdog and GPIO drivers against devices emulated with umockdev (cmake/Umockdev.cmake).
backreach_umockdev_test(test_health_devices SOURCES test_devices.cpp LIBS rt_health drivers_linux TIMEOUT 300)

# The health stage's cost (Google Benchmark).
if(BACKREACH_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_health bench_health.cpp)
  target_link_libraries(bench_health PRIVATE rt_health benchmark::benchmark fw_flags)
endif()
