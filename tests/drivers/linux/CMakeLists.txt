# The Linux drivers (drivers/linux): systemd notifications against a socket the test binds
# (test_health_notify), and the watchdog and GPIO drivers against devices emulated with umockdev
# (test_health_devices, cmake/Umockdev.cmake).
backreach_test(test_health_notify SOURCES test_notify.cpp LIBS rt_health drivers_linux test_alloc_counter_process)
backreach_umockdev_test(test_health_devices SOURCES test_devices.cpp LIBS rt_health drivers_linux TIMEOUT 300)
