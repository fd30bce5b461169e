#!/bin/bash
# The virtual kiosk's UVC depth camera: backreach-uvc-camera attached to the guest's USB/IP virtual host
# controller (vhci_hcd), so that the guest's own usbcore and uvcvideo see a UVC camera plugged in and make the
# V4L2 capture node that streams the shared SR305 depth frames as Z16. Stopping the unit is the cable pulled
# (the connection closes and the device leaves the bus); starting it again is the cable put back.
set -eu
modprobe vhci-hcd
rm -f /run/uvc-camera.ready
exec /usr/lib/backreach-vm/backreach-uvc-camera /usr/lib/backreach-vm/sr305/*.pgm --ready /run/uvc-camera.ready
