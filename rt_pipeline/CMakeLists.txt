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

# Further per-frame stages in their own folders.
add_subdirectory(physics)
add_subdirectory(exec)
add_subdirectory(health)
add_subdirectory(face)
