# USB ToF driver: protocol and assembler, the state machine against a scripted link (no USB), and the whole
# driver with the real libusb against the emulated module under umockdev.
backreach_test(test_usb_tof_protocol SOURCES test_usb_tof_protocol.cpp LIBS drivers_usb_tof_core)
backreach_test(test_usb_tof_streamer SOURCES test_usb_tof_streamer.cpp LIBS drivers_usb_tof_core drivers_posix
               test_alloc_counter)

# The whole driver with the real libusb against the emulated module under umockdev (cmake/Umockdev.cmake),
# each executable one ctest entry (the emulated bus is set up once a process).
set(_cli ${CMAKE_SOURCE_DIR}/firmware/cli)
backreach_umockdev_test(test_usb_tof_emulated SOURCES test_usb_tof_emulated.cpp tof_emulator.cpp ../usbfs_emulator.cpp
                        LIBS drivers_usb_tof drivers_sim drivers_posix rt_pipeline test_alloc_counter_process
                        TIMEOUT 300 ONE_ENTRY usb_tof_emulated LABELS unit usb SKIP_REGEX USB_TOF_EMULATION_UNAVAILABLE)
# `backreach tof` against the emulator, in-process (the command's sources are compiled in, so this test does
# not depend on every other subcommand of the tool).
backreach_umockdev_test(test_usb_tof_cli
                        SOURCES test_usb_tof_cli.cpp tof_emulator.cpp ../usbfs_emulator.cpp ${_cli}/cmd_tof.cpp ${_cli}/options.cpp ${_cli}/report.cpp
                        ${_cli}/pacing.cpp ${_cli}/camera_counters.cpp
                        LIBS drivers_usb_tof drivers_uvc_depth drivers_kinect2 drivers_sim drivers_posix rt_pipeline
                        TIMEOUT 300 ONE_ENTRY usb_tof_cli LABELS cli usb SKIP_REGEX USB_TOF_EMULATION_UNAVAILABLE)
# `backreach run --board kiosk` against the emulator, in-process (cmd_run and the board, with faults).
backreach_umockdev_test(test_run_kiosk SOURCES test_run_kiosk.cpp tof_emulator.cpp ../usbfs_emulator.cpp ${_cli}/cmd_run.cpp ${_cli}/options.cpp
                        ${_cli}/report.cpp ${_cli}/camera_counters.cpp
                        LIBS fw_boards fw_config drivers_usb_tof drivers_sim drivers_posix rt_pipeline
                        TIMEOUT 400 ONE_ENTRY usb_run_kiosk LABELS cli usb SKIP_REGEX USB_TOF_EMULATION_UNAVAILABLE)

if(BACKREACH_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_usb_tof bench_usb_tof.cpp)
  target_link_libraries(bench_usb_tof PRIVATE drivers_usb_tof_core benchmark::benchmark fw_flags)
endif()
