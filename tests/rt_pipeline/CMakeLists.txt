# The pipeline's core (rt_pipeline/*.cpp); its face, health, physics and exec folders have their own.
backreach_test(test_knn SOURCES test_knn.cpp LIBS rt_pipeline fw_io)
backreach_test(test_clusterer SOURCES test_clusterer.cpp LIBS rt_pipeline)
backreach_test(test_pixel_stage SOURCES test_pixel_stage.cpp LIBS rt_pipeline)
backreach_test(test_hand_tracker SOURCES test_hand_tracker.cpp LIBS rt_pipeline)
backreach_test(test_pipeline SOURCES test_pipeline.cpp LIBS rt_pipeline fw_io drivers_sim drivers_posix)
# detect at full resolution on a PCL-sized cloud against PCL's outlier removal (runs the tool).
backreach_test(test_detect_pcl SOURCES test_detect_pcl.cpp LIBS fw_io)
string(REPLACE ";" " " BACKREACH_EMULATOR_CMD "${CMAKE_CROSSCOMPILING_EMULATOR}")
target_compile_definitions(test_detect_pcl PRIVATE BACKREACH_CLI="$<TARGET_FILE:backreach>"
                                                   BACKREACH_EMULATOR="${BACKREACH_EMULATOR_CMD}")
add_dependencies(test_detect_pcl backreach)
# The worker pool of the search and the statistics: bit-identical results (and physics) for 1-3 workers,
# no allocation, stalls.
backreach_test(test_workers SOURCES test_workers.cpp LIBS rt_pipeline rt_physics fw_io drivers_sim drivers_posix
               test_alloc_counter)
# The adaptive point budget's controller on injected measurements (no clock: the same under emulation).
backreach_test(test_point_budget SOURCES test_point_budget.cpp LIBS rt_pipeline)
backreach_test(test_alloc SOURCES test_alloc.cpp LIBS rt_pipeline drivers_sim drivers_posix test_alloc_counter)
if(CMAKE_CROSSCOMPILING)
  target_compile_definitions(test_alloc PRIVATE BACKREACH_EMULATED)  # a sampled frame span under qemu (see the test)
endif()
