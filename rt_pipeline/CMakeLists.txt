# rt_params: the parameter check and names, without the pipeline (the configuration loader links it alone).
add_library(rt_params STATIC params.cpp)
target_link_libraries(rt_params PUBLIC hal fw_base)
add_library(rt_pipeline STATIC
  pixel_stage.cpp voxel_knn.cpp outlier_filter.cpp clusterer.cpp hand_box.cpp hand_tracker.cpp pipeline.cpp
  point_budget.cpp
  worker_pool.cpp result_hash.cpp)
find_package(Threads REQUIRED)
target_link_libraries(rt_pipeline PUBLIC rt_params hal fw_base Eigen3::Eigen Threads::Threads)
# Eigen asserts (and aborts) if anything in the frame path would allocate: fixed sizes only.
target_compile_definitions(rt_pipeline PRIVATE EIGEN_NO_MALLOC)

# Further per-frame stages in their own folders (built when present).
foreach(area physics exec health face)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt AND NOT area IN_LIST BACKREACH_SKIP_AREAS)
    add_subdirectory(${area})
  endif()
endforeach()
