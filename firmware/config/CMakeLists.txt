# fw_config: the TOML configuration file (config_file.hpp, CONFIG.md). toml++ is used header-only with
# TOML_EXCEPTIONS=0 inside config_file.cpp alone, so no library is linked and the arm64 cross build needs only
# the (architecture-independent) headers: Debian's libtomlplusplus-dev for either architecture provides them.
find_path(TOMLPLUSPLUS_INCLUDE_DIR toml++/toml.h PATHS /usr/include NO_CMAKE_FIND_ROOT_PATH REQUIRED)
add_library(fw_config STATIC config_file.cpp toml_syntax.cpp last_good.cpp start_cause.cpp)
target_include_directories(fw_config SYSTEM PRIVATE ${TOMLPLUSPLUS_INCLUDE_DIR})
# The settings are plain values (config_file.hpp): the loader links the pipeline's parameter check only, no
# board, driver or renderer (tests/firmware/config checks that test_config needs no libEGL and no libusb).
target_link_libraries(fw_config PUBLIC fw_flags fw_base hal rt_params)
