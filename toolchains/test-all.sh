#!/usr/bin/env bash
# Builds backreach for the host and for arm64 (cross, multiarch) and runs the whole test suite on both;
# the arm64 tests run under qemu-aarch64 through CMAKE_CROSSCOMPILING_EMULATOR. Exits non-zero on any
# failure. Run toolchains/install-deps.sh first on a fresh machine.
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS="${JOBS:-$(nproc)}"
GEN=()
command -v ninja >/dev/null && GEN=(-G Ninja)

step() { printf '\n==== %s\n' "$*"; }

step "host: configure and build"
cmake -S . -B build "${GEN[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j "$JOBS"

step "arm64: configure and build (toolchains/aarch64-linux-gnu.cmake)"
cmake -S . -B build-arm64 "${GEN[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo --toolchain toolchains/aarch64-linux-gnu.cmake
cmake --build build-arm64 -j "$JOBS"
file build-arm64/bin/backreach

# The host suite includes cross_arch_replay, which needs both builds: here it must run, not skip.
step "host: tests (cross_arch_replay: recordings and black-box dumps replayed across x86-64 and arm64)"
(cd build && BACKREACH_CROSS_REQUIRED=1 ctest --output-on-failure -j "$JOBS")
step "arm64: tests under qemu-aarch64"
(cd build-arm64 && ctest --output-on-failure -j "$JOBS")
step "arm64: Debian package (contents, control, systemd unit)"
toolchains/package-check.sh build-arm64 arm64
step "all tests passed (host and arm64)"
