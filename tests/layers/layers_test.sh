#!/usr/bin/env bash
# The layer test (ctest `layers`): this tree follows the layer rules (check_layers.sh exits 0), and the
# check does find breaks: on a copy of the tree with three injected ones (a HAL header including a driver,
# the application including a board-only driver, a pipeline stage including libusb) it must exit 1 and name
# each injected FILE:LINE.
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
src="${1:-$(cd "$here/../.." && pwd)}"
check="$here/check_layers.sh"
fail=0

echo "== this tree"
if ! bash "$check" "$src"; then echo "FAIL: the tree breaks the layer rules (above)"; fail=1; fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cp -r "$src/firmware" "$src/hal" "$src/drivers" "$src/rt_pipeline" "$src/render" "$tmp/"
inject() {  # FILE LINE-TEXT: appends the line, prints FILE:LINE
  echo "$2" >> "$tmp/$1"
  echo "$1:$(wc -l < "$tmp/$1")"
}
hal_file=$(cd "$tmp" && ls hal/*.hpp | head -n 1)
app_file=$(cd "$tmp" && ls firmware/app/*.cpp | head -n 1)
rt_file=$(cd "$tmp" && ls rt_pipeline/*.cpp | head -n 1)
want=(
  "$(inject "$hal_file" '#include "drivers/posix/posix_clock.hpp"')"
  "$(inject "$app_file" '#include "drivers/v4l2/v4l2_camera.hpp"')"
  "$(inject "$rt_file" '#include <libusb-1.0/libusb.h>')"
)
echo "== a copy with breaks injected at ${want[*]}"
out=$(bash "$check" "$tmp"); rc=$?
echo "$out"
if [ "$rc" -ne 1 ]; then echo "FAIL: the check exited $rc on injected breaks (1 expected)"; fail=1; fi
for w in "${want[@]}"; do
  grep -q "^$w: " <<<"$out" || { echo "FAIL: the injected break at $w is not reported"; fail=1; }
done
n=$(grep -c ': includes ' <<<"$out")
[ "$n" -eq 3 ] || { echo "FAIL: $n breaks reported on the copy, 3 injected"; fail=1; }
[ "$fail" -eq 0 ] && echo "layers: OK"
exit "$fail"
