# The installer's calibration library (firmware/calib): layout, fingertip, stillness, fit, procedure.
backreach_test(test_calib SOURCES test_calib.cpp LIBS fw_calib)
if(TARGET backreach)
  add_test(NAME calibrate_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/calibrate_cli_test.sh $<TARGET_FILE:backreach>
                                      ${CMAKE_CROSSCOMPILING_EMULATOR})
  set_tests_properties(calibrate_cli PROPERTIES TIMEOUT 300 LABELS cli)
endif()
# The calibration's display through the anaglyph renderer (headless EGL; skipped without it).
backreach_test(test_calib_render SOURCES test_calib_render.cpp LIBS fw_calib render drivers_posix)
if(TARGET backreach)
  add_test(NAME calibrate_e2e COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/calibrate_e2e_test.sh $<TARGET_FILE:backreach>
                                      ${CMAKE_CROSSCOMPILING_EMULATOR})
  set_tests_properties(calibrate_e2e PROPERTIES TIMEOUT 300 LABELS cli)
endif()
if(TARGET backreach)
  # Host only: about 1,000 pipeline frames (skipped, exit 77, under the emulator).
  add_test(NAME calibrate_accuracy COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/calibrate_accuracy_test.sh
                                          $<TARGET_FILE:backreach> ${CMAKE_CROSSCOMPILING_EMULATOR})
  set_tests_properties(calibrate_accuracy PROPERTIES TIMEOUT 300 LABELS cli SKIP_RETURN_CODE 77)
endif()
# The procedure's library on the simulated kiosk (camera, noise, pipeline, installer): the accuracy goal on
# every architecture (232 frames: sized for emulation).
backreach_test(test_calib_sim SOURCES test_calib_sim.cpp LIBS fw_calib fw_config drivers_sim)
# The webcam's pose from head readings at marked stations (synthetic face boxes through the tracker's model).
backreach_test(test_webcam_pose SOURCES test_webcam_pose.cpp LIBS fw_calib fw_config rt_face drivers_sim)
# The start-up calibration (`[calibration] on_start`) of `backreach run` on the simulated board: the written
# file, config check, the game after it, two refusals (127 calibration frames: sized for emulation).
if(TARGET backreach)
  add_test(NAME start_calibration COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/start_calibration_test.sh
                                          $<TARGET_FILE:backreach> ${CMAKE_CROSSCOMPILING_EMULATOR})
  set_tests_properties(start_calibration PROPERTIES TIMEOUT 300 LABELS cli)
endif()
# The start-up calibration on the kiosk board (`backreach run`, tof.driver = "uvc"): the UVC depth camera
# emulated under umockdev, its frames the simulated camera's with the simulated installer's hand at each
# target shown; the pose and the file, and a refusal (skipped without umockdev's preload library).
backreach_umockdev_test(test_kiosk_calibration SOURCES test_kiosk_calibration.cpp LIBS backreach_cli drivers_sim
                        TIMEOUT 300)
# The start-up calibration's targets on the simulated board's (headless) display: the snapshots at each
# target show it where the viewer sees it; the game runs after (skipped without surfaceless Mesa EGL).
if(TARGET backreach)
  backreach_test(test_start_calibration_display SOURCES test_start_calibration_display.cpp
                 LIBS backreach_cli PkgConfig::SPNG)
endif()
# `backreach calibrate --webcam` on recorded stations (frames synthesised from the data set's faces).
if(TARGET backreach)
  add_test(NAME calibrate_webcam COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/calibrate_webcam_test.sh
                                         $<TARGET_FILE:backreach> ${BACKREACH_DATA_DIR} ${CMAKE_CROSSCOMPILING_EMULATOR})
  set_tests_properties(calibrate_webcam PROPERTIES TIMEOUT 300 LABELS cli SKIP_RETURN_CODE 77)
endif()
