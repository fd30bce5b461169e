#!/usr/bin/env bash
# The host unit tests built with clang and run once with
#  - AddressSanitizer + UndefinedBehaviorSanitizer (build dir BASE/build-asan): every host unit test binary
#    (the parsers, the fuzz corpora, the pipeline, physics, renderer on Mesa's surfaceless EGL, face, the
#    board, the supervisor, the allocation-count tests); Mesa's own leaks are suppressed
#    (toolchains/lsan-mesa.supp, one reason per entry);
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

# Every host unit test binary (each backreach_test() of tests/, found in the CMake files so that a new one is
# covered without editing this list). The allocation counters detect a sanitizer build and count through
# the sanitizer's allocation hooks instead of replacing malloc (tests/alloc_counter, tests/render).
mapfile -t ASAN_TESTS < <(grep -rhoE '^\s*backreach_test\(\w+' --include=CMakeLists.txt tests | sed -E 's/.*\(//' | sort -u)
TSAN_TESTS=(test_base test_executive test_miss_log test_record)
# Within the TSan binaries, the tests that start threads (a sanitizer build is slow: the rest ran under ASan).
TSAN_FILTER='LatestSlot.*:SpscRing*:*Concurrent*:Executive*:MissLogWriter.*:Supervisor*:Health*:BlackBox*:Recorder*'

# The tests that run Mesa's llvmpipe (they render: the renderer on the surfaceless EGL platform, the
# application's display thread, the calibration's display) run without leak detection: llvmpipe's
# JIT-compiled shader code allocates from frames no unwinder can name (LeakSanitizer reports "<unknown
# module>", which no suppression can match, and the slow unwinder makes the run take minutes). Every other
# check of AddressSanitizer and UndefinedBehaviorSanitizer stays on for them. A new test that renders goes here.
NO_LEAK_CHECK=" test_render_gl test_render_startup test_render_alloc test_app_display test_calib_render test_start_calibration_display test_run_kinect2_kiosk "

# Emulated-device tests that need umockdev's preload in the process (run under umockdev-wrapper; the
# sanitizer's runtime then is not first in the library list, which it accepts with verify_asan_link_order=0).
UMOCKDEV_TESTS=(test_kinect2_emulated test_kinect2_cli test_run_kinect2_kiosk test_usb_tof_emulated test_kiosk_calibration)
# Of those, the ones whose run leaves GLib allocations (umockdev's testbed; LeakSanitizer's trace ends in
# g_malloc) for LeakSanitizer to report: without leak detection, every other check on.
UMOCKDEV_NO_LEAK_CHECK=" test_kiosk_calibration "

run_tests() {  # DIR FILTER TEST...
  local dir="$1" filter="$2"; shift 2
  local t
  for t in "$@"; do
    printf -- '---- %s %s\n' "$(basename "$dir")" "$t"
    local rc=0 extra=""
    case "$NO_LEAK_CHECK" in *" $t "*) extra=":detect_leaks=0"; echo "sanitize: $t without leak detection (Mesa's JIT code)";; esac
    ASAN_OPTIONS="${ASAN_OPTIONS:-}$extra" "$dir/bin/$t" --gtest_filter="$filter" --gtest_brief=1 > "$dir/$t.log" 2>&1 || rc=$?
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
  LSAN_OPTIONS="suppressions=$PWD/toolchains/lsan-mesa.supp:print_suppressions=0" \
  UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1" \
    run_tests "$dir" '*' "${ASAN_TESTS[@]}"
  if command -v umockdev-wrapper >/dev/null; then
    cmake --build "$dir" -j "$JOBS" --target "${UMOCKDEV_TESTS[@]}"
    for t in "${UMOCKDEV_TESTS[@]}"; do
      printf -- '---- %s %s (umockdev-wrapper)\n' "$(basename "$dir")" "$t"
      rc=0 leaks=1
      case "$NO_LEAK_CHECK" in *" $t "*) leaks=0; echo "sanitize: $t without leak detection (Mesa's JIT code)";; esac
      case "$UMOCKDEV_NO_LEAK_CHECK" in *" $t "*) leaks=0; echo "sanitize: $t without leak detection (umockdev's GLib)";; esac
      ASAN_OPTIONS="verify_asan_link_order=0:halt_on_error=1:abort_on_error=1:detect_leaks=$leaks:strict_string_checks=1" \
      UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1" \
        umockdev-wrapper "$dir/bin/$t" --gtest_brief=1 > "$dir/$t.log" 2>&1 || rc=$?
      tail -n 25 "$dir/$t.log"
      if [ "$rc" -ne 0 ]; then echo "sanitize: $t failed under $(basename "$dir") (exit $rc)"; exit 1; fi
    done
  else
    echo "sanitize: skipped ${UMOCKDEV_TESTS[*]}: umockdev-wrapper not installed"
  fi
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
