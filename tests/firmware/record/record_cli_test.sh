#!/usr/bin/env bash
# backreach record / replay as a maintainer runs them: the live run's result hash (that of `record` and that
# of `run --record`) is reproduced by the replay, two replays print the same bytes, a cut or damaged
# recording replays its prefix and exits 1 with the reason, black-box dumps replay.
# Usage: record_cli_test.sh BACKREACH [EMULATOR...]
set -u
bin="$1"; shift
source "$(dirname "$0")/../cli/cli_lib.sh" "$bin" "$@"
field() { grep -o "\"$1\":[^,}]*" <<<"$2" | tail -1 | cut -d: -f2- | tr -d '"'; }

# A live run (hand in view from frame ~99) while recording.
out="$("${run[@]}" record --out "$tmp/a.brec" --frames 112 --background-frames 10 2>/dev/null)"; rc=$?
live="$(field result_hash "$out")"
if [ $rc -eq 0 ] && [ -n "$live" ] && [ "$(field frames_written "$out")" = 112 ]; then ok "record: 112 frames written, live hash $live"
else bad "record (exit $rc): $out"; fi
hands="$(field frames_with_hand "$out")"
if [ "${hands:-0}" -gt 5 ]; then ok "the live run tracked a hand on $hands frames"; else bad "no hand in the live run ($hands)"; fi

"${run[@]}" replay "$tmp/a.brec" --no-timing >"$tmp/r1.json" 2>/dev/null; rc=$?
rep="$(field result_hash "$(tail -1 "$tmp/r1.json")")"
if [ $rc -eq 0 ] && [ "$rep" = "$live" ]; then ok "replay reproduces the live hash"; else bad "replay hash '$rep' (exit $rc) vs live '$live'"; fi
lines="$(grep -c '"frame":' "$tmp/r1.json")"
if [ "$lines" -eq 112 ]; then ok "one JSON line per frame"; else bad "$lines frame lines"; fi
"${run[@]}" replay "$tmp/a.brec" --no-timing >"$tmp/r2.json" 2>/dev/null
if cmp -s "$tmp/r1.json" "$tmp/r2.json"; then ok "two replays print identical bytes"; else bad "replays differ"; fi

# The kiosk's own run (the sim board, unpaced: the frame source waits for the recorder, so every frame is
# recorded) prints the same result hash as the replay of its recording: one definition, every frame.
out="$("${run[@]}" run --frames 112 --unpaced --background-frames 10 --no-log --no-physics --quiet \
        --record "$tmp/run.brec" 2>/dev/null)"; rc=$?
run_hash="$(field result_hash "$out")" run_hands="$(field hand_frames "$out")"
rep_out="$("${run[@]}" replay "$tmp/run.brec" --no-timing 2>/dev/null | tail -1)"
rep_hash="$(field result_hash "$rep_out")" rep_hands="$(field frames_with_hand "$rep_out")"
if [ $rc -eq 0 ] && [ -n "$run_hash" ] && [ "$run_hash" = "$rep_hash" ] && [ "${run_hands:-0}" -gt 5 ] &&
   [ "$run_hands" = "$rep_hands" ]; then ok "run and the replay of its recording: result hash $run_hash, $run_hands frames with a hand"
else bad "run (exit $rc) result hash '$run_hash' ($run_hands hand frames) vs its replay '$rep_hash' ($rep_hands)"; fi

# Cut in the middle: the prefix is replayed, the error is named, exit 1.
size=$(stat -c %s "$tmp/a.brec")
head -c $((size / 2)) "$tmp/a.brec" >"$tmp/cut.brec"
"${run[@]}" replay "$tmp/cut.brec" --no-timing >"$tmp/cut.json" 2>"$tmp/cut.err"; rc=$?
n="$(grep -c '"frame":' "$tmp/cut.json")"
if [ $rc -eq 1 ] && grep -q 'truncated' "$tmp/cut.json" && [ "$n" -gt 40 ] && [ "$n" -lt 112 ]; then ok "cut recording: $n frames replayed, 'truncated', exit 1"
else bad "cut recording (exit $rc, $n frames): $(tail -c 300 "$tmp/cut.json")"; fi
if cmp -s <(head -n "$n" "$tmp/cut.json") <(head -n "$n" "$tmp/r1.json"); then ok "the prefix's lines equal the full replay's"; else bad "prefix differs"; fi
# One flipped byte in the middle.
cp "$tmp/a.brec" "$tmp/flip.brec"
printf '\x5a' | dd of="$tmp/flip.brec" bs=1 seek=$((size / 3)) conv=notrunc status=none
"${run[@]}" replay "$tmp/flip.brec" --quiet >"$tmp/flip.json" 2>/dev/null; rc=$?
if [ $rc -eq 1 ] && grep -q 'CRC mismatch' "$tmp/flip.json"; then ok "flipped byte: CRC mismatch, exit 1"; else bad "flipped byte (exit $rc): $(tail -c 300 "$tmp/flip.json")"; fi
# Not a recording, a missing file, usage errors.
echo "hello" >"$tmp/junk.brec"
out="$("${run[@]}" replay "$tmp/junk.brec" 2>&1)"; rc=$?
if [ $rc -eq 1 ] && grep -q 'not a backreach recording' <<<"$out"; then ok "junk file: clear error"; else bad "junk (exit $rc): $out"; fi
out="$("${run[@]}" replay "$tmp/none.brec" 2>&1)"; rc=$?
if [ $rc -eq 1 ] && grep -q 'cannot open' <<<"$out"; then ok "missing file: clear error"; else bad "missing (exit $rc): $out"; fi
out="$("${run[@]}" replay 2>&1)"; rc=$?
if [ $rc -eq 2 ]; then ok "replay without a file: usage error"; else bad "replay without a file (exit $rc)"; fi
out="$("${run[@]}" record --frames 3 2>&1)"; rc=$?
if [ $rc -eq 2 ] && grep -q -- '--out' <<<"$out"; then ok "record without --out: usage error"; else bad "record without --out (exit $rc): $out"; fi

# Black box: every frame counts as a miss (--miss-ms 0); triggers coalesce into bounded dumps.
mkdir -p "$tmp/bb"
out="$("${run[@]}" record --out "$tmp/b.brec" --frames 24 --background-frames 5 --black-box "$tmp/bb" --bb-seconds 0.2 --bb-post 2 --miss-ms 0 2>/dev/null)"; rc=$?
dumps="$(field dumps "$out")"
if [ $rc -eq 0 ] && [ "${dumps:-0}" -ge 1 ] && [ -f "$tmp/bb/blackbox-000.brec" ]; then ok "black box: $dumps dumps"; else bad "black box (exit $rc): $out"; fi
out="$("${run[@]}" replay "$tmp/bb/blackbox-000.brec" --quiet 2>/dev/null)"; rc=$?
if [ $rc -eq 0 ] && [ "$(field black_box "$out")" = true ] && [ "$(field marks "$out")" = 1 ]; then ok "a dump replays, marked as a black-box dump"
else bad "dump replay (exit $rc): $out"; fi

finish "record/replay cli"
