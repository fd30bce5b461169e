# Box2D 2.4.1, built here from Debian's source package (toolchains/install-deps.sh fetches it once into a
# cache keyed by the source version) with the project's floating-point rules, as a static library, for the
# host and for arm64 alike. See README.md in this folder ("Box2D from source").
#
#   box2d_fw    the library: Box2D's sources and the static arena (box2d_arena.cpp) that serves
#               b2Alloc_Default / b2Free_Default
#
# One build-time edit, made on a copy of the headers in the build tree (the cache stays as Debian ships it):
# b2Rot's constructor and b2Rot::Set take sine and cosine from fw::detSinCos (firmware/base/det_math.hpp)
# instead of the C library's sinf/cosf. The edit fails the configure step loudly if the header's text is not
# the one it expects (another Box2D version).
set(BACKREACH_BOX2D_VERSION "2.4.1-3" CACHE STRING "Debian source version of Box2D to build")
set(BACKREACH_BOX2D_SOURCE_DIR "/var/cache/backreach/box2d-${BACKREACH_BOX2D_VERSION}/box2d-2.4.1" CACHE PATH
    "Extracted Box2D source package (toolchains/install-deps.sh puts it there)")
set(_b2src "${BACKREACH_BOX2D_SOURCE_DIR}")
if(NOT EXISTS "${_b2src}/include/box2d/b2_math.h" OR NOT EXISTS "${_b2src}/src/dynamics/b2_world.cpp")
  message(FATAL_ERROR "Box2D sources not found in ${_b2src}: run toolchains/install-deps.sh (it fetches the "
                      "Debian source package box2d ${BACKREACH_BOX2D_VERSION} once), or set BACKREACH_BOX2D_SOURCE_DIR")
endif()

# Headers: copied into the build tree, b2_math.h with the rotation's trigonometry replaced.
set(_b2inc "${CMAKE_BINARY_DIR}/box2d/include")
file(GLOB _b2headers RELATIVE "${_b2src}/include/box2d" "${_b2src}/include/box2d/*.h")
foreach(h IN LISTS _b2headers)
  if(NOT h STREQUAL "b2_math.h")
    configure_file("${_b2src}/include/box2d/${h}" "${_b2inc}/box2d/${h}" COPYONLY)
  endif()
endforeach()
file(READ "${_b2src}/include/box2d/b2_math.h" _b2math)
set(_from "s = sinf(angle);\n\t\tc = cosf(angle);")
set(_to "fw::detSinCos(angle, &s, &c);  // deterministic across architectures (backreach build edit)")
string(FIND "${_b2math}" "${_from}" _at)
string(REPLACE "${_from}" "${_to}" _edited "${_b2math}")
string(FIND "${_edited}" "sinf(" _left)
string(REPLACE "#include \"b2_settings.h\"\n" "#include \"b2_settings.h\"\n#include \"firmware/base/det_math.hpp\"\n"
               _edited "${_edited}")
string(FIND "${_edited}" "det_math.hpp" _inc)
if(_at EQUAL -1 OR NOT _left EQUAL -1 OR _inc EQUAL -1)
  message(FATAL_ERROR "${_b2src}/include/box2d/b2_math.h is not the Box2D 2.4.1 header this build edits")
endif()
file(WRITE "${CMAKE_BINARY_DIR}/box2d/b2_math.h.edited" "${_edited}")
configure_file("${CMAKE_BINARY_DIR}/box2d/b2_math.h.edited" "${_b2inc}/box2d/b2_math.h" COPYONLY)

file(GLOB_RECURSE _b2sources "${_b2src}/src/*.cpp")
add_library(box2d_fw STATIC ${_b2sources} $<TARGET_OBJECTS:rt_box2d_arena>)
# Box2D's own default allocators are renamed away: the arena's b2Alloc_Default / b2Free_Default are the
# only definitions, so Box2D's every allocation lands in the arena (a static link resolves them inside this
# library; there is no PLT to interpose on any more).
set_source_files_properties("${_b2src}/src/common/b2_settings.cpp" PROPERTIES COMPILE_DEFINITIONS
                            "b2Alloc_Default=b2AllocMalloc_Unused;b2Free_Default=b2FreeMalloc_Unused")
target_include_directories(box2d_fw SYSTEM PUBLIC "${_b2inc}")
target_include_directories(box2d_fw PRIVATE "${_b2src}/src")
target_include_directories(box2d_fw PUBLIC "${CMAKE_SOURCE_DIR}")  # firmware/base/det_math.hpp
# The firmware's floating-point and language rules, without its warning set (third-party code).
target_compile_options(box2d_fw PRIVATE -fno-exceptions -fno-rtti -w)
target_link_libraries(box2d_fw PUBLIC fw_fp_rules fw_base)
set_target_properties(box2d_fw PROPERTIES POSITION_INDEPENDENT_CODE ON)
