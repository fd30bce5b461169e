#!/usr/bin/env bash
# The host unit tests that matter for memory and threading bugs, built with clang and run once with
#  - AddressSanitizer + UndefinedBehaviorSanitizer (build dir BASE/build-asan): the parsers (PCD, PGM/PNG,
#    LZF, recordings, deadline log, configuration, the USB ToF protocol and stream), the fuzz corpora, the
#    pipeline, the base rings, the executive, the supervisor/health and the black box / recorder;
#  - ThreadSanitizer (BASE/build-tsan): the threaded tests (rings, executive, logger, supervisor, black box,
#    recorder).
# Only these test targets (and what they link) are built: the whole tree is not. Every report is fatal
# (-fno-sanitize-recover=all, halt_on_error): the script exits non-zero on any report or failed test.
# Usage: toolchains/sanitize.sh [BASE (default .)] [asan|tsan|all (default all)]
# ccache is used when present (CCACHE_DIR as set, or ~/.ccache). JOBS defaults to the number of CPUs.
set -euo pipefail
cd "$(dirname "$0")/.."
BASE="${1:-.}"
WHAT="${2:-all}"
JOBS="${JOBS:-$(nproc)}"
source toolchains/sanitize-common.sh

# test_health (the supervisor) is not among them: it links the process-wide allocation counter, which
# replaces malloc and cannot coexist with the sanitizers' allocators (it aborts in munmap_chunk under ASan and
# crashes under TSan); the supervisor still runs inside the executive and board paths below.
ASAN_TESTS=(test_base test_io test_config test_miss_log test_executive test_record test_usb_tof_protocol
            test_usb_tof_streamer test_pipeline test_fuzz_corpus)
TSAN_TESTS=(test_base test_executive test_miss_log test_record)
# Within the TSan binaries, the tests that start threads (a sanitizer build is slow: the rest ran under ASan).
TSAN_FILTER='LatestSlot.*:SpscRing*:*Concurrent*:Executive*:MissLogWriter.*:Supervisor*:Health*:BlackBox*:Recorder*'

run_tests() {  # DIR FILTER TEST...
  local dir="$1" filter="$2"; shift 2
  local t
  for t in "$@"; do
    printf -- '---- %s %s\n' "$(basename "$dir")" "$t"
    local rc=0
    "$dir/bin/$t" --gtest_filter="$filter" --gtest_brief=1 > "$dir/$t.log" 2>&1 || rc=$?
    tail -n 25 "$dir/$t.log"
    if [ "$rc" -ne 0 ]; then echo "sanitize: $t failed under $(basename "$dir") (exit $rc)"; return 1; fi
  done
}

start=$SECONDS
if [ "$WHAT" = all ] || [ "$WHAT" = asan ]; then
  dir="$BASE/build-asan"
  configure_sanitized "$dir" asan
  step_t=$SECONDS
  cmake --build "$dir" -j "$JOBS" --target "${ASAN_TESTS[@]}"
  echo "sanitize: asan build $((SECONDS - step_t)) s"
  step_t=$SECONDS
  ASAN_OPTIONS="halt_on_error=1:abort_on_error=1:detect_leaks=1:strict_string_checks=1" \
  UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1" \
    run_tests "$dir" '*' "${ASAN_TESTS[@]}"
  echo "sanitize: asan tests $((SECONDS - step_t)) s"
fi
if [ "$WHAT" = all ] || [ "$WHAT" = tsan ]; then
  dir="$BASE/build-tsan"
  configure_sanitized "$dir" tsan
  step_t=$SECONDS
  cmake --build "$dir" -j "$JOBS" --target "${TSAN_TESTS[@]}"
  echo "sanitize: tsan build $((SECONDS - step_t)) s"
  step_t=$SECONDS
  TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1" run_tests "$dir" "$TSAN_FILTER" "${TSAN_TESTS[@]}"
  echo "sanitize: tsan tests $((SECONDS - step_t)) s"
fi
echo "sanitize: all clean ($((SECONDS - start)) s)"
