# The physics stage: behaviour, determinism, fault paths (test_physics); heap and arena accounting with
# malloc interposed for the whole process, Box2D's shared library included (test_physics_alloc).
backreach_test(test_physics SOURCES test_physics.cpp physics_test_util.cpp LIBS rt_physics rt_pipeline)
# The deterministic sine and cosine of Box2D's rotations (accuracy, the edited b2Rot, same bits on both arches).
backreach_test(test_det_math SOURCES test_det_math.cpp LIBS box2d_fw)
backreach_test(test_physics_alloc SOURCES test_physics_alloc.cpp physics_test_util.cpp LIBS rt_physics rt_pipeline
               test_alloc_counter_process)

if(BACKREACH_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_physics bench_physics.cpp physics_test_util.cpp)
  target_link_libraries(bench_physics PRIVATE rt_physics rt_pipeline benchmark::benchmark fw_flags)
endif()
