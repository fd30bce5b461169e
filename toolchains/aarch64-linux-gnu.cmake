# Cross-compiles backreach for the ARM64 kiosk with Debian's multiarch packages
# (toolchains/install-deps.sh installs g++-aarch64-linux-gnu, qemu-user-static and the :arm64 -dev packages).
#   cmake -S . -B build/arm64 --toolchain toolchains/aarch64-linux-gnu.cmake
# With a kiosk sysroot instead of multiarch, add -DCMAKE_SYSROOT=/path/to/sysroot.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)
# Floating-point rules (README "Floating-point rules"): aarch64 has fused multiply-add in its base ISA and
# GCC contracts a*b+c into it by default; off for everything this tree compiles, so that a kiosk's results
# are the bits an x86-64 desk gets (the fw_fp_rules target sets the same for each target).
set(CMAKE_C_FLAGS_INIT "-ffp-contract=off")
set(CMAKE_CXX_FLAGS_INIT "-ffp-contract=off")

# Debian has no aarch64-linux-gnu-pkg-config: point pkg-config at the arm64 .pc files only.
set(ENV{PKG_CONFIG_LIBDIR} "/usr/lib/aarch64-linux-gnu/pkgconfig:/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_PATH} "")

# ctest runs the arm64 test binaries under qemu. No -L: the arm64 ld.so is installed by multiarch, and
# with -L libusb_init spins forever.
find_program(BACKREACH_QEMU_AARCH64 NAMES qemu-aarch64-static qemu-aarch64 REQUIRED)
set(CMAKE_CROSSCOMPILING_EMULATOR "${BACKREACH_QEMU_AARCH64}")

# Programs (the compilers' helpers, qemu, bash) are the build machine's; libraries, headers and CMake
# packages only the target's. With multiarch (no sysroot, no CMAKE_FIND_ROOT_PATH) ONLY re-roots nothing and
# the searches take the aarch64-linux-gnu multiarch directories first (CMAKE_LIBRARY_ARCHITECTURE); with
# -DCMAKE_SYSROOT every library, header and package comes from the sysroot and never from the build host.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
