#!/bin/bash
# The virtual kiosk's UVC depth camera: backreach-uvc-gadget on gadgetfs, bound to dummy_hcd's second UDC (the
# ToF module's configfs gadget holds the first), so that the guest's own uvcvideo binds to it and makes the
# V4L2 capture node that streams the shared SR305 depth frames as Z16. Stopping the unit is the cable pulled
# (the gadget closes ep0 and the device leaves the bus); starting it again is the cable put back.
set -eu
FRAMES=/usr/lib/backreach-vm/sr305
modprobe dummy_hcd num=2
modprobe gadgetfs
# gadgetfs takes the first UDC that has no gadget when it is mounted and bound: the ToF module's first.
if [ -x /usr/lib/backreach-vm/tof-gadget.sh ]; then
  for ((i = 0; i < 120; i++)); do
    [ -n "$(cat /sys/kernel/config/usb_gadget/tof/UDC 2>/dev/null)" ] && break
    sleep 0.5
  done
fi
mkdir -p /dev/gadget
mountpoint -q /dev/gadget || mount -t gadgetfs gadgetfs /dev/gadget
rm -f /run/uvc-gadget.ready
exec /usr/lib/backreach-vm/backreach-uvc-gadget /dev/gadget "$FRAMES"/*.pgm --ready /run/uvc-gadget.ready
