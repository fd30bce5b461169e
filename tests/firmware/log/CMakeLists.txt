# The deadline-miss log and its review (firmware/log).
backreach_test(test_miss_log SOURCES test_miss_log.cpp LIBS fw_log drivers_posix fw_io)
target_compile_definitions(test_miss_log PRIVATE BACKREACH_V1_LOG="${CMAKE_CURRENT_SOURCE_DIR}/data/v1-deadline.log"
                                                 BACKREACH_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# The HTML report: bins, blame, damage, the version 1 log, and a million records in bounded memory.
backreach_test(test_html_report SOURCES test_html_report.cpp LIBS fw_log test_alloc_counter)
target_compile_definitions(test_html_report PRIVATE BACKREACH_V1_LOG="${CMAKE_CURRENT_SOURCE_DIR}/data/v1-deadline.log")

# backreach log --html: the page opened in headless Chromium (skipped, exit 77, without it), a damaged
# log, a fleet of three kiosks. Under qemu it renders synthetic logs and runs only a few frames.
add_test(NAME cli_log_html COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_log_html_test.sh $<TARGET_FILE:backreach>
                                   ${CMAKE_CROSSCOMPILING_EMULATOR})
set_tests_properties(cli_log_html PROPERTIES TIMEOUT 90 SKIP_RETURN_CODE 77 LABELS cli)
