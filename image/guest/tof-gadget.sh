#!/bin/bash
# The virtual kiosk's USB ToF module: a configfs gadget with one FunctionFS function (the USB ToF protocol,
# drivers/usb_tof/PROTOCOL.md, served by /usr/lib/backreach-vm/backreach-tof-gadget), bound to dummy_hcd's
# UDC, so that the guest's own USB host side (usbfs, udev, libusb) sees the module plugged in.
# `tof-gadget.sh unplug` / `replug` unbind and bind the UDC: the cable pulled and put back.
set -eu
G=/sys/kernel/config/usb_gadget/tof
FFS=/dev/usb-ffs/tof
udc() { ls /sys/class/udc | head -1; }
case "${1:-run}" in
  unplug) echo "" > "$G/UDC"; exit 0 ;;
  replug) udc > "$G/UDC"; exit 0 ;;
  run) ;;
  *) echo "usage: $0 [run|unplug|replug]" >&2; exit 2 ;;
esac
modprobe dummy_hcd
modprobe libcomposite
modprobe usb_f_fs
mountpoint -q /sys/kernel/config || mount -t configfs none /sys/kernel/config
mkdir -p "$G"
echo 0x1209 > "$G/idVendor"     # drivers/usb_tof/tof_protocol.hpp: kDefaultVid / kDefaultPid
echo 0xb7c0 > "$G/idProduct"
echo 0x0200 > "$G/bcdUSB"
echo 0x0100 > "$G/bcdDevice"
mkdir -p "$G/strings/0x409" "$G/configs/c.1/strings/0x409" "$G/functions/ffs.tof"
echo "backreach" > "$G/strings/0x409/manufacturer"
echo "backreach ToF module (virtual kiosk)" > "$G/strings/0x409/product"
echo "BRT-GADGET-0001" > "$G/strings/0x409/serialnumber"
echo "ToF" > "$G/configs/c.1/strings/0x409/configuration"
echo 250 > "$G/configs/c.1/MaxPower"
[ -e "$G/configs/c.1/ffs.tof" ] || ln -s "$G/functions/ffs.tof" "$G/configs/c.1/"
mkdir -p "$FFS"
mountpoint -q "$FFS" || mount -t functionfs tof "$FFS"
rm -f /run/tof-gadget.ready
/usr/lib/backreach-vm/backreach-tof-gadget "$FFS" --ready /run/tof-gadget.ready &
gadget=$!
for ((i = 0; i < 120; i++)); do [ -e /run/tof-gadget.ready ] && break; kill -0 $gadget || exit 1; sleep 0.5; done
[ -e /run/tof-gadget.ready ] || { echo "tof-gadget.sh: the gadget did not write its descriptors in 60 s"; exit 1; }
u=$(udc)
[ -n "$u" ] || { echo "tof-gadget.sh: no UDC (dummy_hcd not loaded?)"; exit 1; }
echo "$u" > "$G/UDC"
echo "tof-gadget.sh: bound to $u"
wait $gadget
