# Interfaces and plain value types only.
add_library(hal INTERFACE)
target_link_libraries(hal INTERFACE fw_flags fw_base)
