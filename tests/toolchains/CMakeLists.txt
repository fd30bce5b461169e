# The soak script itself, short (host only: under qemu it would take too long): every fault kind seen and
# answered, the deadline log agreeing with the counters. Resident memory over 3,000 frames is still
# warming up (Mesa's caches), so its limit here is wide; the 100,000-frame soak is the memory check.
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME soak_smoke COMMAND env SOAK_SAMPLE_S=1 SOAK_MAX_GROWTH_KB=65536
           bash ${CMAKE_SOURCE_DIR}/toolchains/soak.sh 3000 ${CMAKE_CURRENT_BINARY_DIR}/soak_smoke $<TARGET_FILE:backreach>)
  set_tests_properties(soak_smoke PROPERTIES TIMEOUT 900 LABELS soak)
endif()
