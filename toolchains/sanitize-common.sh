# Sourced by toolchains/sanitize.sh and toolchains/fuzz.sh: configures a clang build tree with sanitizers.
#   configure_sanitized DIR asan|tsan
# asan: AddressSanitizer + UndefinedBehaviorSanitizer, and -fsanitize=fuzzer-no-link so that the same tree
# also builds the libFuzzer targets (BACKREACH_FUZZ=ON): sanitize.sh and fuzz.sh share build-asan.
# (-fno-sanitize=vptr: the firmware is -fno-rtti, GoogleTest is not; the vptr check needs RTTI on both sides.)
# tsan: ThreadSanitizer. Both at -O1 with line tables only (reports name file and line; full debug
# information would double the build time), every report fatal, warnings not errors (the tree is -Werror with
# gcc; clang warns about other things). Benchmarks and the render/face areas are not needed here.
configure_sanitized() {
  local dir="$1" kind="$2" flags
  case "$kind" in
    asan) flags="-fsanitize=address,undefined,fuzzer-no-link -fno-sanitize=vptr -fno-sanitize-recover=all -fno-omit-frame-pointer" ;;
    tsan) flags="-fsanitize=thread -fno-omit-frame-pointer" ;;
    *) echo "configure_sanitized: unknown kind $kind" >&2; return 2 ;;
  esac
  local launcher=()
  if command -v ccache >/dev/null; then
    export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}"
    launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  fi
  local gen=()
  command -v ninja >/dev/null && gen=(-G Ninja)
  mkdir -p "$dir"
  cmake -S . -B "$dir" "${gen[@]}" "${launcher[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" \
    -DCMAKE_C_FLAGS="$flags" -DCMAKE_CXX_FLAGS="$flags" \
    -DCMAKE_EXE_LINKER_FLAGS="${flags/,fuzzer-no-link/}" \
    -DBACKREACH_WERROR=OFF -DBACKREACH_BENCHMARKS=OFF -DBACKREACH_FUZZ="$([ "$kind" = asan ] && echo ON || echo OFF)" \
    > "$dir/configure.log" 2>&1 || { cat "$dir/configure.log"; return 1; }
}
