#!/usr/bin/env bash
# `backreach calibrate` on the simulated board end to end: the configured ToF pose is off the simulated
# kiosk's true one by a known offset (20 mm / 20 mm / 20 mm and 3, 2, 1.5 degrees), the simulated installer
# holds a fingertip at each target (sensor noise on), and the recovered pose, the hand spheres' contact error
# before and after, the written file (config check) and the refusals are checked.
# Usage: calibrate_e2e_test.sh BACKREACH [EMULATOR...]  (the calibration itself)
set -u
bin="$1"; shift
source "$(dirname "$0")/../cli/cli_lib.sh" "$bin" "$@"
source "$(dirname "$0")/calib_lib.sh"

off_pose_config "$tmp/off.toml" 10

# The calibration itself: 8 targets at two depths (a depth guide at 0.25 and 0.35 m), 0.3 s holds with one stray
# frame dropped, the model hand's finger radius (9.5 mm), replacing the file on a yes: 139 frames in all.
out="$(echo y | "${run[@]}" calibrate --config "$tmp/off.toml" --out "$tmp/off.toml" --depth-guide 0.25,0.35 \
       --area 0.2,0.14 --grid 2,2 --hold 0.3 --strays 1 --finger-radius-mm 9.5 --sim-verify 12 2>"$tmp/err.txt")"; rc=$?
if [ "$rc" -eq 0 ] && grep -q '"ok":true' <<<"$out"; then ok "calibrates (exit 0)"; else
  bad "calibrates (exit $rc: $(head -c 600 "$tmp/err.txt") $(head -c 600 <<<"$out"))"; fi
# The starting pose really was off: about 35 mm and 4 degrees.
check prior_error_mm "v > 30"
check prior_error_deg "v > 3"
# Recovered against the truth. 8 short holds keep this run short for emulation (seed 1: 2.4 mm, 0.30 deg; seeds
# 2 and 3: 1.0 mm 0.46 deg, 1.7 mm 0.58 deg), so its bounds are looser than the goal; test_calib_sim asserts
# 3 mm and 0.5 degrees on every architecture with 12 targets, calibrate_accuracy on the host with 18.
check truth_error_mm "v < 4"
check truth_error_deg "v < 1.0"
check rms_mm "v < 5"
# The hand spheres: far off the hand before, within a few millimetres after.
check contact_before_mean_mm "v > 25"
check contact_after_mean_mm "v < 4"
check contact_frames "v >= 10"
grep -q "RMS residual" "$tmp/err.txt" && ok "console: the report" || bad "console: the report"
grep -q "target  8 taken" "$tmp/err.txt" && ok "console: progress per target" || bad "console: progress per target"
grep -q "replace it with the calibration" "$tmp/err.txt" && ok "asked before replacing" || bad "asked before replacing"
expect "the written file passes config check" 0 "off.toml: ok" -- config check "$tmp/off.toml"
expect "and holds the new pose" 0 "rotation_deg = \[5[45]\.[0-9]+" -- config show "$tmp/off.toml"
ls "$tmp"/off.toml.tmp* >/dev/null 2>&1 && bad "no temporary file is left" || ok "no temporary file is left"

finish calibrate_e2e
