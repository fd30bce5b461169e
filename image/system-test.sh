#!/usr/bin/env bash
# The virtual kiosk's system tests: packages the arm64 build (cpack -G DEB), builds the disk image with that
# package installed by apt (image/build-image.sh; the Debian base comes from its cache), boots it in
# qemu-system-aarch64 and runs the checks (image/vm.py test). Usage: image/system-test.sh [BUILD_DIR]
# (default build-arm64, already built). The whole run is bounded by BACKREACH_SYSTEM_TEST_BUDGET seconds
# (default 960); a cold base cache adds its build time, reported separately.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
build="$(realpath "${1:-$repo/build-arm64}")"
budget="${BACKREACH_SYSTEM_TEST_BUDGET:-960}"
T0=$(date +%s)
for tool in mmdebstrap qemu-system-aarch64 sfdisk mkfs.ext4; do
  command -v "$tool" >/dev/null || { echo "system-test: $tool missing (toolchains/install-deps.sh)"; exit 1; }
done
[ "$(id -u)" -eq 0 ] || { echo "system-test: needs root (mmdebstrap --mode=root, chroot)"; exit 1; }
(cd "$build" && rm -f backreach_*_arm64.deb && cpack -G DEB >/dev/null)
deb=$(ls "$build"/backreach_*_arm64.deb)
echo "system-test: package $deb"
# The base image (no firmware) first, outside the budget when it is not cached yet.
tb=$(date +%s)
"$repo/image/build-image.sh" --base-only
base_s=$(( $(date +%s) - tb ))
out="$build/image"
ti=$(date +%s)
gadget="$build/bin/backreach-tof-gadget"
[ -x "$gadget" ] || { echo "system-test: $gadget missing (the arm64 build makes it)"; exit 1; }
# The UVC depth camera streams the shared SR305 frames; without them the image has no UVC camera and the
# agent says the checks are skipped.
frames="${BACKREACH_DATA_DIR:-$repo/../shared/data}/sr305-hands/20210326-230536"
uvc=()
if ls "$frames"/*.pgm >/dev/null 2>&1; then
  [ -x "$build/bin/backreach-uvc-camera" ] || { echo "system-test: $build/bin/backreach-uvc-camera missing"; exit 1; }
  uvc=(BACKREACH_UVC_CAMERA="$build/bin/backreach-uvc-camera" BACKREACH_UVC_FRAMES="$frames")
else
  echo "system-test: no SR305 frames at $frames: the image gets no UVC depth camera (its checks are skipped)"
fi
env BACKREACH_TOF_GADGET="$gadget" "${uvc[@]}" "$repo/image/build-image.sh" "$deb" "$out"
image_s=$(( $(date +%s) - ti ))
left=$(( budget - ( $(date +%s) - T0 - base_s ) ))
[ "$left" -gt 120 ] || { echo "system-test: no time left for the virtual kiosk ($left s of $budget s)"; exit 1; }
tv=$(date +%s)
rc=0
timeout -k 10 "$left" python3 "$repo/image/vm.py" test "$out" --out "$out/run" --total-timeout $(( left - 15 )) || rc=$?
echo "system-test: base $base_s s (cached when ~0), image $image_s s, virtual kiosk $(( $(date +%s) - tv )) s, total $(( $(date +%s) - T0 )) s: rc $rc"
exit $rc
