#!/usr/bin/env bash
# backreach run and backreach log as a maintainer uses them: an injected stall is recorded and the review
# blames the stage that stalled; JSON and CSV exports; damaged logs are reported, not fatal; bad options
# give a clear message. Usage: cli_run_log_test.sh BACKREACH [EMULATOR...]
set -u
bin="$1"; shift
source "$(dirname "$0")/cli_lib.sh" "$bin" "$@"

log="$tmp/deadline.log"
out="$("${run[@]}" run --board sim --unpaced --frames 140 --quiet --no-journal --log "$log" \
       --fault stall:cluster:400@110x3 --fault drop:4@60 2>"$tmp/run.err")"; rc=$?
if [ $rc -eq 0 ] && grep -q '"summary":true' <<<"$out"; then ok "run --unpaced with faults"; else bad "run (exit $rc): $(tail -5 "$tmp/run.err")"; fi
if grep -q '"sensor_dropped":4' <<<"$out"; then ok "4 sensor frames dropped"; else bad "drop fault: $out"; fi
if grep -qE '"no_sensor_frame":[4-9]' <<<"$out"; then ok "frames without a sensor frame counted"; else bad "no-frame count: $out"; fi
if grep -q 'cluster' "$tmp/run.err" && grep -q 'deadline misses' "$tmp/run.err"; then ok "per-stage statistics printed at exit"; else bad "stats table"; fi

# Stage faults: two damaged sensor frames (a torn header, a stale time) are refused by acquire, a counted
# fault of that stage; both are also stalled past their deadline, so both records carry the fault on any
# machine (an emulated CPU misses other deadlines too, but only these two frames fault).
flog="$tmp/fault.log"
out="$("${run[@]}" run --board sim --unpaced --frames 80 --quiet --no-journal --log "$flog" --rt-priority 0 --no-mlock \
       --fault bad:2@50 --fault stall:acquire:60@50x2 2>"$tmp/fault.err")"; rc=$?
if [ $rc -eq 0 ] && grep -q '"stage_faults":2,"fault_frames":2' <<<"$out"; then ok "run counts the stage faults"; else bad "stage faults (exit $rc): $(head -c 400 <<<"$out")"; fi
if grep -q 'stage faults 2 in 2 frames: acquire 2 (last bad_data)' "$tmp/fault.err"; then ok "the summary names the stage that faulted"; else bad "summary: $(grep 'stage faults' "$tmp/fault.err")"; fi
if python3 - "$out" <<'PY'
import json, sys
j = json.loads(sys.argv[1])
st = {s["name"]: s for s in j["stages"]}
sys.exit(0 if st["acquire"]["faults"] == 2 and st["detect"]["faults"] == 0 else 1)
PY
then ok "the JSON's stages carry their faults"; else bad "stages json: $(head -c 400 <<<"$out")"; fi
expect "log text shows the frames recorded with a stage fault" 0 'frames recorded with a stage fault 2: acquire 2' -- log "$flog"
json="$("${run[@]}" log --json "$flog" 2>&1)"
if python3 - "$json" <<'PY'
import json, sys
j = json.loads(sys.argv[1])
st = {s["name"]: s for s in j["stages"]}
sys.exit(0 if j["stage_fault_records"] == 2 and st["acquire"]["faulted"] == 2 else 1)
PY
then ok "log --json counts the faulted records per stage"; else bad "log --json faults: $(head -c 400 <<<"$json")"; fi

json="$("${run[@]}" log --json "$log" 2>&1)"
# The three stalled frames miss their deadlines and blame outliers.
if python3 - "$json" <<'PY'
import json, sys
j = json.loads(sys.argv[1])
st = {s["name"]: s for s in j["stages"]}
worst = [w for w in j["worst"] if w["stage_us"]["cluster"] >= 400000]
ok = j["misses"] >= 3 and st["cluster"]["blamed_misses"] >= 3 and sorted(w["frame"] for w in worst) == [110, 111, 112] \
     and all(w["blamed"] == "cluster" and w["missed"] for w in worst)
sys.exit(0 if ok else 1)
PY
then ok "log --json blames the stalled stage for exactly the stalled frames"; else bad "log --json: $(head -c 800 <<<"$json")"; fi
expect "log text shows the blame table" 0 'blame per stage' -- log "$log"
expect "log text lists the worst frames" 0 'worst [0-9]+ frames' -- log "$log" --worst 3
csv="$("${run[@]}" log --csv "$log" 2>/dev/null)"
if head -1 <<<"$csv" | grep -q '^frame,wall,missed' && grep -qE '^110,.*,1,0,[0-9]+,cluster,' <<<"$csv"; then ok "log --csv rows"; else bad "csv: $(head -c 400 <<<"$csv")"; fi

# Damage: a cut mid-record and flipped bytes are reported; the rest is still reviewed.
size=$(stat -c %s "$log")
head -c $((size - 50)) "$log" > "$tmp/cut.log"
expect "truncated log: reported, whole records reviewed" 0 'incomplete record' -- log "$tmp/cut.log"
cp "$log" "$tmp/flip.log"; printf '\xff\xff\xff\xff' | dd of="$tmp/flip.log" bs=1 seek=400 conv=notrunc 2>/dev/null
expect "corrupt record: skipped and reported" 0 'unreadable.*skipped' -- log "$tmp/flip.log"
head -c 100 /dev/urandom > "$tmp/noise.log"
expect "garbage file: reported, no crash" 0 'header missing|no header' -- log "$tmp/noise.log"
expect "missing log file: exit 1" 1 'nosuch.log' -- log "$tmp/nosuch.log"
expect "log without a file: usage" 2 'usage: backreach log' -- log
expect "run: bad fault spec" 2 'bad stall fault' -- run --fault stall:knn --no-log
expect "run: unknown stage in a stall" 2 "unknown stage 'warp'" -- run --fault stall:warp:5@1 --no-log --frames 1
expect "run: unknown board" 2 "unknown board" -- run --board moon --no-log
expect "run: unwritable log" 1 'cannot open the deadline log' -- run --log /nonexistent/x.log --frames 1

# A recording of the run replays to the same physics state (the replay steps the dice with the replayed hand).
out="$("${run[@]}" run --unpaced --frames 120 --no-log --no-journal --quiet --record "$tmp/run.brec" 2>&1)"
live=$(grep -o '"state_hash":"[0-9a-f]*"' <<<"$out" | head -1)
rep="$("${run[@]}" replay "$tmp/run.brec" --quiet 2>/dev/null)"
if [ -n "$live" ] && grep -q "$live" <<<"$rep" && grep -q '"frames":120' <<<"$rep"; then ok "replay of run --record: same physics state ($live)"; else bad "replay physics: live $live; replay $(head -c 400 <<<"$rep")"; fi

# The black box: a deadline miss writes the frames around it; the dump replays and carries the trigger mark.
out="$("${run[@]}" run --unpaced --frames 150 --no-log --no-journal --no-physics --quiet --blackbox "$tmp/bb" \
       --fault stall:cluster:400@100 2>&1)"
# (Under emulation frames also miss by themselves, so there may be more triggers than the stall's.)
if grep -qE '"black_box":\{"triggers":[1-9][0-9]*,"coalesced":[0-9]+,"dumps":[1-9]' <<<"$out" && [ -f "$tmp/bb/blackbox-000.brec" ]; then ok "black box dumped on the miss"; else bad "black box: $(grep -o '"black_box":{[^}]*}' <<<"$out")"; fi
rep="$("${run[@]}" replay "$tmp/bb/blackbox-000.brec" --quiet --no-physics 2>/dev/null)"
if grep -q '"black_box":true' <<<"$rep" && grep -qE '"marks":[1-9]' <<<"$rep" && grep -qE '"frames":([5-9][0-9]|[1-9][0-9][0-9])[,}]' <<<"$rep"; then ok "black box dump replays with its mark"; else bad "black box replay: $(head -c 400 <<<"$rep")"; fi

# A CRC-valid record with impossible times (the fuzzing reproducer, checked in and shared): reviewed cleanly
# (exit 0, no signal), counted as damaged, never printed as a frame.
for f in "$(dirname "$0")/../../fuzz/corpus/misslog/signed-overflow-frameTimeUs.log" \
         "$(dirname "$0")/../../../../shared/fuzz/misslog/signed-overflow-frameTimeUs.log"; do
  [ -f "$f" ] || { echo "skipped: $f is absent"; continue; }
  expect "log on $(basename "$f"): exit 0, the record counted as impossible" 0 \
    "damaged: 0 bad record\(s\) skipped \(0 bytes\), 1 record\(s\) with impossible values" -- log "$f"
  out="$("${run[@]}" log "$f" --json 2>/dev/null)"; rc=$?
  if [ "$rc" -eq 0 ] && grep -q '"impossible_records":1' <<<"$out" && grep -q '"records":0' <<<"$out"; then
    ok "log --json counts it"; else bad "log --json counts it (exit $rc: $(head -c 300 <<<"$out"))"; fi
done

finish
