# backreach run and backreach log end to end: a stall blamed on its stage, the review's exports.
add_test(NAME cli_run_log COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_run_log_test.sh $<TARGET_FILE:backreach>
                                  ${CMAKE_CROSSCOMPILING_EMULATOR})
set_tests_properties(cli_run_log PROPERTIES TIMEOUT 600 LABELS cli)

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
