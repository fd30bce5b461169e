# render: the EGL / OpenGL ES 3 anaglyph renderer (surfaceless Mesa on a host or in CI, GBM/KMS on the kiosk).
pkg_check_modules(EGL REQUIRED IMPORTED_TARGET egl)
pkg_check_modules(GLESV2 REQUIRED IMPORTED_TARGET glesv2)
pkg_check_modules(GBM REQUIRED IMPORTED_TARGET gbm)
pkg_check_modules(LIBDRM REQUIRED IMPORTED_TARGET libdrm)

add_library(render STATIC
  error.cpp
  projection.cpp
  anaglyph.cpp
  font5x7.cpp
  egl_headless.cpp
  kms_surface.cpp
  renderer.cpp
  y4m_writer.cpp
  standin.cpp
  contact_sheet.cpp)
# fw_io: the contact sheet (contact_sheet.cpp) writes its PNG with fw::io::writePng.
target_link_libraries(render PUBLIC fw_flags fw_base fw_io hal rt_pipeline PkgConfig::EGL PkgConfig::GLESV2
                             PRIVATE PkgConfig::GBM PkgConfig::LIBDRM)
