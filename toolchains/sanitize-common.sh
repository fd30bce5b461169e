# Sourced by toolchains/sanitize.sh and toolchains/fuzz.sh: configures a clang build tree with sanitizers
# (the CMakePresets.json presets "asan" and "tsan", in the build directory given).
#   configure_sanitized DIR asan|tsan
# asan: AddressSanitizer + UndefinedBehaviorSanitizer, and -fsanitize=fuzzer-no-link so that the same tree
# also builds the libFuzzer targets (BACKREACH_FUZZ=ON): sanitize.sh and fuzz.sh share build-asan.
# (-fno-sanitize=vptr: the firmware is -fno-rtti, GoogleTest is not; the vptr check needs RTTI on both sides.)
# tsan: ThreadSanitizer. Both at -O1 with line tables only (reports name file and line; full debug
# information would double the build time), every report fatal, warnings not errors (the tree is -Werror with
# gcc; clang warns about other things). Benchmarks and the render/face areas are not needed here.
configure_sanitized() {
  local dir="$1" kind="$2"
  case "$kind" in
    asan | tsan) ;;
    *) echo "configure_sanitized: unknown kind $kind" >&2; return 2 ;;
  esac
  local launcher=()
  if command -v ccache >/dev/null; then
    export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}"
    launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  fi
  mkdir -p "$dir"
  # The flags are the preset's (CMakePresets.json "asan" / "tsan"): one definition for CI and a desk.
  cmake --preset "$kind" -S . -B "$dir" "${launcher[@]}" > "$dir/configure.log" 2>&1 || { cat "$dir/configure.log"; return 1; }
}
