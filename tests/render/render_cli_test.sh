#!/usr/bin/env bash
# `backreach render` as a maintainer runs it: a short headless run writes a Y4M video whose header and size
# match the options and PNG snapshots; bad options give a clear message and exit 2.
# Usage: render_cli_test.sh BACKREACH [EMULATOR...] (small images, so that it also runs under qemu).
set -u
bin="$1"; shift
source "$(dirname "$0")/../firmware/cli/cli_lib.sh" "$bin" "$@"
expect_chars=400

expect "short run: per-frame lines and a summary" 0 '"summary":\{"frames":12,' -- \
  render --frames 12 --size 160x96 --video "$tmp/run.y4m" --png "$tmp/png" --png-every 5
head -c 64 "$tmp/run.y4m" | head -n 1 | grep -q '^YUV4MPEG2 W160 H96 F200:9 Ip A1:1 C420jpeg$' && ok "y4m header" || bad "y4m header"
hdr=$(head -n 1 "$tmp/run.y4m" | wc -c)
want=$((hdr + 12 * (6 + 160 * 96 * 3 / 2)))
[ "$(stat -c %s "$tmp/run.y4m")" -eq "$want" ] && ok "y4m holds 12 frames of 4:2:0" || bad "y4m size $(stat -c %s "$tmp/run.y4m") want $want"
n=$(ls "$tmp/png" 2>/dev/null | grep -c '^frame_.*\.png$')
[ "$n" -eq 3 ] && ok "3 PNG snapshots (frames 0, 5, 10)" || bad "PNG snapshots: $n"
head -c 8 "$tmp/png/frame_00005.png" | od -An -c | grep -q 'P   N   G' && ok "snapshot is a PNG" || bad "snapshot is not a PNG"
expect "Dubois 4:4:4" 0 '"anaglyph":"dubois"' -- render --frames 2 --size 64x48 --anaglyph dubois --video "$tmp/d.y4m" --chroma 444 --quiet
head -n 1 "$tmp/d.y4m" | grep -q 'C444' && ok "4:4:4 header" || bad "4:4:4 header"
expect "render times in every frame line" 0 '"render_ms":[0-9.e+-]+,"submit_ms"' -- render --frames 1 --size 32x32
expect "unknown anaglyph mode" 2 "'rainbow' is not mask, dubois" -- render --anaglyph rainbow
expect "bad size" 2 "is not WxH" -- render --size 10x
expect "odd size with 4:2:0" 2 "even width and height" -- render --size 33x32 --video "$tmp/odd.y4m"
expect "unwritable video path" 1 "cannot create" -- render --frames 1 --size 32x32 --video /nonexistent-dir/v.y4m
expect "eye separation out of range" 2 "out of range" -- render --eye-sep 0.5

finish
