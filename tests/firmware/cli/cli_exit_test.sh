#!/usr/bin/env bash
# Exit codes say what happened: every command driven into a failure of what it was asked to do (no camera,
# an unreadable input, a file it cannot write, output that does not reach stdout) exits 1 with the reason on
# stderr; a usage error exits 2. Usage: cli_exit_test.sh BACKREACH [EMULATOR...]
set -u
bin="$1"; shift
source "$(dirname "$0")/cli_lib.sh" "$bin" "$@"
expect_chars=400

# Like expect, with stdout sent to /dev/full (every write fails): the command must not report success.
expect_full() {
  local name="$1" rc="$2" pat="$3"; shift 4
  local out; out="$("${run[@]}" "$@" 2>&1 >/dev/full)"; local got=$?
  if [ "$got" -eq "$rc" ] && grep -qE -- "$pat" <<<"$out"; then ok "$name"; else
    bad "$name (exit $got, want $rc; output: $(head -c "$expect_chars" <<<"$out"))"; fi
}

head -c 3000 /dev/urandom > "$tmp/noise.bin"
printf 'not a configuration\n[[[\n' > "$tmp/bad.toml"
# A small valid cloud: a 10 x 10 grid of points half a metre away.
{ printf 'VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 100\nHEIGHT 1\nPOINTS 100\nDATA ascii\n'
  for i in 0 1 2 3 4 5 6 7 8 9; do for k in 0 1 2 3 4 5 6 7 8 9; do echo "0.0$i 0.0$k 0.5"; done; done; } > "$tmp/grid.pcd"
mkdir -p "$tmp/empty-sysfs" "$tmp/no-logs" "$tmp/kiosk-a"
cp "$tmp/noise.bin" "$tmp/kiosk-a/deadline.log"

# tof: no camera attached (an empty sysfs for the UVC driver; a USB id no device has): the
# frames asked for never come, the command gives up after --timeout and says so.
expect "tof uvc without a camera: exit 1" 1 '0 of the 5 frames asked for within --timeout 1 s' -- \
  tof --driver uvc --sysfs "$tmp/empty-sysfs" --fx 400 --fy 400 --cx 320 --cy 240 --frames 5 --timeout 1 --quiet
expect "tof usb without a camera: exit 1" 1 '0 of the 3 frames asked for within --timeout 1 s' -- \
  tof --vid 0001 --pid 0001 --frames 3 --timeout 1 --quiet
expect "tof kinect2 without a camera: exit 1" 1 '0 of the 2 frames asked for within --timeout 1 s' -- \
  tof --driver kinect2 --frames 2 --timeout 1 --quiet
expect "tof bad option: exit 2" 2 "unknown option '--frobnicate'" -- tof --frobnicate

expect "detect unreadable input: exit 1" 1 'nope.pcd' -- detect "$tmp/nope.pcd"
expect "detect garbage input: exit 1" 1 'noise.bin' -- detect "$tmp/noise.bin"
expect "detect of a valid cloud: exit 0 (the control for the next check)" 0 '"kind":"pcd"' -- detect "$tmp/grid.pcd"
expect "detect --dump where no folder can be made: exit 1" 1 'cannot create' -- \
  detect "$tmp/grid.pcd" --dump /nonexistent/dump
expect "record to an unwritable file: exit 1" 1 'backreach record: .*nonexistent' -- \
  record --frames 2 --out /nonexistent/x.rec
expect "record with a black box where no folder is: exit 1" 1 "black box: '/nonexistent/bb' is not a directory" -- \
  record --frames 2 --out "$tmp/bb.rec" --black-box /nonexistent/bb
expect "replay of a missing recording: exit 1" 1 'backreach replay: .*nope.rec' -- replay "$tmp/nope.rec"
expect "replay of garbage: exit 1" 1 'backreach replay: ' -- replay "$tmp/noise.bin"
expect "render PNGs where no folder can be made: exit 1" 1 'cannot create' -- \
  render --frames 1 --size 32x32 --png /nonexistent/png --quiet
expect "render a video to an unwritable file: exit 1" 1 'v.y4m: cannot create' -- \
  render --frames 1 --size 32x32 --video /nonexistent/v.y4m --quiet
expect "face on a missing image: exit 1" 1 'nope.pgm' -- face "$tmp/nope.pgm"
expect "face on a folder without frames: exit 1" 1 'no .pgm or .png frames' -- face "$tmp/no-logs"
expect "log of a missing file: exit 1" 1 'nope.log' -- log "$tmp/nope.log"
expect "log with one of two files unreadable: reviewed, exit 1" 1 '1 of 2 log files could not be read' -- \
  log "$tmp/noise.bin" "$tmp/nope.log"
expect "log --html with one file unreadable: exit 1" 1 '1 of 2 log files could not be read' -- \
  log --html "$tmp/page.html" "$tmp/noise.bin" "$tmp/nope.log"
expect "log --html fleet with a folder without logs: exit 1" 1 '1 of 2 kiosk folders could not be read' -- \
  log --html "$tmp/fleet.html" "$tmp/kiosk-a" "$tmp/no-logs"
expect "config check of a bad file: exit 1" 1 'bad.toml' -- config check "$tmp/bad.toml"
expect "config check of a missing file: exit 1" 1 'nope.toml' -- config check "$tmp/nope.toml"
expect "config show of a bad file: exit 1" 1 'bad.toml' -- config show "$tmp/bad.toml"
expect "calibrate from a bad configuration: exit 1" 1 'fix the configuration first' -- \
  calibrate --config "$tmp/bad.toml" --quiet
expect "run with an unwritable log: exit 1" 1 'cannot open the deadline log' -- run --log /nonexistent/x.log --frames 1
# A deadline log that stops growing after 1 kB (RLIMIT_FSIZE; SIGXFSZ ignored, so each write past it fails
# with EFBIG): the header and four records fit, the stalled frames' records do not.
out="$( (trap '' XFSZ; ulimit -f 1; exec "${run[@]}" run --frames 20 --unpaced --no-physics --quiet \
          --log "$tmp/small.log" --fault 'stall:knn:60@2x12') 2>&1 >/dev/null)"; got=$?
if [ "$got" -eq 1 ] && grep -qE 'backreach run: [0-9]+ writes failed' <<<"$out" &&
   grep -qE 'deadline log .*, [1-9][0-9]* write errors' <<<"$out"; then ok "run whose deadline log cannot be written: exit 1"
else bad "run whose deadline log cannot be written: exit 1 (exit $got; output: $(head -c "$expect_chars" <<<"$out"))"; fi

# A run stopped by SIGTERM: short of its --frames it did not do what was asked (exit 1); an endless run
# (--frames 0) ends on the signal by design (exit 0). The signal is sent once the first frame has run.
run_until_term() {  # NAME RC PATTERN FRAMES
  local name="$1" want="$2" pat="$3" frames="$4" log="$tmp/term-$4.txt"
  "${run[@]}" run --frames "$frames" --no-log --no-physics > /dev/null 2> "$log" &
  local pid=$! waited=0
  while ! grep -q 'executive thread:' "$log" && [ "$waited" -lt 600 ] && kill -0 "$pid" 2>/dev/null; do
    sleep 0.1; waited=$((waited + 1)); done
  kill -TERM "$pid" 2>/dev/null
  wait "$pid"; local got=$?
  if [ "$got" -eq "$want" ] && grep -qE -- "$pat" "$log"; then ok "$name"; else
    bad "$name (exit $got, want $want; output: $(head -c "$expect_chars" "$log"))"; fi
}
run_until_term "run stopped by SIGTERM short of its frames: exit 1" 1 \
  'of the 100000 frames asked for ran \(Terminated\)' 100000
run_until_term "run --frames 0 ended by SIGTERM: exit 0 (the control)" 0 'backreach run: [0-9]+ frames in' 0

# Output that cannot be written is a failure of any command (checked once, for all, when the command ends).
expect_full "config show to a full disk: exit 1" 1 'backreach config: cannot write the output' -- config show
expect_full "sim to a full disk: exit 1" 1 'backreach sim: cannot write the output' -- \
  sim --frames 2 --quiet --no-physics
expect_full "log to a full disk: exit 1" 1 'backreach log: cannot write the output' -- log "$tmp/noise.bin"
finish "exit codes"
