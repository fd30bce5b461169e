#!/usr/bin/env bash
# Builds the Debian package from a build tree (cpack -G DEB) and checks it: the files a kiosk needs are in
# it, the binary is for the package's architecture, the control fields and maintainer scripts are there,
# and the systemd unit passes `systemd-analyze verify` with no warning (pointed at this build's binary,
# since the package is not installed here). Usage: package-check.sh BUILD_DIR ARCH (amd64 | arm64)
set -euo pipefail
build="$1"; arch="$2"
repo="$(cd "$(dirname "$0")/.." && pwd)"
cd "$build"
rm -f backreach_*_"$arch".deb
cpack -G DEB >/dev/null
deb=$(ls backreach_*_"$arch".deb)
fails=0
check() { if eval "$2"; then echo "ok   $1"; else echo "FAIL $1"; fails=$((fails + 1)); fi; }
list=$(dpkg-deb -c "$deb")
info=$(dpkg-deb -I "$deb")
for f in ./usr/bin/backreach ./usr/lib/systemd/system/backreach.service ./usr/lib/udev/rules.d/60-backreach.rules \
         ./usr/lib/sysusers.d/backreach.conf ./usr/share/doc/backreach/README.md ./usr/share/doc/backreach/CONFIG.md \
         ./etc/backreach/backreach.toml ./usr/share/backreach/backreach.toml; do
  check "package holds $f" "grep -q ' $f\$' <<<\"\$list\""
done
check "Architecture: $arch" "grep -q 'Architecture: $arch' <<<\"\$info\""
# Box2D is built from source with the firmware's floating-point rules and linked in: no libbox2d2.
check "depends on libusb, not on libbox2d2" "grep -q 'Depends:.*libusb-1.0-0' <<<\"\$info\" && ! grep -q 'Depends:.*libbox2d' <<<\"\$info\""
check "postinst and prerm" "grep -q postinst <<<\"\$info\" && grep -q prerm <<<\"\$info\""
check "the configuration is a conffile" "dpkg-deb --ctrl-tarfile \"$deb\" | tar -xO ./conffiles | grep -qx /etc/backreach/backreach.toml"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
dpkg-deb -x "$deb" "$tmp/root"
want=$([ "$arch" = arm64 ] && echo "ARM aarch64" || echo "x86-64")
check "binary is $want" "file \"$tmp/root/usr/bin/backreach\" | grep -q '$want'"
unit="$tmp/root/usr/lib/systemd/system/backreach.service"
check "unit runs the packaged configuration" "grep -q '^ExecStart=/usr/bin/backreach run --config /etc/backreach/backreach.toml' \"$unit\""
for k in "Type=notify" "WatchdogSec=" "Restart=on-watchdog" "StartLimitAction=reboot" "User=backreach" \
         "LimitRTPRIO=" "LimitMEMLOCK=" "StateDirectory=backreach" "ProtectSystem=strict" "DeviceAllow=/dev/watchdog"; do
  check "unit sets $k" "grep -q '^$k' \"$unit\""
done
# systemd-analyze checks that ExecStart's program exists: point it at this build's host binary.
host_bin="$repo/build/bin/backreach"
[ -x "$host_bin" ] || host_bin=$(command -v true)
sed "s|/usr/bin/backreach|$host_bin|" "$unit" > "$tmp/backreach.service"
# The packaged configuration passes the firmware's own check (the host binary reads it).
if [ -x "$repo/build/bin/backreach" ]; then
  check "backreach config check on the packaged configuration" \
    "\"$repo/build/bin/backreach\" config check \"$tmp/root/etc/backreach/backreach.toml\" >/dev/null"
fi
# (set -e: the status is taken with `|| rc=$?`, so that a failing verify is reported below, not the end.)
rc=0
out=$(systemd-analyze verify "$tmp/backreach.service" 2>&1) || rc=$?
check "systemd-analyze verify: clean (rc $rc)" "[ $rc -eq 0 ] && [ -z \"\$out\" ]"
if [ -n "$out" ]; then echo "$out"; fi
echo "package $build/$deb: $fails problem(s)"
[ "$fails" -eq 0 ]
