#!/usr/bin/env bash
# backreach face end to end: a labelled photo gives a box on the labelled face (IoU >= 0.5 against
# boxes.csv), a head and two eyes; a folder is tracked; bad input and bad options fail with 1 and 2.
# usage: face_cli_test.sh BACKREACH DATA_DIR [EMULATOR]
set -u
BIN=$1
DATA=$2
EMU=${3:-}
FACES=$DATA/faces
if [ ! -f "$FACES/boxes.csv" ]; then
  echo "SKIPPED: no labelled faces at $FACES"
  exit 0
fi
fail=0
run() { $EMU "$BIN" face "$@"; }
check() { if ! eval "$2"; then echo "FAIL: $1"; fail=1; else echo "ok: $1"; fi; }

out=$(run "$FACES/pgm/2008_001009.pgm" --json)
check "photo exits 0" "[ $? -eq 0 ]"
check "photo: found" "echo '$out' | grep -q '\"found\":true'"
box=$(echo "$out" | sed -n 's/.*"box":\[\([0-9,]*\)\].*/\1/p')
# IoU of the reported box with the labelled 90 px face (125,214 90x91).
iou=$(echo "$box" | awk -F, '{x0=($1>125?$1:125); y0=($2>214?$2:214); x1=($1+$3<215?$1+$3:215); y1=($2+$4<305?$2+$4:305);
  i=(x1>x0&&y1>y0)?(x1-x0)*(y1-y0):0; u=$3*$4+90*91-i; printf "%.3f", (u>0?i/u:0)}')
check "photo: box IoU $iou >= 0.5 with the label" "awk 'BEGIN{exit !($iou >= 0.5)}'"
check "photo: head and eyes" "echo '$out' | grep -q '\"head_display_m\":\[' && echo '$out' | grep -q '\"eyes\":{\"left\":\['"
check "photo: timing" "echo '$out' | grep -q '\"detect_median\":'"

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for i in 1 2 3 4; do cp "$FACES/pgm/2008_001009.pgm" "$tmp/frame$i.pgm"; done
seq_out=$(run "$tmp" --json)
check "folder exits 0" "[ $? -eq 0 ]"
check "folder: 4 frames, 1 full-frame search, face in all" \
  "echo '$seq_out' | tail -1 | grep -q '\"frames\":4,\"found\":4,\"full_frame\":1'"
check "folder: tracking after the first frame" "[ \$(echo '$seq_out' | grep -c '\"mode\":\"track\"') -eq 3 ]"

run /nonexistent.pgm >/dev/null 2>&1
check "missing file exits 1" "[ $? -eq 1 ]"
printf 'P5\n10 10\n255\nabc' > "$tmp/trunc.pgm"
run "$tmp/trunc.pgm" >/dev/null 2>&1
check "truncated PGM exits 1" "[ $? -eq 1 ]"
run "$FACES/pgm/2008_001009.pgm" --cascade nope >/dev/null 2>&1
check "bad cascade exits 2" "[ $? -eq 2 ]"
run >/dev/null 2>&1
check "no input exits 2" "[ $? -eq 2 ]"
exit $fail
