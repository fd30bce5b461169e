# fw_io: file formats for the maintainer tools (PCD point clouds, PGM/PNG depth and grey images).
# Host-tool code: heap use is fine here, exceptions and RTTI are not (fw_flags).
add_library(fw_io STATIC
  io_error.cpp
  lzf.cpp
  pcd.cpp
  pgm.cpp
  png.cpp
  depth_image.cpp)
target_link_libraries(fw_io PUBLIC fw_flags fw_base ZLIB::ZLIB PkgConfig::SPNG)
