#!/usr/bin/env bash
# The backreach tool as a user runs it: real data in, JSON out; bad files and options give a clear message
# and a non-zero exit, never a crash. Usage: cli_test.sh BACKREACH DATA_DIR [EMULATOR...]
set -u
bin="$1"; data="$2"; shift 2
source "$(dirname "$0")/cli_lib.sh" "$bin" "$@"
expect_chars=400

bun="$data/pcl/bun0.pcd"
if [ -f "$bun" ]; then
  expect "detect bun0 with PCL's SOR settings keeps 352" 0 '"inliers":352' -- detect "$bun" --k 50 --k0 0 --alpha 1.0 --min-hand-points 10
  expect "detect --repeat reports medians" 0 '"repeat":5.*"knn":\{"median"' -- detect "$bun" --repeat 5
  expect "detect --dump writes stage clouds" 0 '"hand":' -- detect "$bun" --dump "$tmp/dump"
  for f in 1_cloud 2_inliers 3_hand_cluster; do
    if head -c 200 "$tmp/dump/$f.pcd" 2>/dev/null | grep -q "DATA binary"; then ok "dump $f.pcd is a PCD"; else bad "dump $f.pcd"; fi
  done
  expect "a dumped PCD reads back" 0 '"kind":"pcd"' -- detect "$tmp/dump/1_cloud.pcd"
  head -c 5000 "$bun" > "$tmp/trunc.pcd"
  expect "truncated PCD: clear error, exit 1" 1 'trunc.pcd' -- detect "$tmp/trunc.pcd"
else
  echo "skipped: bun0.pcd tests ($bun missing)"
fi
sr="$data/sr305-hands/20210326-230536/110.pgm"
if [ -f "$sr" ]; then
  expect "detect on a depth image with the nearest rule" 0 '"hand":true' -- detect "$sr" --intrinsics "$data/sr305-hands/intrinsics.json" --rule nearest
  expect "depth image without intrinsics" 2 'needs intrinsics' -- detect "$sr"
  # At full resolution a speck of 90 or more points (3 cm across) stands in front of the hand on frame 70: more
  # points than min_hand_points, so only its size rejects it, and the JSON says which cluster and why.
  expect "nearest rule: a speck with enough points is rejected by its size, and the JSON says so" 0 \
    '"rejected":\[.*\{"cluster":[0-9]+,"points":(8[0-9]|9[0-9]|[1-9][0-9]{2,}),"size_m":0\.0[0-4][0-9]*,"range_m":[0-9.]+,"why":"smaller_than_a_hand"\}.*"hand":true' -- \
    detect "${sr%/*}/70.pgm" --intrinsics "$data/sr305-hands/intrinsics.json" --rule nearest --downsample none
  head -c 100000 "$sr" > "$tmp/trunc.pgm"
  expect "truncated PGM: clear error" 1 'trunc.pgm' -- detect "$tmp/trunc.pgm" --fx 400 --fy 400 --cx 320 --cy 240
else
  echo "skipped: sr305 tests ($sr missing)"
fi
head -c 3000 /dev/urandom > "$tmp/garbage.bin"
expect "garbage file: clear error" 1 'garbage.bin' -- detect "$tmp/garbage.bin"
expect "missing file" 1 'nope.pcd' -- detect "$tmp/nope.pcd"
expect "bad option value" 2 '--k: 0 is out of range' -- detect x.pcd --k 0
expect "k0 >= k" 2 'k0' -- detect x.pcd --k 10 --k0 10
expect "unknown option" 2 "unknown option '--frobnicate'" -- detect x.pcd --frobnicate
expect "unknown command" 2 "unknown command" -- frobnicate
expect "sim runs and summarises" 0 '"summary":\{"frames":80' -- sim --frames 80 --quiet
expect "sim streams one JSON line per frame" 0 '"frame":79,' -- sim --frames 80
# The physics stage in the sim: per-frame dice counts, the hand toppling the wall, option checks.
expect "sim frames carry the dice counts" 0 '"dice":\{"moved":0,"fallen":0,' -- sim --frames 20
expect "sim: the hand topples dice" 0 '"dice":\{"moved":[1-9][0-9]*,"count":84,"fallen":[1-9]' -- sim --frames 160 --quiet
out="$("${run[@]}" sim --frames 20 --quiet --no-physics 2>/dev/null)"; rc=$?
if [ $rc -eq 0 ] && grep -q '"summary":{' <<<"$out" && ! grep -q '"dice"' <<<"$out"; then ok "sim --no-physics has no dice"
else bad "sim --no-physics (exit $rc): $(head -c 600 <<<"$out")"; fi
expect "sim --slab-z out of range" 2 '--slab-z: 9 is out of range' -- sim --slab-z 9
expect "sim --dice needs whole numbers" 2 'whole numbers' -- sim --dice 0,3
expect "sim: a wall too wide for the table" 2 'physics: slab x_centre' -- sim --dice 64,2
finish
