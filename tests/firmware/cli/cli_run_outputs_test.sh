#!/usr/bin/env bash
# backreach run's outputs and the board's fault kinds as a maintainer sees them: the video, snapshots and
# contact sheet of a run; camera unplugs, damaged frames and a lost face counted; periodic faults; the KMS
# display and the webcam refused or retried with clear messages; bad fault specs refused.
# Usage: cli_run_outputs_test.sh BACKREACH [EMULATOR...]
set -u
bin="$1"; shift
source "$(dirname "$0")/cli_lib.sh" "$bin" "$@"
base=(run --board sim --unpaced --quiet --no-journal --no-log --rt-priority 0 --no-mlock)
# jget JSON KEY.PATH: one value of the run's summary.
jget() { python3 -c 'import json,sys; v=json.loads(sys.argv[1])
for k in sys.argv[2].split("."): v=v[k]
print(v)' "$1" "$2"; }

# 1. Video, snapshots and contact sheet of a 100-frame run (unpaced: every frame rendered).
out="$("${run[@]}" "${base[@]}" --frames 100 --video "$tmp/v.y4m" --snapshots "$tmp/snaps" \
       --contact-sheet "$tmp/sheet.png" 2>"$tmp/err1")"; rc=$?
if [ $rc -eq 0 ]; then ok "run with video, snapshots and contact sheet"; else bad "run (exit $rc): $(tail -3 "$tmp/err1")"; fi
# Y4M: a header line, then "FRAME\n" and a 4:2:0 picture per frame.
frames=$(python3 -c 'import sys; d=open(sys.argv[1],"rb").read(); h=d.index(b"\n")+1; hd=d[:h].split()
w=int(hd[1][1:]); ht=int(hd[2][1:]); n=(len(d)-h)/(6+w*ht*3//2); print(int(n) if n==int(n) else -1)' "$tmp/v.y4m" 2>/dev/null || echo 0)
[ "$frames" -eq 100 ] && ok "the video holds all 100 frames" || bad "video frames: $frames"
ls "$tmp/snaps" 2>/dev/null | tr '\n' ' ' | grep -qx 'frame_00000.png frame_00045.png frame_00090.png ' \
  && ok "snapshots at frames 0, 45, 90" || bad "snapshots: $(ls "$tmp/snaps" 2>&1 | tr '\n' ' ')"
if python3 - "$tmp/sheet.png" <<'PY'
import struct, sys
d = open(sys.argv[1], "rb").read(33)
w, h = struct.unpack(">II", d[16:24])
sys.exit(0 if d[:8] == b"\x89PNG\r\n\x1a\n" and d[12:16] == b"IHDR" and w == 1084 and 100 < h < 400 else 1)
PY
then ok "contact sheet is a 1084-pixel-wide PNG of one row"; else bad "contact sheet header"; fi
[ "$(jget "$out" render.contact_sheet_tiles 2>/dev/null)" = 3 ] && ok "contact sheet has 3 tiles" || bad "tiles: $out"
grep -q "contact sheet $tmp/sheet.png: 3 frames" "$tmp/err1" && ok "the summary names the contact sheet" || bad "summary line"

# 2. Camera unplug, damaged frames and a lost face, counted (a video to /dev/null renders every frame).
out="$("${run[@]}" "${base[@]}" --frames 120 --video /dev/null --fault unplug:10@20 --fault bad:4@50 \
       --fault face:10@5 2>"$tmp/err2")"; rc=$?
[ $rc -eq 0 ] && ok "run with unplug, bad and face faults" || bad "faults run (exit $rc): $(tail -3 "$tmp/err2")"
got="$(jget "$out" camera_faults.unplugs 2>/dev/null) $(jget "$out" camera_faults.reconnects 2>/dev/null) $(jget "$out" camera_faults.unplugged_frames 2>/dev/null)"
[ "$got" = "1 1 10" ] && ok "one unplug of 10 frames, one reconnect" || bad "unplug counters: $got"
got="$(jget "$out" camera_faults.bad_frames 2>/dev/null) $(jget "$out" camera_faults.rejected_frames 2>/dev/null)"
[ "$got" = "4 2" ] && ok "4 damaged frames, 2 rejected by acquire (torn header, stale time)" || bad "bad-frame counters: $got"
[ "$(jget "$out" camera_faults.face_lost_frames 2>/dev/null)" = 10 ] && ok "10 frames rendered with the face lost" || bad "face lost: $out"
grep -q "camera faults: 1 unplugs" "$tmp/err2" && ok "the summary reports the camera faults" || bad "summary: $(grep camera "$tmp/err2")"

# 3. Periodic faults: bad:2@10/30 over 100 frames hits frames 10, 11, 40, 41, 70, 71.
out="$("${run[@]}" "${base[@]}" --frames 100 --no-physics --fault bad:2@10/30 2>/dev/null)"
[ "$(jget "$out" camera_faults.bad_frames 2>/dev/null)" = 6 ] && ok "a periodic fault repeats every 30 frames" || bad "periodic: $out"
# The stalled frames are found in the deadline log by their hand_box time (on a loaded machine, or under
# emulation, other frames may miss as well: they do not count here).
"${run[@]}" "${base[@]}" --frames 100 --no-physics --log "$tmp/p.log" --fault stall:hand_box:50@5/40 >/dev/null 2>&1
if "${run[@]}" log --json --worst 50 "$tmp/p.log" 2>/dev/null | python3 -c '
import json, sys
j = json.load(sys.stdin)
stalled = sorted(w["frame"] for w in j["worst"] if w["stage_us"]["hand_box"] >= 50000)
sys.exit(0 if stalled == [5, 45, 85] else 1)'; then ok "a periodic stall hits frames 5, 45, 85 (deadline log)"
else bad "periodic stall: $("${run[@]}" log "$tmp/p.log" 2>&1 | tail -5)"; fi

# 4. Bad fault specs.
expect "a zero-length unplug is refused" 2 'bad unplug fault' -- "${base[@]}" --fault unplug:0@5
expect "a period shorter than the fault is refused" 2 'period must be at least' -- "${base[@]}" --fault bad:4@10/2
expect "a hang cannot repeat" 2 'cannot repeat' -- "${base[@]}" --fault hang:tof_io@5/10
expect "an unknown fault kind lists the kinds" 2 'unplug, bad, face' -- "${base[@]}" --fault melt:3@4

# 5. Display and webcam.
expect "KMS has no readback for a video" 1 'no readback' -- "${base[@]}" --display kms --video "$tmp/k.y4m"
expect "a missing DRM device is named" 1 'nonexistent' -- "${base[@]}" --frames 5 --display kms --drm-device /dev/dri/nonexistent
expect "an unknown display is refused" 2 'unknown display' -- "${base[@]}" --display vga
out="$("${run[@]}" "${base[@]}" --frames 60 --no-physics --webcam /dev/video-missing 2>"$tmp/err5")"; rc=$?
if [ $rc -eq 0 ] && [ "$(jget "$out" webcam.open_failures 2>/dev/null)" -ge 1 ]; then ok "a missing webcam is retried while the run goes on"
else bad "missing webcam (exit $rc): $(tail -3 "$tmp/err5")"; fi

finish cli_run_outputs
