# USB ToF driver: protocol and assembler, the state machine against a scripted link (no USB), and the whole
# driver with the real libusb against the emulated module under umockdev.
backreach_test(test_usb_tof_protocol SOURCES test_usb_tof_protocol.cpp LIBS drivers_usb_tof_core)
backreach_test(test_usb_tof_streamer SOURCES test_usb_tof_streamer.cpp LIBS drivers_usb_tof_core drivers_posix
               test_alloc_counter)

# The emulator links libumockdev (GLib). Debian 12 ships the host's unversioned libumockdev.so only in
# libumockdev-dev, which is installed for one architecture at a time: accept the runtime soname too.
pkg_check_modules(USBTOF_GLIB IMPORTED_TARGET gobject-2.0 glib-2.0)
find_path(USBTOF_UMOCKDEV_INCLUDE umockdev.h PATH_SUFFIXES umockdev-1.0)
find_library(USBTOF_UMOCKDEV_LIB NAMES umockdev libumockdev.so.0)
# umockdev's LD_PRELOAD library: on the host through umockdev-wrapper; for arm64 the guest's loader needs the
# arm64 build of it (toolchains/install-deps.sh extracts it from Debian's umockdev:arm64).
if(CMAKE_CROSSCOMPILING)
  find_file(USBTOF_UMOCKDEV_PRELOAD libumockdev-preload.so.0 PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE} NO_DEFAULT_PATH)
else()
  find_program(USBTOF_UMOCKDEV_WRAPPER umockdev-wrapper)
endif()

if(USBTOF_GLIB_FOUND AND USBTOF_UMOCKDEV_INCLUDE AND USBTOF_UMOCKDEV_LIB)
  add_executable(test_usb_tof_emulated test_usb_tof_emulated.cpp tof_emulator.cpp)
  target_include_directories(test_usb_tof_emulated SYSTEM PRIVATE ${USBTOF_UMOCKDEV_INCLUDE})
  target_link_libraries(test_usb_tof_emulated PRIVATE drivers_usb_tof drivers_sim drivers_posix rt_pipeline
                        ${USBTOF_UMOCKDEV_LIB} PkgConfig::USBTOF_GLIB GTest::gtest GTest::gtest_main fw_flags)
  # The whole binary is one ctest entry: its environment (the preload) must be set when the process starts.
  if(CMAKE_CROSSCOMPILING)
    if(USBTOF_UMOCKDEV_PRELOAD)
      add_test(NAME usb_tof_emulated COMMAND ${CMAKE_CROSSCOMPILING_EMULATOR} -E LD_PRELOAD=${USBTOF_UMOCKDEV_PRELOAD}
                                             $<TARGET_FILE:test_usb_tof_emulated>)
    else()
      # Runs without the preload: every test reports SKIPPED with the reason.
      add_test(NAME usb_tof_emulated COMMAND ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:test_usb_tof_emulated>)
    endif()
  elseif(USBTOF_UMOCKDEV_WRAPPER)
    add_test(NAME usb_tof_emulated COMMAND ${USBTOF_UMOCKDEV_WRAPPER} $<TARGET_FILE:test_usb_tof_emulated>)
  else()
    add_test(NAME usb_tof_emulated COMMAND $<TARGET_FILE:test_usb_tof_emulated>)
  endif()
  set_tests_properties(usb_tof_emulated PROPERTIES TIMEOUT 300 LABELS "unit;usb" SKIP_REGULAR_EXPRESSION "USB_TOF_EMULATION_UNAVAILABLE")
else()
  message(STATUS "usb_tof: libumockdev/GLib not found; the emulated-device test is not built")
endif()

# `backreach tof` against the emulator, in-process (the command's sources are compiled in, so this test does
# not depend on every other subcommand of the tool).
if(TARGET test_usb_tof_emulated)
  set(_cli ${CMAKE_SOURCE_DIR}/firmware/cli)
  add_executable(test_usb_tof_cli test_usb_tof_cli.cpp tof_emulator.cpp ${_cli}/cmd_tof.cpp ${_cli}/options.cpp
                                  ${_cli}/report.cpp)
  target_include_directories(test_usb_tof_cli SYSTEM PRIVATE ${USBTOF_UMOCKDEV_INCLUDE})
  target_link_libraries(test_usb_tof_cli PRIVATE drivers_usb_tof drivers_uvc_depth drivers_kinect2 drivers_sim drivers_posix rt_pipeline
                        ${USBTOF_UMOCKDEV_LIB} PkgConfig::USBTOF_GLIB GTest::gtest GTest::gtest_main fw_flags)
  if(CMAKE_CROSSCOMPILING AND USBTOF_UMOCKDEV_PRELOAD)
    add_test(NAME usb_tof_cli COMMAND ${CMAKE_CROSSCOMPILING_EMULATOR} -E LD_PRELOAD=${USBTOF_UMOCKDEV_PRELOAD}
                                      $<TARGET_FILE:test_usb_tof_cli>)
  elseif(CMAKE_CROSSCOMPILING)
    add_test(NAME usb_tof_cli COMMAND ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:test_usb_tof_cli>)
  elseif(USBTOF_UMOCKDEV_WRAPPER)
    add_test(NAME usb_tof_cli COMMAND ${USBTOF_UMOCKDEV_WRAPPER} $<TARGET_FILE:test_usb_tof_cli>)
  else()
    add_test(NAME usb_tof_cli COMMAND $<TARGET_FILE:test_usb_tof_cli>)
  endif()
  set_tests_properties(usb_tof_cli PROPERTIES TIMEOUT 300 LABELS "cli;usb" SKIP_REGULAR_EXPRESSION "USB_TOF_EMULATION_UNAVAILABLE")
endif()

if(BACKREACH_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_usb_tof bench_usb_tof.cpp)
  target_link_libraries(bench_usb_tof PRIVATE drivers_usb_tof_core benchmark::benchmark fw_flags)
endif()

# `backreach run --board kiosk` against the emulator, in-process (cmd_run and the board, with faults).
if(TARGET test_usb_tof_emulated)
  set(_cli ${CMAKE_SOURCE_DIR}/firmware/cli)
  add_executable(test_run_kiosk test_run_kiosk.cpp tof_emulator.cpp ${_cli}/cmd_run.cpp ${_cli}/options.cpp)
  target_include_directories(test_run_kiosk SYSTEM PRIVATE ${USBTOF_UMOCKDEV_INCLUDE})
  target_link_libraries(test_run_kiosk PRIVATE fw_boards fw_config drivers_usb_tof drivers_sim drivers_posix rt_pipeline
                        ${USBTOF_UMOCKDEV_LIB} PkgConfig::USBTOF_GLIB GTest::gtest GTest::gtest_main fw_flags)
  if(CMAKE_CROSSCOMPILING AND USBTOF_UMOCKDEV_PRELOAD)
    add_test(NAME usb_run_kiosk COMMAND ${CMAKE_CROSSCOMPILING_EMULATOR} -E LD_PRELOAD=${USBTOF_UMOCKDEV_PRELOAD}
                                        $<TARGET_FILE:test_run_kiosk>)
  elseif(CMAKE_CROSSCOMPILING)
    add_test(NAME usb_run_kiosk COMMAND ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:test_run_kiosk>)
  elseif(USBTOF_UMOCKDEV_WRAPPER)
    add_test(NAME usb_run_kiosk COMMAND ${USBTOF_UMOCKDEV_WRAPPER} $<TARGET_FILE:test_run_kiosk>)
  else()
    add_test(NAME usb_run_kiosk COMMAND $<TARGET_FILE:test_run_kiosk>)
  endif()
  set_tests_properties(usb_run_kiosk PROPERTIES TIMEOUT 400 LABELS "cli;usb" SKIP_REGULAR_EXPRESSION "USB_TOF_EMULATION_UNAVAILABLE")
endif()
