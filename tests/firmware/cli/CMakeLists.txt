# The command-line tool (firmware/cli) end to end, through qemu for the arm64 build. cli_lib.sh is the
# scripts' shared harness; cli_capture.hpp runs a command in-process and captures its output (C++ tests).
add_test(NAME cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:backreach> ${BACKREACH_DATA_DIR}
                          ${CMAKE_CROSSCOMPILING_EMULATOR})
set_tests_properties(cli PROPERTIES TIMEOUT 600 LABELS cli)
# Every command driven into a failure: exit 1 (2 for usage), the reason on stderr.
add_test(NAME cli_exit COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_exit_test.sh $<TARGET_FILE:backreach>
                               ${CMAKE_CROSSCOMPILING_EMULATOR})
set_tests_properties(cli_exit PROPERTIES TIMEOUT 120 LABELS cli)

# backreach run and backreach log end to end: a stall blamed on its stage, the review's exports.
add_test(NAME cli_run_log COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_run_log_test.sh $<TARGET_FILE:backreach>
                                  ${CMAKE_CROSSCOMPILING_EMULATOR})
set_tests_properties(cli_run_log PROPERTIES TIMEOUT 600 LABELS cli)

# backreach run's video, snapshots and contact sheet; the board's fault kinds; display and webcam errors.
add_test(NAME cli_run_outputs COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_run_outputs_test.sh $<TARGET_FILE:backreach>
                                      ${CMAKE_CROSSCOMPILING_EMULATOR})
set_tests_properties(cli_run_outputs PROPERTIES TIMEOUT 600 LABELS cli)
