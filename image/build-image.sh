#!/usr/bin/env bash
# Builds the kiosk's flashable arm64 disk image from Debian packages (mmdebstrap) with the firmware's .deb
# installed by dpkg. Usage: image/build-image.sh DEB OUT_DIR
#   DEB      the arm64 package (cmake --build build-arm64 && cpack -G DEB, as toolchains/package-check.sh)
#   BACKREACH_TOF_GADGET (environment): the virtual kiosk's USB ToF gadget program to install with its unit
#   OUT_DIR  receives disk.img (GPT, one ext4 root partition: what is written to the SD card / eMMC),
#            vmlinuz and initrd.img (the kernel and initramfs the virtual kiosk boots with -kernel), and
#            build.txt (package versions, times).
# The expensive part, the Debian base (image/packages.list and the settings below; no firmware), is cached as
# a tarball under $BACKREACH_IMAGE_CACHE (default /var/cache/backreach) in image-<key>, key = a hash of the
# package list and the base recipe in this script. Every build then unpacks the base, installs the current .deb with apt
# (offline: its dependencies are in the base), adds the kiosk configuration (image/guest/) and writes the
# disk image. Needs root, mmdebstrap, qemu-user-static with binfmt_misc (toolchains/install-deps.sh).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
base_only=0
if [ "${1:-}" = "--base-only" ]; then
  base_only=1
else
  [ $# -eq 2 ] || { echo "usage: $0 DEB OUT_DIR | --base-only" >&2; exit 2; }
  deb="$(realpath "$1")"; out="$2"
  [ -f "$deb" ] || { echo "build-image: no package $deb" >&2; exit 2; }
  dpkg-deb -f "$deb" Architecture | grep -qx arm64 || { echo "build-image: $deb is not an arm64 package" >&2; exit 2; }
  mkdir -p "$out"; out="$(realpath "$out")"
fi
SUITE=bookworm
MIRROR="${BACKREACH_MIRROR:-http://deb.debian.org/debian}"
IMAGE_MB="${BACKREACH_IMAGE_MB:-1536}"   # the root partition's size
T0=$(date +%s)
log() { printf '[build-image %4ds] %s\n' "$(( $(date +%s) - T0 ))" "$*"; }

# binfmt_misc must run arm64 maintainer scripts through qemu-user.
if [ ! -e /proc/sys/fs/binfmt_misc/qemu-aarch64 ]; then
  echo "build-image: qemu-aarch64 is not registered with binfmt_misc (run toolchains/install-deps.sh)" >&2
  exit 2
fi

pkgs=$(grep -v '^\s*#' "$here/packages.list" | grep -v '^\s*$' | paste -sd, -)
# SOURCE_DATE_EPOCH: the same packages give the same tarball.
EPOCH="${SOURCE_DATE_EPOCH:-1700000000}"
# The key: every input of the base, i.e. the package list, the base recipe (the lines between the two markers
# below) and the values it uses from outside them (suite, epoch). Not in it: the mirror's own updates (a
# point release); delete the cache folder to take them.
key=$( (cat "$here/packages.list"; sed -n '/^# --- base recipe/,/^# --- end of the base recipe/p' "$0"
        echo "suite $SUITE epoch $EPOCH") | sha256sum | cut -c1-16)
cache_root="${BACKREACH_IMAGE_CACHE:-/var/cache/backreach}"
cache="$cache_root/image-$key"
base="$cache/base.tar"
if [ -f "$base" ]; then
  log "base: cached $cache"
else
# --- base recipe (its text is part of the cache key) ---
  log "base: building (cache miss, key $key): mmdebstrap $SUITE arm64"
  mkdir -p "$cache"
  tb=$(date +%s)
  # The initramfs holds only what the root file system and PID 1 need: virtio PCI and block, ext4, and the
  # hardware watchdog's driver (systemd opens the watchdog when it starts, before modules-load.d runs).
  SOURCE_DATE_EPOCH="$EPOCH" mmdebstrap --mode=root --format=tar --variant=apt --architectures=arm64 \
    --include="$pkgs" \
    --aptopt='Acquire::Languages "none"' \
    --dpkgopt='path-exclude=/usr/share/man/*' --dpkgopt='path-exclude=/usr/share/locale/*' \
    --dpkgopt='path-exclude=/usr/share/doc/*' --dpkgopt='path-include=/usr/share/doc/backreach/*' \
    --essential-hook='mkdir -p "$1/etc/initramfs-tools/conf.d" && echo "COMPRESS=gzip" > "$1/etc/initramfs-tools/conf.d/compress"' \
    --essential-hook='echo "MODULES=list" > "$1/etc/initramfs-tools/conf.d/modules" && mkdir -p "$1/usr/share/initramfs-tools/modules.d" && printf "virtio_pci\nvirtio_blk\next4\ni6300esb\n" > "$1/usr/share/initramfs-tools/modules.d/kiosk"' \
    --customize-hook='echo kiosk > "$1/etc/hostname"' \
    --customize-hook='printf "LABEL=kiosk-root / ext4 defaults,errors=remount-ro 0 1\n" > "$1/etc/fstab"' \
    --customize-hook='mkdir -p "$1/var/log/journal" "$1/etc/systemd/journald.conf.d" && printf "[Journal]\nStorage=persistent\n" > "$1/etc/systemd/journald.conf.d/kiosk.conf"' \
    --customize-hook='chroot "$1" passwd -d root >/dev/null' \
    --customize-hook='rm -f "$1"/etc/machine-id && touch "$1"/etc/machine-id' \
    "$SUITE" "$base.part" "$MIRROR"
# --- end of the base recipe ---
  mv "$base.part" "$base"
  echo "$(( $(date +%s) - tb ))" > "$cache/build-seconds"
  log "base: built in $(cat "$cache/build-seconds") s -> $base ($(du -h "$base" | cut -f1))"
fi

[ "$base_only" = 1 ] && exit 0

work=$(mktemp -d /var/tmp/backreach-image.XXXXXX)
root="$work/root"
mkdir -p "$root"
trap 'umount "$root/proc" 2>/dev/null || true; rm -rf --one-file-system "$work"' EXIT
ti=$(date +%s)
tar --numeric-owner -xpf "$base" -C "$root"
log "base unpacked ($(( $(date +%s) - ti )) s)"

# The firmware, by dpkg (its dependencies are in the base): the package's maintainer scripts create the service user and its udev rules apply.
mount -t proc proc "$root/proc"
cp "$deb" "$root/tmp/backreach.deb"
chroot "$root" dpkg -i /tmp/backreach.deb >"$work/apt.log" 2>&1 || { cat "$work/apt.log"; exit 1; }
rm -f "$root/tmp/backreach.deb"
chroot "$root" systemd-sysusers >/dev/null 2>&1 || true
chroot "$root" systemctl enable backreach.service >/dev/null 2>&1
log "firmware installed by dpkg: $(chroot "$root" dpkg-query -W -f '${Package} ${Version} ${Architecture}' backreach)"

# The kiosk configuration of this image (image/guest/README-style comments in each file say why).
install -D -m 0644 "$here/guest/backreach.toml" "$root/etc/backreach/backreach.toml"
install -D -m 0644 "$here/guest/watchdog.conf" "$root/etc/systemd/system.conf.d/kiosk-watchdog.conf"
install -D -m 0644 "$here/guest/modules.conf" "$root/etc/modules-load.d/kiosk.conf"
# The virtual kiosk's test agent (runs the system checks in the guest and talks to image/vm.py).
install -D -m 0755 "$here/guest/agent.sh" "$root/usr/lib/backreach-vm/agent.sh"
install -D -m 0644 "$here/guest/backreach-vm-agent.service" "$root/etc/systemd/system/backreach-vm-agent.service"
install -D -m 0644 "$here/guest/backreach-vm.conf" "$root/etc/systemd/system/backreach.service.d/virtual-kiosk.conf"
install -D -m 0644 "$here/guest/watchdog-vm.conf" "$root/etc/systemd/system.conf.d/zz-virtual-kiosk-watchdog.conf"
chroot "$root" systemctl enable backreach-vm-agent.service >/dev/null 2>&1
# The USB ToF module as a gadget of the guest (BACKREACH_TOF_GADGET: the arm64 build's backreach-tof-gadget).
if [ -n "${BACKREACH_TOF_GADGET:-}" ]; then
  install -D -m 0755 "$BACKREACH_TOF_GADGET" "$root/usr/lib/backreach-vm/backreach-tof-gadget"
  install -D -m 0755 "$here/guest/tof-gadget.sh" "$root/usr/lib/backreach-vm/tof-gadget.sh"
  install -D -m 0644 "$here/guest/backreach-tof-gadget.service" "$root/etc/systemd/system/backreach-tof-gadget.service"
  chroot "$root" systemctl enable backreach-tof-gadget.service >/dev/null 2>&1
  log "USB ToF gadget: $BACKREACH_TOF_GADGET"
fi
# The UVC depth camera as a USB/IP device of the guest (BACKREACH_UVC_CAMERA: the arm64 build's backreach-uvc-camera;
# BACKREACH_UVC_FRAMES: a folder of 16-bit PGM depth frames in millimetres, the shared SR305 recordings).
if [ -n "${BACKREACH_UVC_CAMERA:-}" ]; then
  ls "${BACKREACH_UVC_FRAMES:?BACKREACH_UVC_CAMERA needs BACKREACH_UVC_FRAMES}"/*.pgm >/dev/null
  install -D -m 0755 "$BACKREACH_UVC_CAMERA" "$root/usr/lib/backreach-vm/backreach-uvc-camera"
  install -D -m 0755 "$here/guest/uvc-camera.sh" "$root/usr/lib/backreach-vm/uvc-camera.sh"
  install -d "$root/usr/lib/backreach-vm/sr305"
  install -m 0644 "$BACKREACH_UVC_FRAMES"/*.pgm "$root/usr/lib/backreach-vm/sr305/"
  install -D -m 0644 "$here/guest/backreach-uvc-camera.service" "$root/etc/systemd/system/backreach-uvc-camera.service"
  chroot "$root" systemctl enable backreach-uvc-camera.service >/dev/null 2>&1
  log "UVC depth camera: $BACKREACH_UVC_CAMERA, $(ls "$BACKREACH_UVC_FRAMES"/*.pgm | wc -l) frames from $BACKREACH_UVC_FRAMES"
fi
# The configuration passes the firmware's own check (the arm64 binary, through qemu-user).
chroot "$root" /usr/bin/backreach config check /etc/backreach/backreach.toml >/dev/null
umount "$root/proc"

kver=$(basename "$(ls "$root"/boot/vmlinuz-* | head -1)" | sed 's/^vmlinuz-//')
cp "$root/boot/vmlinuz-$kver" "$out/vmlinuz"
cp "$root/boot/initrd.img-$kver" "$out/initrd.img"
chroot "$root" dpkg-query -W -f '${Package} ${Version}\n' > "$out/packages.txt"

# The disk: GPT, one Linux partition from 1 MiB, the ext4 file system written at that offset (no loop device).
td=$(date +%s)
img="$out/disk.img"
rm -f "$img"
truncate -s $(( (IMAGE_MB + 2) * 1024 * 1024 )) "$img"
printf 'label: gpt\nstart=2048, size=%d, type=0FC63DAF-8483-4772-8E79-3D69D8477DE4, name="kiosk-root"\n' \
  $(( IMAGE_MB * 2048 )) | sfdisk -q "$img"
mkfs.ext4 -q -F -L kiosk-root -E offset=1048576 -d "$root" "$img" "${IMAGE_MB}M"
log "disk image $img (${IMAGE_MB} MiB root, $(du -h "$img" | cut -f1) on disk; $(( $(date +%s) - td )) s)"
{
  echo "base $cache (key $key; base build $(cat "$cache/build-seconds" 2>/dev/null || echo '?') s)"
  echo "kernel $kver"
  echo "firmware $(dpkg-deb -f "$deb" Version)"
  echo "image build $(( $(date +%s) - T0 )) s"
} > "$out/build.txt"
log "done in $(( $(date +%s) - T0 )) s"
