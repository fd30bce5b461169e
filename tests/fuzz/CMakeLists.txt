# The fuzz targets (fuzz_*.cpp, one per parser and stream assembler; fuzz_target.hpp says how each is built).
#  - test_fuzz_corpus, in every build: each target's checked-in corpus (corpus/TARGET/) replayed through its
#    entry point, a GoogleTest per target (host and arm64).
#  - with BACKREACH_FUZZ=ON (clang; toolchains/fuzz.sh configures it with AddressSanitizer,
#    UndefinedBehaviorSanitizer and -fsanitize=fuzzer-no-link for the whole tree): fuzz_TARGET, libFuzzer
#    binaries, run over their corpus and for a bounded time by toolchains/fuzz.sh.
set(fuzz_targets pcd image lzf recording misslog config usb_tof kinect2)
set(fuzz_libs_pcd fw_io)
set(fuzz_libs_image fw_io)
set(fuzz_libs_lzf fw_io)
set(fuzz_libs_recording fw_record)
set(fuzz_libs_misslog fw_log)
set(fuzz_libs_config fw_config)
set(fuzz_libs_usb_tof drivers_usb_tof_core)
set(fuzz_libs_kinect2 drivers_kinect2_core)

set(replay_sources replay_corpus.cpp)
set(replay_libs)
foreach(t ${fuzz_targets})
  list(APPEND replay_sources fuzz_${t}.cpp)
  list(APPEND replay_libs ${fuzz_libs_${t}})
endforeach()
list(REMOVE_DUPLICATES replay_libs)
backreach_test(test_fuzz_corpus SOURCES ${replay_sources} LIBS ${replay_libs})
target_compile_definitions(test_fuzz_corpus PRIVATE BACKREACH_FUZZ_REPLAY
                           BACKREACH_FUZZ_CORPUS="${CMAKE_CURRENT_SOURCE_DIR}/corpus")

if(BACKREACH_FUZZ)
  foreach(t ${fuzz_targets})
    add_executable(fuzz_${t} fuzz_${t}.cpp)
    target_link_libraries(fuzz_${t} PRIVATE ${fuzz_libs_${t}} fw_flags)
    target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  endforeach()
  add_custom_target(fuzz_targets)
  foreach(t ${fuzz_targets})
    add_dependencies(fuzz_targets fuzz_${t})
  endforeach()
endif()
