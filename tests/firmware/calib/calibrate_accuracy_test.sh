#!/usr/bin/env bash
# The calibration's accuracy on the simulated board: the configured ToF pose is off the simulated kiosk's true
# one by a known offset (20 mm / 20 mm / 20 mm and 3, 2, 1.5 degrees: about 35 mm and 4 degrees in all), the
# sensor's noise is on, and the simulated installer holds a fingertip at 18 targets (a 3 x 3 grid at two depths
# behind the glass, 1 s each). The recovered pose must be within 3 mm and 0.5 degrees of the true one, and the
# hand spheres must land within 3 mm of where the hand really is (from about 40 mm before). If the calibration
# did nothing (the configured pose written back), truth_error would be the prior's 35 mm and the test fails.
# About 1,000 frames: seconds on the host, many minutes under emulation, so there it is skipped (the shorter
# calibrate_e2e runs the same procedure on every architecture, with looser bounds for its 8 targets).
# Usage: calibrate_accuracy_test.sh BACKREACH [EMULATOR...]
set -u
bin="$1"; shift
if [ $# -gt 0 ] && [ -n "$1" ]; then
  echo "skipped: the 18-target calibration runs about 1,000 frames of the pipeline, many minutes under $1"
  exit 77
fi
source "$(dirname "$0")/../cli/cli_lib.sh" "$bin" "$@"
source "$(dirname "$0")/calib_lib.sh"

off_pose_config "$tmp/off.toml" 20
out="$("${run[@]}" calibrate --config "$tmp/off.toml" --out "$tmp/cal.toml" --depth-guide 0.25,0.35 \
       --area 0.2,0.14 --grid 3,3 --hold 1.0 --sim-verify 12 2>"$tmp/err.txt")"; rc=$?
if [ "$rc" -eq 0 ] && grep -q '"ok":true' <<<"$out"; then ok "calibrates (exit 0)"; else
  bad "calibrates (exit $rc: $(tail -c 600 "$tmp/err.txt") $(head -c 600 <<<"$out"))"; fi
check targets "v == 18"
check prior_error_mm "v > 30"
check prior_error_deg "v > 3"
check truth_error_mm "v <= 3"
check truth_error_deg "v <= 0.5"
check contact_before_mean_mm "v > 25"
check contact_after_mean_mm "v <= 3"
check contact_frames "v >= 10"
expect "the written file passes config check" 0 "cal.toml: ok" -- config check "$tmp/cal.toml"
finish calibrate_accuracy
