# The simulated kiosk ToF camera (host runs, tests, demos): a deterministic ray-cast scene with a scripted hand.
add_library(drivers_sim STATIC sim_scene.cpp sim_tof_camera.cpp sim_viewer.cpp sim_stream_camera.cpp fault_script.cpp)
target_link_libraries(drivers_sim PUBLIC hal fw_base drivers_posix)
