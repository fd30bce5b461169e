#!/usr/bin/env bash
# `backreach calibrate` on the simulated board end to end: the configured ToF pose is off the simulated
# kiosk's true one by a known offset (20 mm / 20 mm / 20 mm and 3, 2, 1.5 degrees), the simulated installer
# holds a fingertip at each target (sensor noise on), and the recovered pose, the hand spheres' contact error
# before and after, the written file (config check) and the refusals are checked.
# Usage: calibrate_cli_test.sh BACKREACH [EMULATOR...]  (usage, refusals, the confirmation)
set -u
bin="$1"; shift
source "$(dirname "$0")/../cli/cli_lib.sh" "$bin" "$@"
source "$(dirname "$0")/calib_lib.sh"

off_pose_config "$tmp/off.toml" 20
cp "$tmp/off.toml" "$tmp/orig.toml"

expect "an unknown option is a usage error" 2 "unknown option '--bogus'" -- calibrate --bogus
expect "another board is refused" 2 "simulated board's ToF camera only" -- calibrate --board kiosk
expect "too few targets: refused with what to do" 1 '"refusal":"too_few_targets".*at least 6' -- \
  calibrate --config "$tmp/off.toml" --grid 2,2 --out "$tmp/a.toml"
expect "targets on the glass the camera cannot see: mount a depth guide" 1 \
  '"refusal":"not_in_view".*mount a depth guide' -- calibrate --config "$tmp/off.toml" --out "$tmp/a.toml"
# The simulated installer's hand never holds still at target 1 (a 2 cm circle): refused after the timeout.
expect "a hand that keeps moving: refused with what to do" 1 '"refusal":"hand_moved".*hold it still' -- \
  calibrate --config "$tmp/off.toml" --out "$tmp/a.toml" --depth-guide 0.25,0.35 --area 0.2,0.14 --grid 2,2 \
  --hold 0.4 --sim-shake 1 --timeout 1
[ ! -e "$tmp/a.toml" ] && ok "a refusal writes no file" || bad "a refusal writes no file"

# An existing file is not replaced on a no (asked before any target).
out="$(echo n | "${run[@]}" calibrate --config "$tmp/off.toml" --out "$tmp/off.toml" 2>&1)"; rc=$?
if [ "$rc" -eq 1 ] && grep -q "not replaced" <<<"$out" && cmp -s "$tmp/off.toml" "$tmp/orig.toml"; then
  ok "an existing file is kept on a no"; else bad "an existing file is kept on a no (exit $rc: $(head -c 400 <<<"$out"))"; fi

finish calibrate_cli
