cmake_minimum_required(VERSION 3.21)
project(backreach VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
# Keep asserts (FW_ASSERT is ours; Eigen's and the standard library's are cheap) in every build type.
string(REPLACE "-DNDEBUG" "" CMAKE_CXX_FLAGS_RELWITHDEBINFO "${CMAKE_CXX_FLAGS_RELWITHDEBINFO}")
string(REPLACE "-O2" "-O3" CMAKE_CXX_FLAGS_RELWITHDEBINFO "${CMAKE_CXX_FLAGS_RELWITHDEBINFO}")
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)

option(BACKREACH_TESTS "Build the test suite" ON)
option(BACKREACH_BENCHMARKS "Build the Google Benchmark targets (needs libbenchmark-dev, libnanoflann-dev)" ON)
option(BACKREACH_FUZZ "Build the libFuzzer targets (clang; toolchains/fuzz.sh)" OFF)
option(BACKREACH_WERROR "Warnings are errors (the sanitizer and fuzz builds with clang turn it off)" ON)
set(BACKREACH_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Shared recorded test data")

# Floating-point rules, the same for every architecture (README "Floating-point rules"): no contraction of
# a*b+c into fused multiply-adds (GCC contracts by default in C++ and aarch64 has FMA in its base ISA;
# x86-64 without -march has none), no -ffast-math or any of its parts (no reassociation, so loops that the
# compiler vectorises keep their source order of additions). The firmware, Box2D (built from source with
# these rules, rt_pipeline/physics) and the tests all get them; the toolchain file sets them too.
set(BACKREACH_FP_FLAGS -ffp-contract=off -fno-fast-math)
# The identifier of these rules that recordings carry: a replay built with other rules is refused.
set(BACKREACH_FP_RULES "fp-contract=off,no-fast-math,box2d-2.4.1-src,det-sincos-1")
string(LENGTH "${BACKREACH_FP_RULES}" _fp_rules_len)
if(_fp_rules_len GREATER 63)
  message(FATAL_ERROR "BACKREACH_FP_RULES must fit the recording's 63-character field")
endif()
add_library(fw_fp_rules INTERFACE)
target_compile_options(fw_fp_rules INTERFACE ${BACKREACH_FP_FLAGS})

# The rules of the house as compiler flags: every firmware target links fw_flags.
add_library(fw_flags INTERFACE)
target_link_libraries(fw_flags INTERFACE fw_fp_rules)
# (A host-only benchmark that includes a throwing reference library sets BACKREACH_HOST_EXCEPTIONS.)
target_compile_options(fw_flags INTERFACE
  $<IF:$<BOOL:$<TARGET_PROPERTY:BACKREACH_HOST_EXCEPTIONS>>,-fexceptions,-fno-exceptions> -fno-rtti
  -Wall -Wextra -Wshadow -Wnon-virtual-dtor -Wcast-align -Wunused -Woverloaded-virtual -Wnull-dereference
  $<$<BOOL:${BACKREACH_WERROR}>:-Werror>)
target_include_directories(fw_flags INTERFACE ${CMAKE_SOURCE_DIR})

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SPNG REQUIRED IMPORTED_TARGET spng)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)

add_subdirectory(firmware)
add_subdirectory(hal)
add_subdirectory(drivers)
add_subdirectory(rt_pipeline)
add_subdirectory(render)
add_subdirectory(image/gadget)

if(BACKREACH_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# Debian packages (cpack -G DEB in a build tree): amd64 from a host build, arm64 from the cross build.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME backreach)
set(CPACK_PACKAGE_VENDOR "backreach")
set(CPACK_PACKAGE_CONTACT "backreach maintainers <maintainers@backreach.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Hand-tracking AR kiosk firmware (ToF hand detection, physics, anaglyph rendering)")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "aarch64|arm64")
  set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE arm64)
else()
  set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE amd64)
endif()
# Run-time libraries of the firmware (Debian 12 package names; the same for both architectures). Box2D is
# not one: it is built from source with the firmware's floating-point rules and linked statically.
set(CPACK_DEBIAN_PACKAGE_DEPENDS
    "libc6 (>= 2.36), libstdc++6 (>= 12), zlib1g, libzstd1, libspng0, liblzf1, libsystemd0, libgpiod2, libusb-1.0-0, libegl1, libgles2, libgbm1, libdrm2, libegl-mesa0, systemd")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    "${CMAKE_BINARY_DIR}/firmware/dist/debian/postinst;${CMAKE_BINARY_DIR}/firmware/dist/debian/prerm;${CMAKE_BINARY_DIR}/firmware/dist/debian/conffiles")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
