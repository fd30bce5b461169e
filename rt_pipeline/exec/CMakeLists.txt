add_library(rt_exec STATIC executive.cpp stage_stats.cpp rt_thread.cpp)
target_link_libraries(rt_exec PUBLIC hal fw_base)
find_package(Threads REQUIRED)
target_link_libraries(rt_exec PUBLIC Threads::Threads)
