#!/usr/bin/env bash
# The soak: the whole product on the simulated board (camera, pipeline, physics, headless renderer, scripted
# viewer, supervisor, deadline log, black box), unpaced, with faults injected throughout: camera unplugs,
# damaged frames, a lost face, stage stalls, sensor drops and late frames. It samples the process's resident
# memory every few seconds and checks, at the end, that
#   - the run finished every frame and exited cleanly;
#   - the deadline log agrees with the run's counters (records, misses), with no damaged record;
#   - every kind of fault was seen and answered (unplugs reconnected, bad frames counted, face lost);
#   - resident memory stayed flat after warm-up (the first fifth of the samples, at least 30 s): the peak of the
#     later half of the samples is no higher than the earlier half's (plus SOAK_MAX_GROWTH_KB, default 2 MB).
#
#   toolchains/soak.sh [FRAMES] [OUTDIR] [BINARY]     (defaults: 100000, build/soak, build/bin/backreach)
#
# Writes OUTDIR/{run.json,run.err,rss.csv,log.json,report.txt}; exit 0 when every check holds.
# Extra arguments for `backreach run` can be passed in SOAK_ARGS (e.g. SOAK_ARGS="--rt-priority 50").
set -euo pipefail

frames=${1:-100000}
out=${2:-build/soak}
bin=${3:-build/bin/backreach}
interval=${SOAK_SAMPLE_S:-5}
max_growth_kb=${SOAK_MAX_GROWTH_KB:-2048}

[[ -x $bin ]] || { echo "soak: $bin is not an executable (build first)" >&2; exit 2; }
(( frames >= 1000 )) || { echo "soak: at least 1000 frames" >&2; exit 2; }
rm -rf "$out"
mkdir -p "$out"

# Fault periods scale with the run, so that a short soak sees every kind several times as well.
p=$(( frames / 12 ))
faults=(
  --fault "unplug:40@$(( p / 2 ))/$(( p * 3 / 2 ))"     # the camera gone for 1.8 s, background relearned
  --fault "bad:8@$(( p / 5 ))/$(( p * 2 / 3 ))"         # torn header, stale time, all invalid, noise
  --fault "face:60@$(( p / 3 ))/$(( p ))"               # the viewer's face lost for 2.7 s
  --fault "stall:knn:30@$(( p / 7 ))/$(( p / 2 ))"      # over budget, sometimes a miss
  --fault "stall:physics:50@$(( p / 4 ))/$(( p * 2 ))"  # a deadline miss
  --fault "stall:publish:5@$(( p * 3 / 5 ))/$(( p ))"
  --fault "drop:10@$(( p * 2 / 5 ))/$(( p ))"           # the sensor delivers nothing for 10 frames
  --fault "delay:30@$(( p * 4 / 5 ))x3/$(( p ))"        # frames handed over 30 ms late
)

echo "soak: $frames frames unpaced, faults: ${faults[*]}" | tee "$out/report.txt"
# shellcheck disable=SC2086
display=${SOAK_DISPLAY:-headless}   # none: no renderer (to tell the renderer's memory from the rest)
"$bin" run --board sim --unpaced --frames "$frames" --display "$display" --rt-priority 0 --no-mlock --no-journal \
  --log "$out/deadline.log" --blackbox "$out/blackbox" "${faults[@]}" ${SOAK_ARGS:-} \
  >"$out/run.json" 2>"$out/run.err" &
pid=$!
echo "t_s,frames_done,rss_kb" >"$out/rss.csv"
t0=$(date +%s)
while kill -0 "$pid" 2>/dev/null; do
  rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
  done_frames=$(grep -o 'frame [0-9]*/' "$out/run.err" 2>/dev/null | tail -1 | tr -dc 0-9 || true)
  [[ -n $rss ]] && echo "$(( $(date +%s) - t0 )),${done_frames:-0},$rss" >>"$out/rss.csv"
  sleep "$interval"
done
rc=0
wait "$pid" || rc=$?
"$bin" log --json "$out/deadline.log" >"$out/log.json" 2>"$out/log.err" || true

python3 - "$out" "$frames" "$rc" "$max_growth_kb" "$display" <<'EOF' | tee -a "$out/report.txt"
import csv, json, sys
out, frames, rc, max_growth, display = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
fails = []
def check(ok, what):
    print(("  ok    " if ok else "  FAIL  ") + what)
    if not ok: fails.append(what)
check(rc == 0, f"backreach run exited with {rc}")
try:
    run = json.load(open(f"{out}/run.json"))
except Exception as e:
    run = {}
    check(False, f"run summary readable ({e})")
try:
    log = json.load(open(f"{out}/log.json"))
except Exception as e:
    log = {}
    check(False, f"deadline log review readable ({e})")
if run and log:
    check(run["frames"] == frames, f"frames run {run['frames']} of {frames}")
    check(log["records"] == run["records_written"], f"log records {log['records']} = records written {run['records_written']}")
    # A record is made for every frame that missed or had a stage over budget (a starved frame can miss
    # with every stage inside its budget).
    check(run["records_written"] + run["records_dropped"] == run["records"],
          f"records written {run['records_written']} + dropped {run['records_dropped']} = records made {run['records']}")
    check(run["overrun_frames"] <= run["records"] <= run["overrun_frames"] + run["misses"],
          f"records made {run['records']} between the frames over budget {run['overrun_frames']} "
          f"and those plus the misses {run['overrun_frames'] + run['misses']}")
    check(log["misses"] == run["misses"], f"misses in the log {log['misses']} = the executive's misses {run['misses']}")
    check(log["bad_records"] == 0, f"damaged records in the log: {log['bad_records']}")
    cf = run["camera_faults"]
    check(cf["unplugs"] > 0 and cf["reconnects"] >= cf["unplugs"] - 1,
          f"camera unplugs {cf['unplugs']}, reconnects {cf['reconnects']} ({cf['unplugged_frames']} frames lost)")
    check(cf["bad_frames"] > 0 and cf["rejected_frames"] > 0,
          f"bad frames {cf['bad_frames']}, rejected by acquire {cf['rejected_frames']}")
    if display != "none":
        check(cf["face_lost_frames"] > 0, f"rendered frames with the face lost {cf['face_lost_frames']}")
    check(run["misses"] > 0 and run["sensor_dropped"] > 0, f"deadline misses {run['misses']}, sensor frames dropped {run['sensor_dropped']}")
    if display != "none":
        r = run.get("render", {})
        check(r.get("frames", 0) > 0 and r.get("gl_errors", 1) == 0,
              f"frames rendered {r.get('frames', 0)}, GL errors {r.get('gl_errors')}, GPU waits timed out {r.get('gpu_timeouts')}")

    ph = run.get("physics", {})
    check(ph.get("step_errors", 1) == 0 and ph.get("arena_exhausted", 1) == 0,
          f"physics step errors {ph.get('step_errors')}, arena exhaustions {ph.get('arena_exhausted')}, idle rebuilds {ph.get('rebuilds_idle')}")
    h = run["health"]
    print(f"  health at the end: {h['state']}; " + ", ".join(f"{t['name']} {t['warnings']} warnings {t['fatals']} fatals" for t in h["threads"])
          + f"; kicks withheld {h['kicks_withheld']} (unprivileged, the soak's threads starve on a loaded machine)")
rows = [(int(a), int(b), int(c)) for a, b, c in list(csv.reader(open(f"{out}/rss.csv")))[1:]]
if len(rows) >= 10:
    warm = max(len(rows) // 5, next((i for i, r in enumerate(rows) if r[0] >= 30), len(rows) // 5))
    warm = min(warm, len(rows) - 5)
    after = [r[2] for r in rows[warm:]]
    half = len(after) // 2
    # Mesa's allocations on the render thread make the resident size wander by a few MB from frame to
    # frame; a leak shows as the later half's peak above the earlier half's.
    growth = max(after[half:]) - max(after[:half])
    print(f"  resident memory: start {rows[0][2]} KB, after warm-up ({rows[warm][0]} s) {after[0]} KB, "
          f"min {min(after)} KB, max {max(after)} KB, end {after[-1]} KB over {len(rows)} samples; "
          f"peak of the first half after warm-up {max(after[:half])} KB, of the second half {max(after[half:])} KB")
    check(growth <= max_growth, f"resident memory growth after warm-up (second half's peak - first half's) {growth} KB (limit {max_growth} KB)")
else:
    check(False, f"too few memory samples ({len(rows)}): the run was shorter than 10 samples")
print("soak: " + ("PASS" if not fails else f"FAIL ({len(fails)} checks)"))
sys.exit(1 if fails else 0)
EOF
