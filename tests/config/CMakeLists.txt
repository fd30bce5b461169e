# The configuration file: loader, validation, round trip and pose convention (test_config), and
# `backreach config` end to end (config_cli, through qemu for the arm64 build).
backreach_test(test_config SOURCES test_config.cpp LIBS fw_config drivers_sim rt_face)
target_compile_definitions(test_config PRIVATE BACKREACH_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
if(TARGET backreach)
  add_test(NAME config_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/config_cli_test.sh $<TARGET_FILE:backreach>
                                   ${CMAKE_SOURCE_DIR}/firmware/dist ${CMAKE_CROSSCOMPILING_EMULATOR})
  set_tests_properties(config_cli PROPERTIES TIMEOUT 300 LABELS cli)
endif()
