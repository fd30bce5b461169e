#!/usr/bin/env bash
# Installs everything backreach needs to build (host and arm64 cross) and test, on Debian 12.
# Idempotent; run as root (or with sudo available).
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive

HOST_PKGS=(
  build-essential cmake pkg-config ninja-build ccache file python3
  libeigen3-dev zlib1g-dev libzstd-dev libspng-dev liblzf-dev
  googletest libgtest-dev libgmock-dev libbenchmark-dev libnanoflann-dev
  libsystemd-dev libgpiod-dev libusb-1.0-0-dev dpkg-dev
  umockdev libumockdev-dev
  libegl-dev libgles-dev libegl-mesa0 libgl1-mesa-dri libgbm-dev libdrm-dev
  opencv-data libtomlplusplus-dev systemd
  chromium fonts-dejavu-core fonts-liberation
  clang llvm libclang-rt-14-dev ccache
  clang-format-14 git
)
CROSS_PKGS=(
  g++-aarch64-linux-gnu qemu-user-static
  zlib1g-dev:arm64 libzstd-dev:arm64 libspng-dev:arm64 liblzf-dev:arm64 libbenchmark-dev:arm64
  libsystemd-dev:arm64 libgpiod-dev:arm64 libusb-1.0-0-dev:arm64
  libumockdev-dev:arm64 libumockdev0:arm64
  libegl-dev:arm64 libgles-dev:arm64 libegl-mesa0:arm64 libgl1-mesa-dri:arm64 libgbm-dev:arm64 libdrm-dev:arm64
)

if ! dpkg --print-foreign-architectures | grep -qx arm64; then
  echo "[install] enabling the arm64 multiarch architecture"
  $SUDO dpkg --add-architecture arm64
fi
# Box2D is built from Debian's source package with the project's floating-point rules
# (rt_pipeline/physics/box2d.cmake): a deb-src line for the same archive as the binary packages.
SRC_LIST=/etc/apt/sources.list.d/backreach-src.sources
if ! grep -rqs '^Types:.*deb-src\|^deb-src ' /etc/apt/sources.list /etc/apt/sources.list.d/; then
  echo "[install] adding Debian source packages: $SRC_LIST"
  $SUDO tee "$SRC_LIST" >/dev/null <<'EOF_SRC'
# Source packages (deb-src) for the project's own builds of third-party code (toolchains/install-deps.sh).
Types: deb-src
URIs: http://deb.debian.org/debian
Suites: bookworm
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF_SRC
fi
echo "[install] apt-get update"
$SUDO apt-get update -qq
echo "[install] host packages: ${HOST_PKGS[*]}"
$SUDO apt-get install -y -qq --no-install-recommends "${HOST_PKGS[@]}" >/dev/null
# The Box2D source, fetched once into a cache keyed by its source version (CMake builds it per build tree).
BOX2D_SRC_VERSION=2.4.1-3
BOX2D_CACHE=/var/cache/backreach/box2d-$BOX2D_SRC_VERSION
if [ ! -f "$BOX2D_CACHE/box2d-2.4.1/include/box2d/b2_math.h" ]; then
  echo "[install] Box2D source package $BOX2D_SRC_VERSION -> $BOX2D_CACHE"
  $SUDO mkdir -p "$BOX2D_CACHE"
  (cd "$BOX2D_CACHE" && $SUDO apt-get source -qq "box2d=$BOX2D_SRC_VERSION" >/dev/null)
fi
if [ "${BACKREACH_NO_CROSS:-0}" != "1" ]; then
  echo "[install] arm64 cross packages: ${CROSS_PKGS[*]}"
  $SUDO apt-get install -y -qq --no-install-recommends "${CROSS_PKGS[@]}" >/dev/null
  # umockdev's LD_PRELOAD library for arm64 (the umockdev package cannot be co-installed for two
  # architectures): the device-emulation tests preload it into the arm64 test binaries under qemu.
  UMOCKDEV_ARM64_PRELOAD=/usr/lib/aarch64-linux-gnu/libumockdev-preload.so.0
  if [ ! -f "$UMOCKDEV_ARM64_PRELOAD" ]; then
    echo "[install] arm64 umockdev preload -> $UMOCKDEV_ARM64_PRELOAD"
    tmp=$(mktemp -d)
    (cd "$tmp" && apt-get download -qq umockdev:arm64 && dpkg-deb -x umockdev_*_arm64.deb x)
    $SUDO install -D -m 0644 "$tmp"/x/usr/lib/aarch64-linux-gnu/libumockdev-preload.so.0.0.0 "$UMOCKDEV_ARM64_PRELOAD"
    rm -rf "$tmp"
  fi
fi
# The flashable image and the virtual kiosk (image/): mmdebstrap runs the arm64 maintainer scripts through
# qemu-user, which binfmt_misc must know; qemu-system-aarch64 boots the image.
IMAGE_PKGS=(mmdebstrap arch-test qemu-system-arm qemu-user-static binfmt-support e2fsprogs fdisk)
if [ "${BACKREACH_NO_IMAGE:-0}" != "1" ]; then
  echo "[install] image packages: ${IMAGE_PKGS[*]}"
  $SUDO apt-get install -y -qq --no-install-recommends "${IMAGE_PKGS[@]}" >/dev/null
  if [ ! -e /proc/sys/fs/binfmt_misc/status ]; then
    echo "[install] mounting binfmt_misc"
    $SUDO mount -t binfmt_misc binfmt_misc /proc/sys/fs/binfmt_misc || true
  fi
  if [ ! -e /proc/sys/fs/binfmt_misc/qemu-aarch64 ]; then
    echo "[install] registering qemu-aarch64 with binfmt_misc"
    $SUDO update-binfmts --enable qemu-aarch64 || true
  fi
fi
echo "[install] done"
