# The physics stage: Box2D 2.4.1 worlds of dice. Box2D is built here from Debian's source package with the
# project's floating-point rules and linked statically (box2d.cmake); its memory is served by a static arena
# (box2d_arena.cpp defines b2Alloc_Default / b2Free_Default, the only definitions in the link).
add_library(rt_box2d_arena OBJECT box2d_arena.cpp)
target_link_libraries(rt_box2d_arena PRIVATE fw_flags)
target_include_directories(rt_box2d_arena SYSTEM PRIVATE "${CMAKE_BINARY_DIR}/box2d/include")
set_target_properties(rt_box2d_arena PROPERTIES POSITION_INDEPENDENT_CODE ON)
include(${CMAKE_CURRENT_SOURCE_DIR}/box2d.cmake)
add_library(rt_physics STATIC physics_config.cpp physics_stage.cpp)
target_link_libraries(rt_physics PUBLIC fw_flags fw_base hal box2d_fw)
