#!/usr/bin/env bash
# Builds backreach for the host and for arm64 (cross, multiarch) and runs the whole test suite on both;
# the arm64 tests run under qemu-aarch64 through CMAKE_CROSSCOMPILING_EMULATOR. Exits non-zero on any
# failure. Run toolchains/install-deps.sh first on a fresh machine.
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS="${JOBS:-$(nproc)}"
GEN=()
command -v ninja >/dev/null && GEN=(-G Ninja)

T0=$(date +%s)
step() { printf '\n==== [%4ds] %s\n' "$(( $(date +%s) - T0 ))" "$*"; }

# Compiler cache, keyed by each compilation's inputs (ccache's own hashing), kept outside the checkout so
# that a clean clone on the same machine rebuilds only what changed. BACKREACH_CCACHE=0 turns it off.
CACHE_ARGS=()
if [ "${BACKREACH_CCACHE:-1}" = "1" ] && command -v ccache >/dev/null; then
  export CCACHE_DIR="${CCACHE_DIR:-/var/cache/backreach/ccache}"
  # BASEDIR and NOHASHDIR: paths relative to the checkout and the build directory left out of the key (it
  # only names the directory in the debug information), so that a clone elsewhere hits the same entries.
  export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=true CCACHE_MAXSIZE="${CCACHE_MAXSIZE:-5G}"
  mkdir -p "$CCACHE_DIR" 2>/dev/null || true
  if [ -w "$CCACHE_DIR" ]; then
    CACHE_ARGS=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
    echo "compiler cache: $CCACHE_DIR"
  fi
fi
export BACKREACH_CACHE_ARGS="${CACHE_ARGS[*]}"

step "host: configure and build"
cmake -S . -B build "${GEN[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo "${CACHE_ARGS[@]}"
cmake --build build -j "$JOBS"

step "host: sanitizers (toolchains/sanitize.sh: ASan+UBSan unit tests, TSan threaded tests)"
toolchains/sanitize.sh .
step "host: fuzz targets over their corpus and a short bounded run each (toolchains/fuzz.sh)"
toolchains/fuzz.sh .

step "arm64: configure and build (toolchains/aarch64-linux-gnu.cmake)"
cmake -S . -B build-arm64 "${GEN[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo "${CACHE_ARGS[@]}" --toolchain toolchains/aarch64-linux-gnu.cmake
cmake --build build-arm64 -j "$JOBS"
file build-arm64/bin/backreach

# The host suite includes cross_arch_replay, which needs both builds: here it must run, not skip.
step "host: tests (cross_arch_replay: recordings and black-box dumps replayed across x86-64 and arm64)"
(cd build && BACKREACH_CROSS_REQUIRED=1 ctest --output-on-failure -j "$JOBS")
step "arm64: tests under qemu-aarch64"
(cd build-arm64 && ctest --output-on-failure -j "$JOBS")
step "arm64: Debian package (contents, control, systemd unit)"
toolchains/package-check.sh build-arm64 arm64
# The appliance: the arm64 disk image with this package installed by apt, booted in qemu-system-aarch64
# (TCG) against the real kernel's drivers and systemd (image/README section in README.md).
step "arm64: the virtual kiosk (image/system-test.sh: disk image, boot to READY=1, system checks)"
# About 5 min with the Debian base cached (image/build-image.sh keys it by its inputs); a cold cache first
# builds the base from the Debian mirror (about 10 min). BACKREACH_SYSTEM_TESTS=0 leaves it out (said so).
if [ "${BACKREACH_SYSTEM_TESTS:-1}" = "0" ]; then
  echo "skipped: the virtual kiosk, BACKREACH_SYSTEM_TESTS=0"
elif [ "$(id -u)" -ne 0 ]; then
  echo "skipped: the virtual kiosk's image build needs root (mmdebstrap --mode=root, chroot)"
else
  image/system-test.sh build-arm64
fi
step "all tests passed (host and arm64)"
[ -n "${CACHE_ARGS[*]}" ] && ccache --show-stats 2>/dev/null | grep -Ei "hit|miss" | head -4 || true
