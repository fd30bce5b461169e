#!/usr/bin/env bash
# `backreach calibrate --webcam` on a recorded stream (--frames): frames synthesised from a labelled photo of
# the data set (make_webcam_stations.py) where a webcam 30 mm right, 80 mm up and 10 mm behind the display's
# centre (the configured one: [0, 0.20, 0]) sees the viewer's head at 0.6 and 1.1 m on the display's axis.
# The face tracker's head positions give the webcam's pose; the new file holds it, within a few centimetres
# of the truth, and `config check` accepts it; the configuration itself is left alone. Refusals exit 1 with
# their message: stations too close together, no face in the frames, --out naming the configuration, an
# existing --out without a yes.
# Usage: calibrate_webcam_test.sh BACKREACH DATA_DIR [EMULATOR...]
set -u
bin="$1"; data="$2"; shift 2
source "$(dirname "$0")/../cli/cli_lib.sh" "$bin" "$@"
face="$data/faces/pgm/2008_002506.pgm"
[ -r "$face" ] || { echo "skipped: no $face (the data set's faces)"; exit 77; }
here="$(dirname "$0")"

# The kiosk's webcam at 640 x 480 (60 degrees across), frames of the largest labelled face (109 px at 329,78);
# the alt cascade's box is 1.16 times the labelled one on it at both stations (measured with backreach face
# --json on the pasted frames).
python3 "$here/make_webcam_stations.py" "$face" 329 78 109 1.16 "$tmp/st" 0.03,0.08,0.01 0.6,1.1 12 640 480 554.26 \
  || { bad "synthesising the frames"; finish calibrate_webcam; exit; }
cat > "$tmp/kiosk.toml" <<TOML
[webcam.intrinsics]
width = 640
height = 480
fx = 554.26
fy = 554.26
cx = 319.5
cy = 239.5
TOML
sum_before="$(cksum < "$tmp/kiosk.toml")"
cal=(calibrate --webcam --config "$tmp/kiosk.toml" --stations 0.6,1.1 --readings 10)

out="$("${run[@]}" "${cal[@]}" --frames "$tmp/st" --out "$tmp/webcam.toml" 2>"$tmp/err1")"; rc=$?
[ $rc -eq 0 ] && ok "calibrate --webcam on the recorded stations (exit 0)" || bad "exit $rc: $(tail -5 "$tmp/err1")"
grep -q "calibrate: station 2/2: stand on the display's axis 1.10 m" "$tmp/err1" && ok "prompts each station" \
  || bad "prompt: $(head -c 400 "$tmp/err1")"
grep -qE "calibrate: webcam.pose position_m = \[" "$tmp/err1" && ok "prints the pose" || bad "pose line"
grep -q "calibrate: wrote $tmp/webcam.toml" "$tmp/err1" && ok "names the written file" || bad "wrote line"
[ "$(cksum < "$tmp/kiosk.toml")" = "$sum_before" ] && ok "the configuration itself is untouched" || bad "configuration changed"
ls "$tmp"/webcam.toml.tmp.* >/dev/null 2>&1 && bad "a temporary file is left" || ok "no temporary file is left"
expect "config check accepts the written file" 0 "webcam.toml: ok" -- config check "$tmp/webcam.toml"
# The README's goal: the position to a few centimetres (the face box's own bias moves it a little).
if python3 - "$tmp/webcam.toml" "$out" <<'PY'
import json, math, sys, tomllib
c = tomllib.load(open(sys.argv[1], "rb"))
p = c["webcam"]["pose"]["position_m"]
j = json.loads(sys.argv[2])
d = math.dist(p, [0.03, 0.08, 0.01]) * 1e3
print(f"  webcam position {p}: {d:.1f} mm from the truth (configured: 122 mm); scale {j['scale']:.3f}, "
      f"RMS {j['rms_mm']:.1f} mm over {j['readings']} readings")
sys.exit(0 if d < 40 and j["ok"] and j["readings"] == 20 else 1)
PY
then ok "the position within 4 cm of the truth"; else bad "the written position"; fi

# Refusals.
expect "stations too close together: refused" 1 "refused: .*" -- "${cal[@]/0.6,1.1/0.6,0.65}" --frames "$tmp/st" \
  --out "$tmp/close.toml"
[ ! -e "$tmp/close.toml" ] && ok "nothing written after the refusal" || bad "a file after the refusal"
mkdir -p "$tmp/empty/station_1" "$tmp/empty/station_2"
python3 - "$tmp/empty" <<'PY'
import sys
for s in (1, 2):
    with open(f"{sys.argv[1]}/station_{s}/frame_000.pgm", "wb") as f:
        f.write(b"P5\n640 480\n255\n" + bytes([118]) * (640 * 480))
PY
expect "no face in the frames: refused" 1 "refused: " -- "${cal[@]}" --frames "$tmp/empty" --out "$tmp/none.toml"
expect "--out naming the configuration: refused" 1 "is the configuration itself: it is never overwritten" -- \
  "${cal[@]}" --frames "$tmp/st" --out "$tmp/kiosk.toml"
[ "$(cksum < "$tmp/kiosk.toml")" = "$sum_before" ] && ok "the configuration still untouched" || bad "configuration changed"
sum_w="$(cksum < "$tmp/webcam.toml")"
out="$(echo n | "${run[@]}" "${cal[@]}" --frames "$tmp/st" --out "$tmp/webcam.toml" 2>&1)"; rc=$?
[ $rc -eq 1 ] && grep -q "not replaced; nothing done" <<<"$out" && [ "$(cksum < "$tmp/webcam.toml")" = "$sum_w" ] \
  && ok "an existing --out is kept without a yes" || bad "existing --out (exit $rc): $(head -c 300 <<<"$out")"

finish calibrate_webcam
