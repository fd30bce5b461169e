# The renderer's tests (GoogleTest) and its benchmark.
backreach_test(test_render_math SOURCES test_render_math.cpp LIBS render)
backreach_test(test_contact_sheet SOURCES test_contact_sheet.cpp LIBS render fw_io test_alloc_counter_process)
backreach_test(test_render_gl SOURCES test_render_gl.cpp LIBS render fw_io fw_config drivers_posix PkgConfig::SPNG)
target_compile_definitions(test_render_gl PRIVATE BACKREACH_RENDER_GOLDEN_DIR="${CMAKE_CURRENT_SOURCE_DIR}/golden")
backreach_test(test_render_startup SOURCES test_render_startup.cpp LIBS render PkgConfig::SPNG)
# Our code's allocations apart from Mesa's (tests/alloc_counter, the split form).
backreach_test(test_render_alloc SOURCES test_render_alloc.cpp LIBS render drivers_posix PkgConfig::SPNG
               test_alloc_counter_own)

if(BACKREACH_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_render bench_render.cpp)
  target_link_libraries(bench_render PRIVATE render drivers_posix benchmark::benchmark fw_flags)
endif()

# backreach render end to end.
add_test(NAME render_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/render_cli_test.sh $<TARGET_FILE:backreach>
                                 ${CMAKE_CROSSCOMPILING_EMULATOR})
set_tests_properties(render_cli PROPERTIES TIMEOUT 300 LABELS cli)
