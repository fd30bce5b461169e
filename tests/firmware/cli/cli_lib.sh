# The shared part of the command-line test scripts (tests/**/*_test.sh), sourced once the script has taken
# its own arguments off, with the tool and the emulator words (if any) that run it:
#   source "$(dirname "$0")/cli_lib.sh" "$bin" "$@"
# It defines
#   run                 the command line that runs the tool: EMULATOR... BACKREACH
#   tmp                 a private temporary folder, removed when the script exits (an EXIT trap)
#   passes, fails       the counts of checks passed and failed
#   ok NAME, bad NAME   count one check and print "ok   NAME" or "FAIL NAME"
#   expect NAME RC PATTERN -- ARGS
#                       runs the tool with ARGS: passes on exit status RC with PATTERN (an extended regex) in
#                       stdout+stderr; a failure shows the first $expect_chars (600) characters of the output
#   finish [PREFIX]     prints "[PREFIX: ]N passed, M failed" and returns 0 only when no check failed: the
#                       script's last command, so that it is the script's exit status
run=("${@:2}" "$1")
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
fails=0; passes=0
ok() { passes=$((passes + 1)); echo "ok   $1"; }
bad() { fails=$((fails + 1)); echo "FAIL $1"; }

expect_chars=600
expect() {
  local name="$1" rc="$2" pat="$3"; shift 4
  local out; out="$("${run[@]}" "$@" 2>&1)"; local got=$?
  if [ "$got" -eq "$rc" ] && grep -qE -- "$pat" <<<"$out"; then ok "$name"; else
    bad "$name (exit $got, want $rc; output: $(head -c "$expect_chars" <<<"$out"))"; fi
}

finish() {
  echo "${1:+$1: }$passes passed, $fails failed"
  [ "$fails" -eq 0 ]
}
