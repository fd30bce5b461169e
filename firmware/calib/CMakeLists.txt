# The installer's calibration (targets, fingertip, stillness, rigid fit, procedure): no device types.
add_library(fw_calib STATIC calibration.cpp calib_scene.cpp runner.cpp webcam_pose.cpp)
target_link_libraries(fw_calib PUBLIC fw_flags fw_base hal rt_pipeline Eigen3::Eigen)
# Fixed-size Eigen only: any allocation inside Eigen aborts.
target_compile_definitions(fw_calib PRIVATE EIGEN_NO_MALLOC)
