#!/usr/bin/env bash
# The configuration loader links no board: config_links_test.sh TEST_CONFIG TEST_CONFIG.links CONTROL CONTROL.links
# A .links file is a test binary's link closure (tests/firmware/config/CMakeLists.txt); the binaries' NEEDED entries are
# read with readelf. TEST_CONFIG must name no board, driver, renderer, EGL, libusb or Box2D; CONTROL (a test
# that links the boards) must be flagged, so the check is seen to fail where it should.
set -u
forbidden_targets='^(fw_boards|fw_app|render|drivers_[a-z0-9_]+|rt_physics|rt_face|PkgConfig::[A-Za-z0-9_]+)$'
forbidden_files='(libEGL|libGLESv2|libgbm|libdrm|libusb|libbox2d|libv4l)'

# Prints what of the forbidden a binary and its closure hold; nothing when clean.
offences() {
  local bin=$1 links=$2
  grep -E "$forbidden_targets" "$links" | sed 's/^/links target /'
  grep -E "$forbidden_files" "$links" | sed 's/^/links file /'
  readelf -d "$bin" | grep NEEDED | grep -E "$forbidden_files" | sed 's/^/needs /'
}

for f in "$1" "$2" "$3" "$4"; do
  [ -e "$f" ] || { echo "missing: $f"; exit 1; }
done
command -v readelf >/dev/null || { echo "readelf not found"; exit 1; }
[ "$(grep -c . "$2")" -ge 2 ] || { echo "$2: an empty closure"; exit 1; }
bad=$(offences "$1" "$2")
control=$(offences "$3" "$4")
rc=0
if [ -n "$bad" ]; then
  echo "$(basename "$1") links what the configuration must not:"
  echo "$bad"
  rc=1
else
  echo "$(basename "$1"): $(grep -c . "$2") targets and libraries in its link closure, none of a board; NEEDED:" \
       $(readelf -d "$1" | sed -n 's/.*NEEDED.*\[\(.*\)\]/\1/p')
fi
if [ -z "$control" ]; then
  echo "the check flags nothing in $(basename "$3"), which links the boards: it cannot fail"
  rc=1
else
  echo "control $(basename "$3") is flagged ($(echo "$control" | wc -l) entries), as it must be"
fi
exit $rc
