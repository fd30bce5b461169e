#!/usr/bin/env bash
# The fuzz targets (tests/fuzz/fuzz_*.cpp), built with clang, libFuzzer, AddressSanitizer and
# UndefinedBehaviorSanitizer in BASE/build-asan (shared with toolchains/sanitize.sh), each run
#  - over its checked-in corpus (tests/fuzz/corpus/TARGET: seeds and every reproducer), then
#  - for a short bounded time from that corpus (FUZZ_SECONDS per target, default 10).
# `--long` is the maintainers' campaign instead: FUZZ_RUNS runs per target (default 1,000,000), printing
# each target's runs, time, executions per second, coverage and corpus size at the end.
# New inputs go to BASE/build-asan/fuzz-corpus/TARGET (never into the checked-in corpus); a crash, leak,
# sanitizer report or broken property writes the input to BASE/build-asan/fuzz-artifacts/ and makes the
# script exit non-zero. Copy a reproducer into tests/fuzz/corpus/TARGET/ once it is fixed.
# Usage: toolchains/fuzz.sh [--long] [BASE (default .)] [TARGET...]
set -euo pipefail
cd "$(dirname "$0")/.."
LONG=0
if [ "${1:-}" = "--long" ]; then LONG=1; shift; fi
BASE="${1:-.}"; [ $# -gt 0 ] && shift
TARGETS=("$@")
[ ${#TARGETS[@]} -eq 0 ] && TARGETS=(pcd image lzf recording misslog config usb_tof kinect2)
JOBS="${JOBS:-$(nproc)}"
SECONDS_EACH="${FUZZ_SECONDS:-10}"
RUNS="${FUZZ_RUNS:-1000000}"
source toolchains/sanitize-common.sh

dir="$BASE/build-asan"
start=$SECONDS
configure_sanitized "$dir" asan
cmake --build "$dir" -j "$JOBS" --target $(printf 'fuzz_%s ' "${TARGETS[@]}")
echo "fuzz: build $((SECONDS - start)) s"
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=1:detect_leaks=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
mkdir -p "$dir/fuzz-artifacts"
status=0
summary=()
for t in "${TARGETS[@]}"; do
  bin="$dir/bin/fuzz_$t"
  seeds="tests/fuzz/corpus/$t"
  work="$dir/fuzz-corpus/$t"
  mkdir -p "$work"
  log="$dir/fuzz-$t.log"
  common=(-artifact_prefix="$dir/fuzz-artifacts/$t-" -print_final_stats=1 -timeout=10 -rss_limit_mb=2048)
  t0=$SECONDS
  # 1. Every checked-in input, once.
  if ! "$bin" "${common[@]}" -runs=0 "$seeds" > "$log" 2>&1; then
    echo "fuzz: $t FAILED on its checked-in corpus (see $log)"; tail -n 30 "$log"; status=1; continue
  fi
  # 2. Fuzzing from the corpus: bounded time, or the long campaign's run count.
  if [ "$LONG" = 1 ]; then limit=(-runs="$RUNS"); else limit=(-max_total_time="$SECONDS_EACH"); fi
  if ! "$bin" "${common[@]}" "${limit[@]}" -max_len=65536 "$work" "$seeds" >> "$log" 2>&1; then
    echo "fuzz: $t FAILED (see $log; the input is in $dir/fuzz-artifacts/)"; tail -n 40 "$log"; status=1; continue
  fi
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || echo '?')
  eps=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || echo '?')
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+' || echo '?')
  n_corpus=$(find "$work" -type f | wc -l)
  line=$(printf '%-10s %10s runs %6d s %8s exec/s  cov %6s  corpus %5d new + %d checked in' "$t" "$runs" \
         $((SECONDS - t0)) "$eps" "$cov" "$n_corpus" "$(find "$seeds" -type f | wc -l)")
  echo "fuzz: $line"
  summary+=("$line")
done
echo
echo "fuzz summary ($([ "$LONG" = 1 ] && echo "--long, $RUNS runs each" || echo "${SECONDS_EACH} s each"), $((SECONDS - start)) s in all):"
for l in "${summary[@]}"; do echo "  $l"; done
if [ "$status" -ne 0 ]; then echo "fuzz: FAILED"; exit 1; fi
echo "fuzz: no crash, leak, sanitizer report or broken property"
