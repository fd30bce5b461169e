# The boards (firmware/boards): the sim board end to end, a loaded configuration as the boards'
# configuration and back (defaults field by field, every key), the frame loop's allocations.
backreach_test(test_sim_board SOURCES test_sim_board.cpp LIBS fw_boards fw_config)
backreach_test(test_config_binding SOURCES test_config_binding.cpp LIBS fw_boards)
backreach_test(test_board_alloc SOURCES test_board_alloc.cpp LIBS fw_boards test_alloc_counter)
# The simulated board's webcam path (face thread, cam_io supervision, renderer) against an emulated webcam.
backreach_umockdev_test(test_board_webcam SOURCES test_board_webcam.cpp
                        LIBS fw_boards drivers_v4l2 drivers_posix rt_face fw_io TIMEOUT 300)
if(TARGET test_board_webcam AND CMAKE_CROSSCOMPILING)
  target_compile_definitions(test_board_webcam PRIVATE BACKREACH_EMULATED)  # shorter runs, see the test
endif()
