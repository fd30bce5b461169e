# The physics stage: Box2D 2.4 (Debian's libbox2d-dev) worlds of dice, with Box2D's memory routed into a
# static arena (box2d_arena.cpp defines b2Alloc_Default / b2Free_Default for the executable).
find_package(box2d 2.4 REQUIRED CONFIG)
add_library(rt_physics STATIC physics_config.cpp physics_stage.cpp box2d_arena.cpp)
target_link_libraries(rt_physics PUBLIC fw_flags fw_base hal box2d::box2d)
