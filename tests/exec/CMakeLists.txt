backreach_test(test_executive SOURCES test_executive.cpp LIBS rt_exec drivers_posix)
backreach_test(test_miss_log SOURCES test_miss_log.cpp LIBS fw_log drivers_posix fw_io)
target_compile_definitions(test_miss_log PRIVATE BACKREACH_V1_LOG="${CMAKE_CURRENT_SOURCE_DIR}/data/v1-deadline.log"
                                                 BACKREACH_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# The HTML report: bins, blame, damage, the version 1 log, and a million records in bounded memory.
backreach_test(test_html_report SOURCES test_html_report.cpp LIBS fw_log test_alloc_counter)
target_compile_definitions(test_html_report PRIVATE BACKREACH_V1_LOG="${CMAKE_CURRENT_SOURCE_DIR}/data/v1-deadline.log")
backreach_test(test_sim_board SOURCES test_sim_board.cpp LIBS fw_boards fw_config)
# A loaded configuration as the boards' configuration and back (defaults field by field, every key).
backreach_test(test_config_binding SOURCES test_config_binding.cpp LIBS fw_boards)
backreach_test(test_board_alloc SOURCES test_board_alloc.cpp LIBS fw_boards test_alloc_counter)
backreach_test(test_blackbox_plan SOURCES test_blackbox_plan.cpp LIBS fw_app)

# backreach run and backreach log end to end: a stall blamed on its stage, the review's exports.
add_test(NAME cli_run_log COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_run_log_test.sh $<TARGET_FILE:backreach>
                                  ${CMAKE_CROSSCOMPILING_EMULATOR})
set_tests_properties(cli_run_log PROPERTIES TIMEOUT 600 LABELS cli)

# backreach log --html: the page opened in headless Chromium (skipped, exit 77, without it), a damaged
# log, a fleet of three kiosks. Under qemu it renders synthetic logs and runs only a few frames.
add_test(NAME cli_log_html COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_log_html_test.sh $<TARGET_FILE:backreach>
                                   ${CMAKE_CROSSCOMPILING_EMULATOR})
set_tests_properties(cli_log_html PROPERTIES TIMEOUT 90 SKIP_RETURN_CODE 77 LABELS cli)

# backreach run's video, snapshots and contact sheet; the board's fault kinds; display and webcam errors.
add_test(NAME cli_run_outputs COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_run_outputs_test.sh $<TARGET_FILE:backreach>
                                      ${CMAKE_CROSSCOMPILING_EMULATOR})
set_tests_properties(cli_run_outputs PROPERTIES TIMEOUT 600 LABELS cli)

# The soak script itself, short (host only: under qemu it would take too long): every fault kind seen and
# answered, the deadline log agreeing with the counters. Resident memory over 3,000 frames is still
# warming up (Mesa's caches), so its limit here is wide; the 100,000-frame soak is the memory check.
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME soak_smoke COMMAND env SOAK_SAMPLE_S=1 SOAK_MAX_GROWTH_KB=65536
           bash ${CMAKE_SOURCE_DIR}/toolchains/soak.sh 3000 ${CMAKE_CURRENT_BINARY_DIR}/soak_smoke $<TARGET_FILE:backreach>)
  set_tests_properties(soak_smoke PROPERTIES TIMEOUT 900 LABELS soak)
endif()
# The application on a display that fails (render status counted, health unhealthy).
if(TARGET render)
  backreach_test(test_app_display SOURCES test_app_display.cpp LIBS fw_app drivers_sim drivers_posix render)
endif()
