#!/usr/bin/env bash
# The layer rules (README "Layers"; the design's shape) checked on every #include "..." of the firmware's
# sources: hal at the bottom; drivers, rt_pipeline and render on hal; the services; the application on HAL
# interfaces (never a driver or a board); the boards own the drivers; the maintainer tool may use anything.
# The framework (firmware/base/) and the dependency-free constants (firmware/config/capacities.hpp,
# firmware/config/kiosk_defaults.hpp) are usable from every layer. An area may include itself.
# Also: no libusb, V4L2, EGL/GLES/GBM or libgpiod header above the drivers (hal, rt_pipeline, the app).
#
# Usage: check_layers.sh [SOURCE_ROOT (default: this tree)]
# Prints every break as FILE:LINE: ..., and exits 1 if there is one (0 when clean).
set -uo pipefail
root="${1:-$(cd "$(dirname "$0")/../.." && pwd)}"
cd "$root" || exit 2

# The area of a path (the longest prefix that names one) in REPLY, or nothing for a path outside the firmware.
area_of() {
  REPLY=""
  case "$1" in
    firmware/base/*) REPLY=base ;;
    firmware/config/capacities.hpp | firmware/config/kiosk_defaults.hpp) REPLY=framework ;;
    firmware/config/*) REPLY=config ;;
    firmware/io/*) REPLY=io ;;
    firmware/log/*) REPLY=log ;;
    firmware/record/*) REPLY=record ;;
    firmware/calib/*) REPLY=calib ;;
    firmware/app/*) REPLY=app ;;
    firmware/boards/*) REPLY=boards ;;
    firmware/cli/*) REPLY=cli ;;
    hal/*) REPLY=hal ;;
    drivers/*) REPLY=drivers ;;
    rt_pipeline/*) REPLY=rt_pipeline ;;
    render/*) REPLY=render ;;
    *) ;;
  esac
}

# What each area may include besides itself and the framework.
declare -A ALLOWED=(
  [base]=""
  [framework]="hal"
  [hal]=""
  [io]="hal"
  [drivers]="hal"
  [rt_pipeline]="hal"
  [render]="hal rt_pipeline io"
  [log]="hal rt_pipeline"
  [record]="hal rt_pipeline io"
  [calib]="hal rt_pipeline io"
  [config]="hal rt_pipeline drivers boards io"
  [app]="hal rt_pipeline render io log record calib config"
  [boards]="hal drivers rt_pipeline render io log record calib config app"
  [cli]="hal drivers rt_pipeline render io log record calib config app boards"
)
# Known, reasoned exceptions (FILE INCLUDED): each one is a debt, not a rule.
declare -A EXCEPTIONS=(
  # The host's simulated viewer draws the published scene (a desk tool beside the simulated camera).
  ["drivers/sim/sim_viewer.hpp rt_pipeline/scene.hpp"]=1
  # Replay paces the recorded frames on the host's monotonic clock.
  ["firmware/record/replay.hpp drivers/posix/posix_clock.hpp"]=1
)
# System headers that belong behind the HAL (drivers only): none in these areas.
NO_DEVICE_HEADERS=" hal rt_pipeline app "
DEVICE_HEADERS='^(libusb|libusb-1\.0/|linux/videodev2\.h|EGL/|GLES[0-9]*/|gbm\.h|gpiod\.h|libudev\.h)'

breaks=0
files=0
declare -A seen=()
while IFS= read -r hit; do
  f="${hit%%:*}"; rest="${hit#*:}"; line="${rest%%:*}"; text="${rest#*:}"
  area_of "$f"; from=$REPLY
  [ -n "$from" ] || continue
  [ -n "${seen[$f]:-}" ] || { seen[$f]=1; files=$((files + 1)); }
  if [[ "$text" =~ ^[[:space:]]*#[[:space:]]*include[[:space:]]*\"([^\"]+)\" ]]; then
    inc="${BASH_REMATCH[1]}"
    [[ "$inc" == */* ]] || continue  # a file beside this one
    area_of "$inc"; to=$REPLY
    [ -n "$to" ] || continue           # not a path of this tree
    [ "$to" = "$from" ] || [ "$to" = base ] || [ "$to" = framework ] && continue
    [[ " ${ALLOWED[$from]} " == *" $to "* ]] && continue
    [ -n "${EXCEPTIONS["$f $inc"]:-}" ] && continue
    echo "$f:$line: includes \"$inc\": $from may not include $to (allowed: ${ALLOWED[$from]:-the framework only})"
    breaks=$((breaks + 1))
  elif [[ "$text" =~ ^[[:space:]]*#[[:space:]]*include[[:space:]]*\<([^\>]+)\> ]]; then
    inc="${BASH_REMATCH[1]}"
    if [[ "$NO_DEVICE_HEADERS" == *" $from "* ]] && [[ "$inc" =~ $DEVICE_HEADERS ]]; then
      echo "$f:$line: includes <$inc>: device library headers stay in drivers (and render, boards), not in $from"
      breaks=$((breaks + 1))
    fi
  fi
done < <(grep -rnE --include='*.cpp' --include='*.hpp' --include='*.h' --include='*.c' \
           '^[[:space:]]*#[[:space:]]*include' firmware hal drivers rt_pipeline render | sort -t: -k1,1 -k2,2n)

if [ "$files" -eq 0 ]; then
  echo "check_layers: no source files under $root" >&2
  exit 2
fi
if [ "$breaks" -ne 0 ]; then
  echo "check_layers: $breaks layer break(s) in $files files with includes"
  exit 1
fi
echo "check_layers: $files files with includes, no layer break (${#EXCEPTIONS[@]} known exceptions)"
