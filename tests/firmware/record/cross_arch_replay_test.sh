#!/usr/bin/env bash
# Field replay across architectures: a recording and a black-box dump made on one architecture replay on the
# other with the same per-frame results (every frame's JSON line), the same result hash and the same physics
# state hash. Both directions: made on the host (x86-64), replayed under qemu-aarch64 by the arm64 build,
# and made under qemu-aarch64 by the arm64 build, replayed on the host.
#   cross_arch_replay_test.sh HOST_BACKREACH ARM64_BACKREACH QEMU
# Registered in the host build only (it needs the arm64 build too). Without the arm64 binary or qemu it
# prints "skipped" and exits 77, unless BACKREACH_CROSS_REQUIRED=1 (toolchains/test-all.sh), where that
# is a failure. Short on purpose: one 120-frame run per architecture, four replays under qemu (about 50 s
# of CPU time under qemu in all).
host_bin="$1" arm_bin="$2" qemu="$3"
if [ ! -x "$arm_bin" ] || [ ! -x "$qemu" ]; then
  if [ "${BACKREACH_CROSS_REQUIRED:-0}" = "1" ]; then
    echo "FAIL: needs the arm64 build ($arm_bin) and qemu-aarch64 ($qemu) (BACKREACH_CROSS_REQUIRED=1)"
    exit 1
  fi
  echo "skipped: needs the arm64 build ($arm_bin) and qemu-aarch64 ($qemu)"
  exit 77
fi
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
fails=0; passes=0
ok() { passes=$((passes + 1)); echo "ok   $1"; }
bad() { fails=$((fails + 1)); echo "FAIL $1"; }
host=("$host_bin")
arm=("$qemu" "$arm_bin")
frames=120

# replay WHO FILE OUT: every frame's line without timings, and the summary.
replay() {
  local -n who="$1"
  "${who[@]}" replay "$2" --no-timing >"$3.json" 2>"$3.err"
  echo $? >"$3.rc"
}
field() { grep -o "\"$2\":\"[0-9a-f]*\"" "$1.json" | tail -n 1 | cut -d'"' -f4; }
# compare NAME A B: same exit status 0, same frame lines, same result and physics hashes.
compare() {
  local name="$1" a="$2" b="$3"
  if [ "$(cat "$a.rc")" != 0 ] || [ "$(cat "$b.rc")" != 0 ]; then
    bad "$name: replay failed (exit $(cat "$a.rc") / $(cat "$b.rc")): $(head -c 400 "$a.err") $(head -c 400 "$b.err")"
    return
  fi
  local ha hb pa pb
  ha="$(field "$a" result_hash)" hb="$(field "$b" result_hash)" pa="$(field "$a" state_hash)" pb="$(field "$b" state_hash)"
  local na nb
  na="$(grep -c '"frame":' "$a.json")" nb="$(grep -c '"frame":' "$b.json")"
  if [ -n "$ha" ] && [ "$ha" = "$hb" ] && [ -n "$pa" ] && [ "$pa" = "$pb" ] && [ "$na" -gt 0 ] &&
     cmp -s <(grep -v '"summary"' "$a.json") <(grep -v '"summary"' "$b.json"); then
    ok "$name: $na frames alike, result hash $ha, physics state hash $pa"
  else
    bad "$name: result hash $ha / $hb, physics $pa / $pb, frames $na / $nb, first differing line: $(diff <(grep -v '"summary"' "$a.json") <(grep -v '"summary"' "$b.json") | head -n 3 | head -c 600)"
  fi
}
hands() { grep -o '"frames_with_hand":[0-9]*' "$1.json" | cut -d: -f2; }

# One run per architecture records every frame (--record) and keeps a black box that dumps on a deadline
# miss: a 400 ms stall of the clustering stage at frame 80, far beyond the 45 ms budget even under
# emulation (under emulation more frames may miss by themselves: any dump written on a miss will do). The
# run's own physics is left out on arm64 (--no-physics): a replay steps the physics from the frames.
record() {
  local -n who="$1"
  "${who[@]}" run --unpaced --frames $frames --record "$tmp/$1.brec" --blackbox "$tmp/bb-$1" \
    --fault stall:cluster:400@80 --no-log --no-journal --quiet "${@:2}" >/dev/null 2>"$tmp/$1-run.err" ||
    bad "$1 run --record --blackbox: $(head -c 400 "$tmp/$1-run.err")"
  if [ -f "$tmp/bb-$1/blackbox-000.brec" ]; then ok "$1: black box dumped on the miss"; else
    bad "$1: no black-box dump: $(head -c 400 "$tmp/$1-run.err")"; fi
}
record host
record arm --no-physics

# 1. The recording made on the host, replayed on both.
replay host "$tmp/host.brec" "$tmp/host-on-host"
replay arm "$tmp/host.brec" "$tmp/host-on-arm"
compare "host recording replayed on arm64" "$tmp/host-on-host" "$tmp/host-on-arm"
if [ "$(hands "$tmp/host-on-host")" -gt 0 ] 2>/dev/null; then ok "the recording has a hand in $(hands "$tmp/host-on-host") frames"; else bad "no frame with a hand: the comparison would be weak"; fi
if grep -q 'warning (arch): recorded on x86_64, replayed on aarch64 with the same floating-point rules' "$tmp/host-on-arm.err" &&
   ! grep -q 'warning\|refuse' "$tmp/host-on-host.err"; then ok "replay names the other architecture (and only then)"; else
  bad "arch warning: $(head -c 400 "$tmp/host-on-arm.err") / $(head -c 400 "$tmp/host-on-host.err")"; fi

# 2. The recording made on arm64 (under qemu), replayed on both.
replay host "$tmp/arm.brec" "$tmp/arm-on-host"
replay arm "$tmp/arm.brec" "$tmp/arm-on-arm"
compare "arm64 recording replayed on the host" "$tmp/arm-on-arm" "$tmp/arm-on-host"

# 3. The black-box dumps, each replayed on both.
for who in host arm; do
  [ -f "$tmp/bb-$who/blackbox-000.brec" ] || continue
  replay host "$tmp/bb-$who/blackbox-000.brec" "$tmp/bb-$who-on-host"
  replay arm "$tmp/bb-$who/blackbox-000.brec" "$tmp/bb-$who-on-arm"
  compare "$who black-box dump replayed on both" "$tmp/bb-$who-on-host" "$tmp/bb-$who-on-arm"
done

echo "cross-architecture replay: $passes passed, $fails failed"
[ "$fails" -eq 0 ]
