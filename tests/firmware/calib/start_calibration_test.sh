#!/usr/bin/env bash
# The installer's calibration at start-up (`[calibration] on_start = true`) on the simulated board: before
# the game, `backreach run` calibrates the simulated ToF camera with the simulated installer's hand (the
# configured pose off the simulated kiosk's true one by a known offset, sensor noise on), logs the report,
# writes the calibrated configuration (which `config check` accepts, with the new pose near the truth and
# on_start = false), leaves the configuration itself alone, and goes on to the game's frames with the
# configured pose. Refusals (targets out of the camera's view; the output being the configuration itself)
# are logged and the game starts anyway.
# Usage: start_calibration_test.sh BACKREACH [EMULATOR...]
set -u
bin="$1"; shift
source "$(dirname "$0")/../cli/cli_lib.sh" "$bin" "$@"
source "$(dirname "$0")/calib_lib.sh"
# The game's frames after a calibration: few, the run is sized for emulation (a refused one runs 1).
base=(run --board sim --unpaced --no-journal --no-log --rt-priority 0 --no-mlock)
state=(--state-dir "$tmp/state")
mkdir -p "$tmp/state"

# The true pose is the simulated kiosk's: position [0, 0.24, 0.04], rotation [55, 0, 0]; this one is about
# 35 mm and 4 degrees off. 8 targets (2 x 2 at 0.25 and 0.35 m), 0.3 s holds with one stray frame dropped,
# the model hand's finger radius: the setting calibrate_e2e_test.sh uses, sized for emulation.
conf() {  # FILE OUTPUT [NEAR FAR [COLUMNS]]
  cat > "$1" <<TOML
$off_pose
[pipeline]
background_frames = 10
[calibration]
on_start = true
output = "$2"
columns = ${5:-2}
rows = 2
depth_near_m = ${3:-0.25}
depth_far_m = ${4:-0.35}
width_m = 0.2
height_m = 0.14
hold_s = 0.3
strays = 1
finger_radius_mm = 9.5
TOML
}

# 1. Calibrated before the game.
conf "$tmp/kiosk.toml" "$tmp/calibrated.toml"
sum_before="$(cksum < "$tmp/kiosk.toml")"
out="$("${run[@]}" "${base[@]}" --frames 5 "${state[@]}" --config "$tmp/kiosk.toml" 2>"$tmp/err1")"; rc=$?
[ $rc -eq 0 ] && ok "run with on_start (exit 0)" || bad "run with on_start (exit $rc: $(tail -5 "$tmp/err1"))"
grep -q "calibration: target 8/8 taken" "$tmp/err1" && ok "progress per target in the log" || bad "progress: $(head -c 600 "$tmp/err1")"
grep -qE "calibration: 8 targets, RMS residual [0-4]\.[0-9]+ mm, worst [0-9.]+ mm" "$tmp/err1" \
  && ok "the report: RMS under 5 mm" || bad "report: $(grep calibration: "$tmp/err1" | tail -4)"
grep -qE "calibration: configured .*\(moved [0-9.]+ mm, turned [0-9.]+ deg\)" "$tmp/err1" \
  && ok "the report: the difference from the configured pose" || bad "difference line"
grep -q "calibration: wrote $tmp/calibrated.toml" "$tmp/err1" && ok "the log names the written file" || bad "wrote line"
grep -q "the game starts with the configured camera.pose" "$tmp/err1" && ok "the log says which pose the game uses" \
  || bad "pose notice"
[ "$(cksum < "$tmp/kiosk.toml")" = "$sum_before" ] && ok "the configuration itself is untouched" || bad "configuration changed"
ls "$tmp"/calibrated.toml.tmp* >/dev/null 2>&1 && bad "a temporary file is left" || ok "no temporary file is left"
expect "config check accepts the written file" 0 "calibrated.toml: ok" -- config check "$tmp/calibrated.toml"
# The written pose against the truth: 8 short holds (seed 1 of calibrate_e2e_test.sh: 2.4 mm, 0.30 deg), so
# the bounds are that test's (4 mm, 1 degree), far inside the configured pose's 35 mm and 4 degrees.
if python3 - "$tmp/calibrated.toml" <<'PY'
import math, sys, tomllib
c = tomllib.load(open(sys.argv[1], "rb"))
p, r = c["camera"]["pose"]["position_m"], c["camera"]["pose"]["rotation_deg"]
dp = math.dist(p, [0.0, 0.24, 0.04]) * 1e3
dr = max(abs(a - b) for a, b in zip(r, [55.0, 0.0, 0.0]))
print(f"  calibrated pose {p} {r}: {dp:.1f} mm, {dr:.2f} deg (largest angle) from the truth")
sys.exit(0 if dp < 4 and dr < 1.0 and c["calibration"]["on_start"] is False else 1)
PY
then ok "the written pose is within 4 mm and 1 degree of the truth; on_start = false there"
else bad "the written pose or on_start"; fi
frames="$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["frames"])' "$out" 2>/dev/null)"
[ "${frames:-0}" -ge 5 ] && ok "the game ran its frames after the calibration ($frames)" || bad "game frames: ${frames:-none}"

# 2. Targets on the glass (3 x 2): the simulated kiosk's camera does not see it; refused, the game starts anyway.
conf "$tmp/glass.toml" "$tmp/glass-cal.toml" 0 0 3
out="$("${run[@]}" "${base[@]}" --frames 1 "${state[@]}" --config "$tmp/glass.toml" 2>"$tmp/err2")"; rc=$?
grep -q "calibration: refused: target 1 .* is outside the ToF camera's view as configured; mount a depth guide" "$tmp/err2" \
  && ok "refused with its message (targets out of view)" || bad "out-of-view refusal: $(grep calibration "$tmp/err2")"
[ $rc -eq 0 ] && [ ! -e "$tmp/glass-cal.toml" ] && ok "the game starts anyway, nothing written" || bad "after refusal (exit $rc)"

# 3. The output naming the configuration itself: never written over.
conf "$tmp/self.toml" "$tmp/self.toml"
sum_before="$(cksum < "$tmp/self.toml")"
"${run[@]}" "${base[@]}" --frames 1 "${state[@]}" --config "$tmp/self.toml" >/dev/null 2>"$tmp/err3"; rc=$?
grep -q "is the configuration itself: it is never overwritten" "$tmp/err3" && ok "refuses to write over the configuration" \
  || bad "self refusal: $(grep calibration "$tmp/err3")"
[ $rc -eq 0 ] && [ "$(cksum < "$tmp/self.toml")" = "$sum_before" ] && ok "the game starts, the configuration untouched" \
  || bad "after self refusal (exit $rc)"

finish start_calibration
