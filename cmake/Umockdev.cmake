# Tests against devices emulated with umockdev: one lookup, one function.
#
#   backreach_umockdev_test(<target> SOURCES ... LIBS ... [TIMEOUT <s>]
#                           [ONE_ENTRY <ctest name> [LABELS <label>...] [SKIP_REGEX <text>]])
#
# builds the gtest executable <target> with umockdev's library (and GObject) and registers its tests
# (discovered at test time, LABELS unit, TIMEOUT 120 unless given). With ONE_ENTRY the whole executable is
# one ctest entry of that name instead (for suites whose emulated device is set up once per process), with
# its LABELS (default unit) and SKIP_REGEX (the line the executable prints when it cannot emulate). Every test's ENVIRONMENT carries
# LD_PRELOAD=<umockdev's preload library for the target architecture>: umockdev intercepts open/ioctl only
# with it in the process from its start. Under qemu the static emulator ignores LD_PRELOAD and passes it to
# the guest, whose loader applies the arm64 build (toolchains/install-deps.sh unpacks umockdev:arm64's
# preload library into /usr/lib/aarch64-linux-gnu: Debian's umockdev package is not multi-arch). Without
# the preload library the environment says so (BACKREACH_NO_UMOCKDEV_PRELOAD=1) and the tests SKIP, saying
# why; without umockdev or GObject the test is not built (a STATUS message says so) and the function
# returns with <target> undefined (callers test `if(TARGET <target>)`).
#
# Debian 12 ships the unversioned libumockdev.so only in libumockdev-dev, installed for one architecture at
# a time: the runtime soname is accepted too.
include_guard(GLOBAL)

find_package(PkgConfig REQUIRED)
pkg_check_modules(BACKREACH_UMOCKDEV_GOBJECT IMPORTED_TARGET gobject-2.0 glib-2.0)
find_path(BACKREACH_UMOCKDEV_INCLUDE umockdev.h PATH_SUFFIXES umockdev-1.0)
find_library(BACKREACH_UMOCKDEV_LIBRARY NAMES umockdev libumockdev.so.0
             PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE} NO_DEFAULT_PATH)
find_file(BACKREACH_UMOCKDEV_PRELOAD NAMES libumockdev-preload.so.0
          PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE} /usr/local/lib/${CMAKE_LIBRARY_ARCHITECTURE}
          NO_DEFAULT_PATH NO_CMAKE_FIND_ROOT_PATH)
if(BACKREACH_UMOCKDEV_INCLUDE AND BACKREACH_UMOCKDEV_LIBRARY AND BACKREACH_UMOCKDEV_GOBJECT_FOUND)
  set(BACKREACH_UMOCKDEV_FOUND TRUE)
else()
  set(BACKREACH_UMOCKDEV_FOUND FALSE)
  message(STATUS "umockdev or GObject not found: the emulated-device tests are not built")
endif()
if(BACKREACH_UMOCKDEV_PRELOAD)
  set(BACKREACH_UMOCKDEV_ENV "LD_PRELOAD=${BACKREACH_UMOCKDEV_PRELOAD}")
else()
  set(BACKREACH_UMOCKDEV_ENV "BACKREACH_NO_UMOCKDEV_PRELOAD=1")
  message(STATUS "no libumockdev-preload.so.0 for ${CMAKE_LIBRARY_ARCHITECTURE}: the emulated-device tests SKIP")
endif()

function(backreach_umockdev_test name)
  cmake_parse_arguments(T "" "TIMEOUT;ONE_ENTRY;SKIP_REGEX" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT BACKREACH_UMOCKDEV_FOUND)
    return()
  endif()
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 120)
  endif()
  add_executable(${name} ${T_SOURCES})
  target_include_directories(${name} SYSTEM PRIVATE ${BACKREACH_UMOCKDEV_INCLUDE})
  target_compile_definitions(${name} PRIVATE BACKREACH_DATA_DIR="${BACKREACH_DATA_DIR}")
  target_link_libraries(${name} PRIVATE ${T_LIBS} ${BACKREACH_UMOCKDEV_LIBRARY} PkgConfig::BACKREACH_UMOCKDEV_GOBJECT
                        GTest::gtest GTest::gtest_main fw_flags)
  if(T_ONE_ENTRY)
    if(NOT T_LABELS)
      set(T_LABELS unit)
    endif()
    # COMMAND names the target: under cross-compilation ctest runs it through CMAKE_CROSSCOMPILING_EMULATOR.
    add_test(NAME ${T_ONE_ENTRY} COMMAND ${name})
    set_tests_properties(${T_ONE_ENTRY} PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS "${T_LABELS}"
                         ENVIRONMENT "${BACKREACH_UMOCKDEV_ENV}")
    if(T_SKIP_REGEX)
      set_tests_properties(${T_ONE_ENTRY} PROPERTIES SKIP_REGULAR_EXPRESSION "${T_SKIP_REGEX}")
    endif()
    return()
  endif()
  # One label (a quoted "a;b" list here would split PROPERTIES and lose ENVIRONMENT).
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
                       PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS unit ENVIRONMENT "${BACKREACH_UMOCKDEV_ENV}")
endfunction()
