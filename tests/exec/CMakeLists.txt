backreach_test(test_executive SOURCES test_executive.cpp LIBS rt_exec drivers_posix)
backreach_test(test_miss_log SOURCES test_miss_log.cpp LIBS fw_log drivers_posix fw_io)
