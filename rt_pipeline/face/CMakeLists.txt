# Face tracking for the head-coupled perspective: cascade detector, tracker, head position, face thread.
#
# OpenCV's trained cascades (Debian opencv-data: XML) are converted at build time into C++ data by
# cascade_to_cpp.py. A Python 3 script rather than a CMake script: CMake's string functions would have to
# parse 900 kB of XML by regular expressions (slow at every build, fragile), while Python's standard
# library parses it properly and reports malformed input by element. It runs on the build machine, so the
# host build and the arm64 cross build get the same data; toolchains/install-deps.sh installs python3.
find_package(Python3 3.7 REQUIRED COMPONENTS Interpreter)
set(BACKREACH_OPENCV_DATA_DIR "/usr/share/opencv4" CACHE PATH "OpenCV cascade XML (Debian opencv-data)")

set(_face_cascades
  "lbpcascades/lbpcascade_frontalface.xml kLbpFrontalFace"
  "haarcascades/haarcascade_frontalface_alt.xml kHaarFrontalFaceAlt"
  "haarcascades/haarcascade_frontalface_default.xml kHaarFrontalFaceDefault")
set(_face_generated)
foreach(entry IN LISTS _face_cascades)
  separate_arguments(parts UNIX_COMMAND "${entry}")
  list(GET parts 0 xml)
  list(GET parts 1 symbol)
  set(src "${BACKREACH_OPENCV_DATA_DIR}/${xml}")
  if(NOT EXISTS "${src}")
    message(FATAL_ERROR "face cascade ${src} not found: install opencv-data (toolchains/install-deps.sh) "
                        "or set BACKREACH_OPENCV_DATA_DIR")
  endif()
  set(out "${CMAKE_CURRENT_BINARY_DIR}/cascade_${symbol}.cpp")
  add_custom_command(OUTPUT "${out}"
    COMMAND Python3::Interpreter "${CMAKE_CURRENT_SOURCE_DIR}/cascade_to_cpp.py" "${src}" ${symbol} "${out}"
    DEPENDS "${src}" "${CMAKE_CURRENT_SOURCE_DIR}/cascade_to_cpp.py"
    COMMENT "Converting face cascade ${xml}" VERBATIM)
  list(APPEND _face_generated "${out}")
endforeach()

add_library(rt_face_cascades STATIC ${_face_generated})
target_link_libraries(rt_face_cascades PUBLIC fw_flags)

add_library(rt_face STATIC cascade_detector.cpp one_euro.cpp head_pose.cpp face_tracker.cpp face_service.cpp)
find_package(Threads REQUIRED)
target_link_libraries(rt_face PUBLIC rt_face_cascades hal fw_base Threads::Threads)
