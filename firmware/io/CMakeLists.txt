# fw_io: file formats for the maintainer tools (PCD point clouds, PGM/PNG depth and grey images).
# Host-tool code: heap use is fine here, exceptions and RTTI are not (fw_flags).
add_library(fw_io STATIC
  file_bytes.cpp
  lzf.cpp
  pcd.cpp
  pgm.cpp
  png.cpp
  depth_image.cpp)
# LZF (PCD's binary_compressed) is Debian's liblzf (liblzf-dev); lzf.cpp maps its errors.
pkg_check_modules(LZF REQUIRED IMPORTED_TARGET liblzf)
target_link_libraries(fw_io PUBLIC fw_flags fw_base ZLIB::ZLIB PkgConfig::SPNG PRIVATE PkgConfig::LZF)
