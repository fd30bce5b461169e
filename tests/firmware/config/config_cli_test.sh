#!/usr/bin/env bash
# `backreach config` as a maintainer runs it: the shipped file checks ok, a broken file lists every error
# with its line and exits 1, `show` prints TOML that checks ok again.
# Usage: config_cli_test.sh BACKREACH DIST_DIR [EMULATOR...]
set -u
bin="$1"; dist="$2"; shift 2
source "$(dirname "$0")/../cli/cli_lib.sh" "$bin" "$@"

expect "the shipped kiosk file checks ok" 0 "backreach.toml: ok" -- config check "$dist/backreach.toml"
expect "with a one-line summary" 0 "board kiosk, until stopped, paced; display kms" -- config check "$dist/backreach.toml"
expect "the sim example checks ok" 0 "sim.toml: ok" -- config check "$dist/sim.toml"

cat > "$tmp/broken.toml" <<'TOML'
[board]
name = "kiosk"
frames = -3
[pipline]
k = 3
[display]
widht_m = 0.5
output = "kmss"
[camera.pose]
rotation_deg = [nan, 0, 0]
TOML
out="$("${run[@]}" config check "$tmp/broken.toml" 2>&1)"; rc=$?
if [ "$rc" -eq 1 ]; then ok "a broken file exits 1"; else bad "a broken file exits 1 (got $rc)"; fi
for pat in "broken.toml:3:[0-9]+: board.frames: -3 is out of range" \
           "broken.toml:4:[0-9]+: unknown table \[pipline\] \(did you mean \[pipeline\]\?\)" \
           "broken.toml:7:[0-9]+: unknown key 'widht_m' in \[display\] \(did you mean 'width_m'\?\)" \
           "broken.toml:8:[0-9]+: display.output: \"kmss\" is not one of" \
           "broken.toml:10:[0-9]+: camera.pose.rotation_deg: element 1 is not finite" \
           "missing calibration: camera.pose.position_m" \
           "missing calibration: display.width_m"; do
  if grep -qE -- "$pat" <<<"$out"; then ok "error: $pat"; else bad "error: $pat (output: $(head -c 900 <<<"$out"))"; fi
done
if grep -q ": ok" <<<"$out"; then bad "a broken file is not ok"; else ok "a broken file is not reported ok"; fi

printf '[board\n' > "$tmp/syntax.toml"
expect "a syntax error names the line" 1 "syntax.toml:1:[0-9]+: syntax error" -- config check "$tmp/syntax.toml"
expect "a missing file: strerror, exit 1" 1 "nope.toml: cannot open: No such file or directory" -- config check "$tmp/nope.toml"
: > "$tmp/empty.toml"
expect "an empty file is fine (defaults)" 0 "empty.toml: ok" -- config check "$tmp/empty.toml"

# Files that made toml++ 3.3.0 abort (or reach undefined behaviour): each is a syntax error with its line and
# column and exit 1, never a signal. The checked-in corpus, and the shared inputs where they are beside the
# checkout.
corpus="$(dirname "$0")/../../fuzz/corpus/config"
shared="$(dirname "$0")/../../../../shared/fuzz/config"
n_min=0
for f in "$corpus"/*.min "$shared"/*.min; do
  [ -f "$f" ] || continue
  n_min=$((n_min + 1))
  out="$("${run[@]}" config check "$f" 2>&1)"; rc=$?
  if [ "$rc" -eq 1 ] && grep -qE -- "^$(printf '%s' "$f" | sed 's/[.[\*^$/]/\\&/g'):[0-9]+:[0-9]+: syntax error: " <<<"$out"; then
    ok "config check $(basename "$f"): a syntax error with line and column, exit 1"
  else
    bad "config check $(basename "$f") (exit $rc, want 1; output: $(head -c 400 <<<"$out"))"
  fi
done
if [ "$n_min" -ge 7 ]; then ok "$n_min reproducers checked"; else bad "reproducers checked: $n_min (want at least the 7 checked in)"; fi
[ -d "$shared" ] || echo "skipped: the shared reproducers (no $shared beside the checkout)"

# run --config with a file that does not load: it starts (exit 0) on the last good copy, or on the packaged
# defaults where there is none, and says so; config check still fails on the file.
mkdir -p "$tmp/state"
printf '[board]\nframes = 3\n' > "$tmp/good.toml"
short=(--unpaced --no-log --display none --quiet)
expect "run on a good file: config_source file" 0 '"config_source":"file"' -- run --config "$tmp/good.toml" --state-dir "$tmp/state" "${short[@]}"
if [ -f "$tmp/state/last-good.toml" ]; then ok "the good file is kept as last-good.toml"; else bad "no last-good.toml kept"; fi
cp "$corpus/toml-assert-parse_value.min" "$tmp/good.toml"
expect "run on a bad file: exit 0 on the last good copy" 0 '"config_source":"last good"' -- run --config "$tmp/good.toml" --state-dir "$tmp/state" "${short[@]}"
expect "... with the file's error and the fallback on stderr" 0 "good.toml:1:4: syntax error: .*|starting on the last good .*last-good.toml" -- run --config "$tmp/good.toml" --state-dir "$tmp/state" "${short[@]}"
mkdir -p "$tmp/empty-state"
BACKREACH_PACKAGED_CONFIG="$dist/sim.toml" expect "no copy: the packaged defaults" 0 '"config_source":"packaged defaults"' -- run --config "$tmp/good.toml" --state-dir "$tmp/empty-state" "${short[@]}" --frames 3
expect "config check still fails on it" 1 "good.toml:1:4: syntax error" -- config check "$tmp/good.toml"

expect "show without a file prints the defaults" 0 'name = "sim"' -- config show
"${run[@]}" config show "$dist/backreach.toml" > "$tmp/shown.toml" 2>&1
if grep -q 'rotation_deg = \[55.0, 0.0, 0.0\]' "$tmp/shown.toml" && grep -q 'deadline_log = "/var/lib/backreach/deadline.log"' "$tmp/shown.toml"; then
  ok "show prints the shipped file's values"; else bad "show prints the shipped file's values ($(head -c 600 "$tmp/shown.toml"))"; fi
expect "what show prints checks ok" 0 "shown.toml: ok" -- config check "$tmp/shown.toml"
expect "show on a broken file exits 1" 1 "broken.toml:3:" -- config show "$tmp/broken.toml"
expect "usage error exits 2" 2 "usage: backreach config" -- config frobnicate
expect "check without a file is a usage error" 2 "check takes one FILE" -- config check
expect "the tool's help lists config" 0 "config +check a configuration file" -- help

finish config_cli
