# The V4L2 webcam driver (drivers/v4l2) against an emulated /dev/video0 (cmake/Umockdev.cmake: umockdev's
# library in the test, its preload library around the test process).
backreach_umockdev_test(test_v4l2 SOURCES test_v4l2.cpp LIBS drivers_v4l2 drivers_posix TIMEOUT 300)
