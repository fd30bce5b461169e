# The UVC depth camera driver against an emulated camera under umockdev (cmake/Umockdev.cmake, as the
# webcam's tests). Without umockdev the tests are not built; without the preload library they SKIP.
backreach_umockdev_test(test_uvc_depth SOURCES test_uvc_depth.cpp
                        LIBS drivers_uvc_depth drivers_posix fw_io rt_pipeline test_alloc_counter)
# The kiosk board with tof = Uvc against the emulated camera streaming in real time.
backreach_umockdev_test(test_board_uvc SOURCES test_board_uvc.cpp
                        LIBS fw_boards drivers_uvc_depth drivers_posix fw_io rt_pipeline)
# `backreach run --board kiosk` (tof.driver = "uvc") --record, then `backreach replay`: the same results.
# The whole kiosk at 640x480 and 1280x720: minutes under qemu.
backreach_umockdev_test(test_run_uvc_record SOURCES test_run_uvc_record.cpp LIBS backreach_cli TIMEOUT 600)
