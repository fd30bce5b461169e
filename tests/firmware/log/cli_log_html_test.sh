#!/usr/bin/env bash
# backreach log --html as a maintainer uses it: a run with a periodic stall in one stage is rendered and
# opened in headless Chromium (screenshot and rendered DOM: the sections are there, the stalled stage tops
# the blame bars, the image is not blank); a damaged log says so and still draws the rest; a fleet of
# three kiosks lists the stalled one first. Under emulation (an EMULATOR given) every stage is 10-50x
# slower and misses by itself, so the blame and the fleet are checked on synthetic logs (make_log.py)
# and the real run is kept to a few frames.
# Usage: cli_log_html_test.sh BACKREACH [EMULATOR...]
# BACKREACH_SCREENSHOT_OUT=FILE keeps the screenshot (the README's docs/log-report.png).
set -u
bin="$1"; shift
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/../cli/cli_lib.sh" "$bin" "$@"
emulated=0; [ $# -gt 0 ] && emulated=1

# BACKREACH_CHROMIUM names the browser (set and empty: none, to see the skip).
chromium="${BACKREACH_CHROMIUM-$(command -v chromium || command -v chromium-browser || true)}"
if [ -z "$chromium" ]; then
  echo "skipped: chromium is not installed (Debian package chromium, in toolchains/install-deps.sh)"
  exit 77
fi

# Opens FILE.html in headless Chromium: the rendered DOM to FILE.dom, a screenshot to FILE.png.
browse() {
  timeout 60 "$chromium" --headless --no-sandbox --disable-gpu --hide-scrollbars --user-data-dir="$tmp/chrome" \
    --no-first-run --window-size=1250,2600 --force-device-scale-factor=0.6 --screenshot="$1.png" --dump-dom \
    "file://$1.html" >"$1.dom" 2>"$1.chrome.err"
}

# PNG check (python's zlib; no imaging library): the pixels are decoded and counted.
png_stats() {
  python3 - "$1" <<'PY'
import struct, sys, zlib
b = open(sys.argv[1], "rb").read()
assert b[:8] == b"\x89PNG\r\n\x1a\n"
pos, idat, w = 8, b"", 0
while pos < len(b):
    n, t = struct.unpack(">I4s", b[pos:pos + 8])
    d = b[pos + 8:pos + 8 + n]
    if t == b"IHDR":
        w, h, depth, ctype = struct.unpack(">IIBB", d[:10])
        assert depth == 8 and ctype in (2, 6), (depth, ctype)
        bpp = 3 if ctype == 2 else 4
    elif t == b"IDAT":
        idat += d
    pos += 12 + n
raw = zlib.decompress(idat)
stride = w * bpp
prev = bytearray(stride)
rows = []
for y in range(h):
    f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
    for i in range(stride):
        a = line[i - bpp] if i >= bpp else 0
        c = prev[i - bpp] if i >= bpp else 0
        up = prev[i]
        if f == 1: line[i] = (line[i] + a) & 255
        elif f == 2: line[i] = (line[i] + up) & 255
        elif f == 3: line[i] = (line[i] + (a + up) // 2) & 255
        elif f == 4:
            p = a + up - c; pa, pb, pc = abs(p - a), abs(p - up), abs(p - c)
            line[i] = (line[i] + (a if pa <= pb and pa <= pc else up if pb <= pc else c)) & 255
    rows.append(line); prev = line
nonwhite = red = 0
for line in rows[::2]:
    for x in range(0, stride, bpp * 2):
        r, g, bl = line[x], line[x + 1], line[x + 2]
        if r < 245 or g < 245 or bl < 245: nonwhite += 1
        if r > 180 and g < 90 and bl < 90: red += 1
print(w, h, nonwhite, red)
PY
}

# ---- One kiosk: a run with a periodic stall in cluster (host), or a synthetic log (emulated) -----------
mkdir -p "$tmp/fleet/kiosk-a" "$tmp/fleet/kiosk-b" "$tmp/fleet/kiosk-c"
if [ $emulated -eq 0 ]; then
  # 80 ms every 15 frames: far over cluster's 2 ms budget and over the whole 45 ms deadline.
  "${run[@]}" run --unpaced --frames 60 --quiet --no-journal --no-physics --kiosk-serial KSN-A \
    --log "$tmp/fleet/kiosk-a/deadline.log" --blackbox "$tmp/fleet/kiosk-a/blackbox" \
    --fault stall:cluster:80@10x1/15 >"$tmp/run.json" 2>"$tmp/run.err"; rc=$?
  if [ $rc -eq 0 ]; then ok "run with a periodic stall in cluster"; else bad "run (exit $rc): $(tail -3 "$tmp/run.err")"; fi
else
  # A short real run on the emulated kiosk (its log must render too), then the synthetic kiosk log.
  "${run[@]}" run --unpaced --frames 6 --quiet --no-journal --no-physics --kiosk-serial KSN-EMU \
    --log "$tmp/emu.log" >"$tmp/run.json" 2>"$tmp/run.err"; rc=$?
  if [ $rc -eq 0 ]; then ok "short run under emulation"; else bad "run (exit $rc): $(tail -3 "$tmp/run.err")"; fi
  expect "the emulated run's log renders" 0 'wrote .*emu.html' -- log --html "$tmp/emu.html" "$tmp/emu.log"
  if grep -q 'KSN-EMU' "$tmp/emu.html"; then ok "its identity record names the kiosk"; else bad "no serial in emu.html"; fi
  python3 "$here/make_log.py" "$tmp/fleet/kiosk-a/deadline.log" --serial KSN-A --off 20-30 --stall cluster --stall-every 8000 \
    || bad "make_log.py"
fi
page="$tmp/report"
expect "log --html writes the page" 0 'wrote .*report.html' -- log --html "$page.html" "$tmp/fleet/kiosk-a/deadline.log"
size=$(stat -c %s "$page.html" 2>/dev/null || echo 0)
if [ "$size" -gt 5000 ] && [ "$size" -lt 400000 ]; then ok "page size $size bytes"; else bad "page size $size"; fi
if ! grep -q '<script' "$page.html" && ! grep -qE '(src|href)="https?:' "$page.html"; then ok "no script, nothing fetched"; else bad "script or remote reference in the page"; fi
first=$(grep -o 'class="blame-bar" data-stage="[^"]*"' "$page.html" | head -1 | sed 's/.*data-stage="//; s/"$//')
if [ "$first" = cluster ]; then ok "the stalled stage (cluster) tops the blame bars"; else bad "first blame bar: '$first'"; fi
if grep -q 'KSN-A' "$page.html" && grep -qE 'firmware</th><td class="l">[0-9]' "$page.html"; then ok "serial and firmware from the records"; else bad "identity missing"; fi
expect "log text names the kiosk from its records" 0 'kiosk KSN-A, firmware [0-9]' -- log "$tmp/fleet/kiosk-a/deadline.log"
if [ $emulated -eq 0 ]; then
  if grep -q 'class="dump" href="[^"]*blackbox-[0-9]*\.brec"' "$page.html"; then ok "worst frames link their black-box dumps"; else bad "no dump links"; fi
fi

browse "$page"; rc=$?
if [ $rc -eq 0 ] && [ -s "$page.png" ]; then ok "headless chromium rendered the page"; else bad "chromium (exit $rc): $(grep -v dbus "$page.chrome.err" | tail -3)"; fi
missing=""
for id in summary damage timeline health blame frame-time stage-times percentiles worst; do
  grep -q "<section id=\"$id\"" "$page.dom" || missing="$missing $id"
done
if [ -z "$missing" ]; then ok "every section in the rendered DOM"; else bad "sections missing from the DOM:$missing"; fi
svgs=$(grep -o '<svg' "$page.dom" | wc -l); rects=$(grep -o '<rect' "$page.dom" | wc -l)
# The timeline, the blame bars, the frame-time histogram and one histogram per stage (9).
if grep -q 'No damage' "$page.dom" && [ "$svgs" -ge 12 ] && [ "$rects" -gt 15 ]; then ok "rendered DOM holds the drawings ($svgs svg, $rects rect)"; else bad "DOM drawings: $svgs svg, $rects rect"; fi
read -r w h nonwhite red < <(png_stats "$page.png" 2>"$tmp/png.err" || echo "0 0 0 0")
if [ "${w:-0}" -gt 600 ] && [ "${nonwhite:-0}" -gt 5000 ] && [ "${red:-0}" -gt 200 ]; then
  ok "screenshot not blank (${w}x${h}, $nonwhite drawn and $red red samples)"
else
  bad "screenshot blank or unreadable: $w $h $nonwhite $red $(cat "$tmp/png.err")"
fi
[ -n "${BACKREACH_SCREENSHOT_OUT:-}" ] && cp "$page.png" "$BACKREACH_SCREENSHOT_OUT"

# ---- Health events: a camera unplugged and back, a hung thread (the watchdog kicks withheld) --------------
if [ $emulated -eq 0 ]; then
  "${run[@]}" run --frames 100 --quiet --no-journal --no-physics --kiosk-serial KSN-H --log "$tmp/health.log" \
    --fault unplug:5@10 --fault hang:tof_io@8 >/dev/null 2>"$tmp/health.err"
  kicks=$(grep -o 'kicks withheld [0-9]*' "$tmp/health.err" | grep -o '[0-9]*$')
  "${run[@]}" log --html "$tmp/health.html" "$tmp/health.log" 2>/dev/null
  if [ "${kicks:-0}" -gt 0 ] && grep -q "watchdog kicks withheld in [0-9]* record(s) ($kicks checks); camera lost 1 time(s), back 1 time(s)" "$tmp/health.html" &&
     grep -q 'class="event"' "$tmp/health.html"; then
    ok "health events on the page: camera lost and back, $kicks kicks withheld (as the run counted)"
  else
    bad "health events: run counted ${kicks:-none}; page: $(grep -o '<p>Starts[^<]*' "$tmp/health.html")"
  fi
else
  echo "skipped (emulated): the health-event run is paced and timed by wall-clock thresholds (checked on the host)"
fi

# ---- A damaged log: cut mid-record and corrupted; the page says so and draws the rest -----------------
log="$tmp/fleet/kiosk-a/deadline.log"
n=$(stat -c %s "$log")
head -c $((n - 50)) "$log" >"$tmp/damaged.log"
printf '\xde\xad\xbe\xef\xde\xad\xbe\xef' | dd of="$tmp/damaged.log" bs=1 seek=500 conv=notrunc 2>/dev/null
expect "damaged log: rendered, warnings on stderr" 0 'warning: .*unreadable' -- log --html "$tmp/damaged.html" "$tmp/damaged.log"
if grep -q 'This log is damaged' "$tmp/damaged.html" && grep -q 'bad record(s) skipped' "$tmp/damaged.html" &&
   grep -q 'trailing byte(s) of an incomplete record' "$tmp/damaged.html"; then ok "damage stated plainly"; else bad "damage not stated"; fi
first=$(grep -o 'class="blame-bar" data-stage="[^"]*"' "$tmp/damaged.html" | head -1 | sed 's/.*data-stage="//; s/"$//')
if [ "$first" = cluster ] && grep -q 'id="timeline-svg"' "$tmp/damaged.html" && grep -q 'class="frame-hist"' "$tmp/damaged.html"; then
  ok "the rest still drawn"; else bad "damaged page lacks its drawings (first bar '$first')"; fi
expect "version 1 log: rendered, says what it lacks" 0 'wrote' -- log --html "$tmp/v1.html" "$here/data/v1-deadline.log"
if grep -q 'holds no event records' "$tmp/v1.html"; then ok "version 1 log: no health events, said so"; else bad "v1 page"; fi

# ---- A fleet of three kiosks; kiosk-a has the periodic stall ---------------------------------------------
if [ $emulated -eq 0 ]; then
  for k in b c; do
    "${run[@]}" run --unpaced --frames 60 --quiet --no-journal --no-physics --kiosk-serial "KSN-${k^^}" \
      --log "$tmp/fleet/kiosk-$k/deadline.log" >/dev/null 2>"$tmp/run-$k.err" || bad "run kiosk-$k: $(tail -2 "$tmp/run-$k.err")"
  done
else
  python3 "$here/make_log.py" "$tmp/fleet/kiosk-b/deadline.log" --serial KSN-B --noise-every 80000 || bad "make_log.py b"
  python3 "$here/make_log.py" "$tmp/fleet/kiosk-c/deadline.log" --serial KSN-C --noise-every 40000 --off 5-9 || bad "make_log.py c"
fi
mkdir -p "$tmp/out"
expect "fleet page written" 0 'wrote .*fleet.html .* and 3 kiosk page' -- log --html "$tmp/out/fleet.html" \
  "$tmp/fleet/kiosk-b" "$tmp/fleet/kiosk-a" "$tmp/fleet/kiosk-c"
order=$(grep -o '<tr class="kiosk"><td>[0-9]*</td><td class="l"><a href="[^"]*">[^<]*' "$tmp/out/fleet.html" | sed 's/.*">//' | tr '\n' ' ')
if [ "${order%% *}" = kiosk-a ]; then ok "the stalled kiosk first: $order"; else bad "fleet order: '$order'"; fi
if [ "$(grep -c '<svg class="spark"' "$tmp/out/fleet.html")" -eq 3 ]; then ok "a sparkline per kiosk"; else bad "sparklines"; fi
pages=0
for k in a b c; do
  p="$tmp/out/fleet-kiosk-$k.html"
  if [ -f "$p" ] && grep -q "href=\"fleet-kiosk-$k.html\"" "$tmp/out/fleet.html" && grep -q 'href="fleet.html"' "$p" &&
     grep -q "KSN-${k^^}" "$p"; then pages=$((pages + 1)); fi
done
if [ $pages -eq 3 ]; then ok "each kiosk's page, linked both ways, named from its records"; else bad "kiosk pages: $pages of 3"; fi
hash_of() { grep -o 'configuration hash</th><td class="l">[0-9a-f]*' "$1" | grep -o '[0-9a-f]*$'; }
hb=$(hash_of "$tmp/out/fleet-kiosk-b.html"); hc=$(hash_of "$tmp/out/fleet-kiosk-c.html")
if [ -n "$hb" ] && [ "$hb" = "$hc" ]; then ok "same configuration, same hash ($hb)"; else bad "hashes b '$hb' c '$hc'"; fi
if [ $emulated -eq 0 ]; then
  hh=$(hash_of "$tmp/health.html")  # that run was paced: another configuration
  if [ -n "$hh" ] && [ "$hh" != "$hb" ]; then ok "another configuration, another hash ($hh)"; else bad "paced run's hash '$hh' vs '$hb'"; fi
fi
expect "files and folders mixed: refused" 2 'not both' -- log --html "$tmp/x.html" "$tmp/fleet/kiosk-a" "$log"
expect "--html with --json: refused" 2 'exclusive' -- log --html "$tmp/x.html" --json "$log"

finish "log --html"
