#!/bin/bash
# The virtual kiosk's system checks, run in the guest after the firmware's READY=1 (backreach-vm-agent.service).
# Reports to the host over /dev/virtio-ports/br.ctl, one line each:
#   BR READY <s>                the unit's READY=1, seconds since the kernel started
#   BR CHECK ok|FAIL|skip <name> <detail>   (skip: a check this image cannot run, the detail says why)
#   BR SCREEN                   asks the host for a screendump; the host answers "SHOT ok|FAIL <detail>"
#   BR LOG <text>               the guest journal's tail after a failed check
#   BR STATUS <text>            the firmware's STATUS= to systemd, on every change
#   BR DONE <failures>
# Every wait is bounded; the host bounds the whole run as well.
set -u
PORT=/dev/virtio-ports/br.ctl
exec 3<>"$PORT"
fails=0
say() { echo "BR $*" >&3; echo "BR $*"; }
journal_tail() {
  echo "BR LOG backreach STATUS=: $(systemctl show -p StatusText --value backreach)" >&3
  journalctl -b --no-pager -n 40 -u backreach | sed 's/^/BR LOG /' >&3
  journalctl -b --no-pager -n 15 -p warning | sed 's/^/BR LOG /' >&3
}
check() {  # check NAME DETAIL CONDITION...
  local name="$1" detail="$2"; shift 2
  if "$@"; then say CHECK ok "$name" "$detail"; else say CHECK FAIL "$name" "$detail"; fails=$((fails + 1)); journal_tail; fi
}
prop() { systemctl show -p "$1" --value backreach; }
wait_for() {  # wait_for SECONDS CONDITION...: polls every second
  local t=$1; shift
  for ((i = 0; i < t; i++)); do "$@" && return 0; sleep 1; done
  return 1
}
active() { [ "$(systemctl is-active backreach)" = active ]; }
# replug_check NAME TAG UNIT FIRST WAIT UNPLUG REPLUG LIMIT TOF_ARGS...: a camera pulled and put back while
# streaming. `backreach tof TOF_ARGS` runs as the service user (at most LIMIT s; stdout /run/TAG.json, stderr
# /run/TAG.err); once FIRST frames are out, UNPLUG, 3 s, REPLUG (commands); the run (waited for up to WAIT s)
# must exit 0 having reconnected. Otherwise the tail of the camera's UNIT joins the log.
replug_check() {
  local name=$1 tag=$2 unit=$3 first=$4 wait_s=$5 unplug=$6 replug=$7 limit=$8; shift 8
  local out=/run/$tag.json err=/run/$tag.err rcf=/run/$tag.rc before rc reconnects
  rm -f "$rcf"
  ( as_user timeout "$limit" backreach tof "$@" >"$out" 2>"$err"
    echo $? > "$rcf" ) &
  wait_for 120 bash -c '[ "$(grep -c "\"seq\"" "$0" 2>/dev/null)" -ge "$1" ]' "$out" "$first"
  before=$(grep -c '"seq"' "$out" 2>/dev/null)
  "$unplug"
  sleep 3
  "$replug"
  wait_for "$wait_s" test -e "$rcf"
  rc=$(cat "$rcf" 2>/dev/null || echo none)
  reconnects=$(grep -o 'reconnects [0-9]*' "$err" | tail -1 | cut -d' ' -f2)
  check "$name unplugged and replugged: the driver recovers" "rc $rc, unplugged after $before frames, reconnects ${reconnects:-?}: $(tail -2 "$err" | paste -sd' ' | cut -c1-220)" \
    test "$rc" = 0 -a "${reconnects:-0}" -ge 1
  [ "$rc" = 0 ] && [ "${reconnects:-0}" -ge 1 ] || journalctl -b --no-pager -n 25 -u "$unit" | sed 's/^/BR LOG /' >&3
}

# The firmware's health as it tells systemd (STATUS=: the thread that is late or silent), on every change,
# for the host's log: a watchdog restart then says which thread stopped the kicks.
(
  last=""
  while :; do
    st=$(systemctl show -p StatusText --value backreach 2>/dev/null)
    [ "$st" != "$last" ] && { echo "BR STATUS $st" >&3; last=$st; }
    sleep 1
  done
) &
status_watch=$!

# 1. READY=1: the unit is ordered after backreach.service, so this runs once it is active (or has failed).
ready_us=$(prop ActiveEnterTimestampMonotonic)
say READY "$(awk -v u="${ready_us:-0}" 'BEGIN { printf "%.1f", u / 1e6 }')"
check "backreach is active" "$(systemctl is-active backreach)" active
failed=$(systemctl list-units --state=failed --no-legend --plain | awk '{print $1}' | paste -sd' ')
check "no failed units" "${failed:-none}" test -z "$failed"

# After the hardware watchdog's reset (check 10 of the boot before): what the boot after it must show, then done.
MARK=/var/lib/backreach-vm/reset-check
if [ -e "$MARK" ]; then
  fails=$(( fails + $(cat "$MARK" 2>/dev/null || echo 1) ))
  rm -f "$MARK"
  bs=$(cat /sys/class/watchdog/watchdog0/bootstatus 2>/dev/null)
  check "hardware watchdog: this boot reports the card's reset" "watchdog0 $(cat /sys/class/watchdog/watchdog0/identity 2>/dev/null) bootstatus ${bs:-?}" \
    test $(( ${bs:-0} & 32 )) -ne 0
  has_cause() { journalctl -b -u backreach -o cat | grep -q 'start cause:'; }
  wait_for 60 has_cause
  cause=$(journalctl -b -u backreach -o cat | grep -m1 'start cause:' | cut -c1-260)
  check "hardware watchdog: the firmware logs the start cause after the reset" "$cause" \
    bash -c '[[ "$0" == *"previous boot"* && "$0" == *"watchdog reset"* ]]' "$cause"
  boots=$(journalctl --list-boots --no-pager 2>/dev/null | wc -l)
  check "persistent journal: the boot that hung is kept" "$boots boots; its last firmware line: $(journalctl -b -1 -u backreach -o cat -n 1 --no-pager 2>/dev/null | cut -c1-120)" \
    bash -c '[ "$0" -ge 2 ] && [ -n "$(journalctl -b -1 -u backreach -o cat -n 1 --no-pager 2>/dev/null)" ]' "$boots"
  kill "$status_watch" 2>/dev/null
  say DONE "$fails"
  exit 0
fi

# 2. The service user and the devices its udev rules give it (and nothing else).
pid=$(prop MainPID)
user=$(ps -o user= -p "$pid" 2>/dev/null | tr -d ' ')
check "firmware runs as the service user" "pid $pid user ${user:-?}" test "$user" = backreach
groups=$(id -nG backreach 2>/dev/null)
check "service user groups" "$groups" bash -c '[[ " $0 " == *" video "* && " $0 " != *" root "* ]]' "$groups"
as_user() { runuser -u backreach -- "$@"; }
for dev in /dev/dri/card0 /dev/gpiochip0; do
  check "service user may open $dev" "$(stat -c '%G %a' "$dev" 2>&1)" as_user test -r "$dev" -a -w "$dev"
done
check "udev rule: /dev/watchdog for the service group" "$(stat -c '%G %a' /dev/watchdog 2>&1)" \
  test "$(stat -c '%G %a' /dev/watchdog 2>/dev/null)" = "backreach 660"
for dev in /dev/vda /dev/mem /dev/watchdog0; do
  check "service user may not open $dev" "$(stat -c '%G %a' "$dev" 2>&1)" bash -c '! runuser -u backreach -- test -r "$0" -o -w "$0"' "$dev"
done
gpio_lines=$(gpioinfo gpiochip0 2>/dev/null | grep -E '^\s+line\s+[01]:' | tr -s ' \t' ' ')
gpio_used=$(grep -c '\[used\]' <<<"$gpio_lines")
check "the firmware holds its GPIO lines (heartbeat 0, LED 1)" "$(paste -sd';' <<<"$gpio_lines")" test "$gpio_used" -eq 2
# PID 1 holds the watchdog device open (its "Using hardware watchdog" line is logged before journald runs, so
# it is in the kernel's ring buffer, not under _PID=1).
check "systemd holds the hardware watchdog" "$(ls -l /proc/1/fd 2>/dev/null | grep -o '/dev/watchdog[0-9]*' | head -1) $(dmesg 2>/dev/null | grep -m1 -i 'hardware watchdog' | cut -c1-120)" \
  bash -c 'ls -l /proc/1/fd 2>/dev/null | grep -q /dev/watchdog'

# 3. The display: the KMS presenter mode-set on virtio-gpu; the host takes a screendump of the scan-out.
# The firmware is the DRM master of card0 and a connector is lit. debugfs's client list (systemd mounts
# debugfs) has one line per open file: command pid dev master a uid magic. Up to Linux 6.3 (Debian 12 has
# 6.1) pid and command are those of the thread that opened the device, here the render thread, not the main
# pid (the thread group's id came in 6.4): a line is the firmware's when its pid is one of the firmware's
# threads, and the fields are counted from the end (a thread's name may hold spaces).
pid=$(prop MainPID)
clients=/sys/kernel/debug/dri/0/clients
drm_clients() {  # the client lines whose pid is one of the firmware's threads: "tid master"
  pid=$(prop MainPID)  # read again on every try: a restart changes it
  local tids; tids=" $(ls /proc/"$pid"/task 2>/dev/null | paste -sd' ') "
  awk 'NR > 1 && NF >= 7 { print $(NF-5), $(NF-3) }' "$clients" 2>/dev/null |
    while read -r t m; do [[ "$tids" == *" $t "* ]] && echo "$t $m"; done
}
drm_master() { drm_clients | grep -q ' y$'; }
wait_for 20 drm_master
check "KMS: the firmware is DRM master of virtio-gpu" \
  "debugfs $(mountpoint -q /sys/kernel/debug && echo mounted || echo 'not mounted'); firmware pid $(prop MainPID), its clients (tid master): $(drm_clients | paste -sd,); all: $(tail -n +2 "$clients" 2>/dev/null | tr -s ' ' | paste -sd';'); connectors enabled: $(cat /sys/class/drm/card0-*/enabled 2>/dev/null | paste -sd,)" \
  drm_master
sleep 5
say SCREEN
shot=""
read -r -t 60 shot <&3
check "screendump shows the dice wall" "${shot:-no answer}" test "${shot%% *}" = "SHOT" -a "$(cut -d' ' -f2 <<<"$shot")" = ok

# 4. The journal: deadline-miss summaries with their MESSAGE_ID; the deadline log read by `backreach log`.
MID=9c2f0e5b8a4d4c71b3e61f0d2a7b5c38
has_summary() { [ -n "$(journalctl -b -u backreach MESSAGE_ID=$MID -o cat -n 1 2>/dev/null)" ]; }
wait_for 60 has_summary
check "journal: deadline-miss summary (MESSAGE_ID=$MID)" "$(journalctl -b -u backreach MESSAGE_ID=$MID -o cat -n 1 2>/dev/null | cut -c1-160)" has_summary
has_log() { [ -s /var/lib/backreach/deadline.log ]; }
wait_for 30 has_log
out=$(backreach log /var/lib/backreach/deadline.log 2>&1); rc=$?
check "backreach log reads the deadline log" "rc $rc: $(head -2 <<<"$out" | paste -sd' ' | cut -c1-160)" test $rc -eq 0 -a -n "$out"

# 5. The firmware stopped (SIGSTOP): systemd's watchdog (WatchdogSec) kills it and the unit restarts.
pid0=$(prop MainPID); n0=$(prop NRestarts)
kill -STOP "$pid0"
restarted() { [ "$(prop NRestarts)" -gt "$n0" ] && active && [ "$(prop MainPID)" != "$pid0" ]; }
wait_for 150 restarted
check "SIGSTOP: the watchdog restarted the unit" "NRestarts $n0 -> $(prop NRestarts), pid $pid0 -> $(prop MainPID)" restarted
check "SIGSTOP: the watchdog timeout is logged" "$(journalctl -b -u backreach -o cat | grep -m1 -i 'watchdog timeout')" \
  bash -c 'journalctl -b -u backreach -o cat | grep -qi "watchdog timeout"'
# The restarted firmware says why it starts: the previous run (the stopped pid) ended without a clean stop.
check "SIGSTOP: the restart logs its start cause" "$(journalctl -b -u backreach -o cat | grep 'start cause:' | tail -1 | cut -c1-200)" \
  bash -c 'journalctl -b -u backreach -o cat | grep -q "start cause: the previous run (pid $0, this boot) ended without a clean stop"' "$pid0"

# 6. A bad configuration file: the kiosk starts on the last good one (STATE_DIR/last-good.toml).
cp /etc/backreach/backreach.toml /run/backreach-good.toml
printf '[board]\nname = "sim"\nframes = "many"\n[display\n' > /etc/backreach/backreach.toml
since=$(date '+%Y-%m-%d %H:%M:%S')
systemctl restart backreach --no-block
sleep 2
wait_for 150 active
check "bad configuration: the unit is active" "$(systemctl is-active backreach)" active
check "bad configuration: started on the last good one" "$(journalctl -u backreach --since "$since" -o cat | grep -m1 'starting on the' | cut -c1-200)" \
  bash -c 'journalctl -u backreach --since "$0" -o cat | grep -q "starting on the last good"' "$since"
cp /run/backreach-good.toml /etc/backreach/backreach.toml
systemctl restart backreach --no-block
sleep 2
wait_for 150 active
check "good configuration again: the unit is active" "$(systemctl is-active backreach)" active

# 7. The USB ToF module as a real USB device: a FunctionFS gadget on dummy_hcd (backreach-tof-gadget.service),
# enumerated by the guest's own USB host side; `backreach tof` runs the libusb driver over usbfs as the
# service user (the udev rule's group), then again while the cable is pulled and put back (UDC unbind/bind).
if [ -x /usr/lib/backreach-vm/tof-gadget.sh ]; then
  gadget_dev() { lsusb -d 1209:b7c0 2>/dev/null | awk '{ sub(":", "", $4); printf "/dev/bus/usb/%s/%s", $2, $4 }'; }
  wait_for 90 bash -c '[ -n "$(lsusb -d 1209:b7c0 2>/dev/null)" ]'
  check "USB ToF gadget enumerated (1209:b7c0)" "$(lsusb -d 1209:b7c0 2>&1 | head -1); gadget unit $(systemctl is-active backreach-tof-gadget)" \
    bash -c '[ -n "$(lsusb -d 1209:b7c0 2>/dev/null)" ]'
  node=$(gadget_dev)
  check "udev rule: the ToF module's usbfs node for the service group" "$node $(stat -c '%G %a' "$node" 2>&1)" \
    test "$(stat -c '%G %a' "$node" 2>/dev/null)" = "backreach 660"
  tof_err=/run/tof1.err
  as_user timeout 200 backreach tof --driver usb --frames 15 --timeout 180 --quiet >/run/tof1.json 2>"$tof_err"; rc=$?
  check "backreach tof over usbfs: 15 frames from the gadget" "rc $rc: $(tail -2 "$tof_err" | paste -sd' ' | cut -c1-220)" test $rc -eq 0
  # Unplugged and replugged while streaming: the driver must see the disconnect, find the module again and
  # go on to the frames asked for. Pulled once frames are flowing, each UDC write bounded: a write that never
  # returns (a gadget that holds its lock) fails the check, not the run.
  bounded() {  # bounded SECONDS COMMAND...: 124 when it has not returned by then (left behind)
    local t=$1; shift
    "$@" & local p=$!
    for ((i = 0; i < t * 2; i++)); do kill -0 $p 2>/dev/null || { wait $p; return; }; sleep 0.5; done
    return 124
  }
  tof_unplug() { bounded 30 /usr/lib/backreach-vm/tof-gadget.sh unplug; unplug_rc=$?; }
  tof_replug() {
    bounded 30 /usr/lib/backreach-vm/tof-gadget.sh replug; local replug_rc=$?
    check "ToF module: the UDC unbound and bound again" "unbind rc $unplug_rc, bind rc $replug_rc" test "$unplug_rc" -eq 0 -a "$replug_rc" -eq 0
  }
  replug_check "ToF module" tof2 backreach-tof-gadget 10 180 tof_unplug tof_replug 170 --driver usb --frames 120 --timeout 150
else
  say CHECK skip "USB ToF gadget" "skipped: no gadget in this image (BACKREACH_TOF_GADGET unset at build)"
fi

# 8. A UVC depth camera as a real USB device: a USB/IP device on the guest's vhci_hcd
# (backreach-uvc-camera.service) streaming the shared SR305 frames as Z16 over bulk; the guest's own uvcvideo
# binds to it and the firmware's UVC driver finds its V4L2 node by USB ids in sysfs, as the service user.
if [ -x /usr/lib/backreach-vm/uvc-camera.sh ]; then
  uvc_node() {  # the capture node uvcvideo made for 1209:b7c1 (the first of its nodes; the other is metadata)
    local n
    for n in $(ls -d /sys/class/video4linux/video* 2>/dev/null | sort -V); do
      [ "$(cat "$n/device/../idVendor" 2>/dev/null):$(cat "$n/device/../idProduct" 2>/dev/null)" = 1209:b7c1 ] || continue
      [ "$(basename "$(readlink -f "$n/device/driver")")" = uvcvideo ] && { echo "/dev/$(basename "$n")"; return 0; }
    done
    return 1
  }
  wait_for 90 uvc_node
  vnode=$(uvc_node)
  check "UVC depth camera enumerated, bound by uvcvideo" "$(timeout 20 lsusb -d 1209:b7c1 2>&1 | head -1); node ${vnode:-none}; camera unit $(systemctl is-active backreach-uvc-camera); $(dmesg | grep -i 'uvcvideo' | tail -2 | cut -c1-120 | paste -sd';')" \
    test -n "$vnode"
  [ -n "$vnode" ] || journalctl -b --no-pager -n 30 -u backreach-uvc-camera | sed 's/^/BR LOG /' >&3
  if [ -n "$vnode" ]; then
    check "service user may open $vnode" "$(stat -c '%G %a' "$vnode" 2>&1)" as_user test -r "$vnode" -a -w "$vnode"
  fi
  uvc_args=(--driver uvc --vid 1209 --pid b7c1 --fx 476.007 --fy 476.007 --cx 313.683 --cy 242.755 --no-infrared)
  as_user timeout 200 backreach tof "${uvc_args[@]}" --frames 15 --timeout 180 >/run/uvc1.json 2>/run/uvc1.err; rc=$?
  hands=$(grep -o '"frames_with_hand": *[0-9]*' /run/uvc1.json | grep -o '[0-9]*$')
  check "backreach tof over uvcvideo: 15 Z16 frames" "rc $rc, frames with a hand ${hands:-?}: $(grep -v '^{"seq"' /run/uvc1.err | tail -3 | paste -sd' ' | cut -c1-260)" \
    test $rc -eq 0
  [ $rc -eq 0 ] || journalctl -b --no-pager -n 30 -u backreach-uvc-camera | sed 's/^/BR LOG /' >&3
  # Unplugged and replugged while streaming: the camera's unit stopped (the device leaves the bus) and started.
  uvc_unplug() { systemctl stop backreach-uvc-camera; }
  uvc_replug() { systemctl start backreach-uvc-camera; }
  replug_check "UVC camera" uvc2 backreach-uvc-camera 5 200 uvc_unplug uvc_replug 200 "${uvc_args[@]}" --frames 200 --timeout 180
else
  say CHECK skip "UVC depth camera" "skipped: no UVC camera in this image (no SR305 frames at build)"
fi

# 9. The webcam on a real V4L2 driver: vivid (the kernel's virtual video test driver) as the viewer-facing
# camera; `backreach run --webcam` opens it by V4L2 as the service user (its own state folder, no log, no
# journal, normal priority, beside the running service), streams it through the face tracker and counts it.
# vivid shows a test pattern: frames, no face (the tracker keeps the default viewing position).
if modprobe vivid n_devs=1 node_types=0x1 2>/dev/null; then
  vivid_node() {
    local n
    for n in /sys/class/video4linux/video*; do
      [ "$(cat "$n/name" 2>/dev/null)" = vivid-000-vid-cap ] && { echo "/dev/$(basename "$n")"; return 0; }
    done
    return 1
  }
  wait_for 30 vivid_node
  cam=$(vivid_node)
  install -d -o backreach -g backreach /run/webcam-check
  as_user timeout 300 backreach run --board sim --webcam "${cam:-/dev/null}" --frames 100 --unpaced --no-log --no-journal \
    --rt-priority 0 --no-mlock --no-physics --state-dir /run/webcam-check --quiet >/run/webcam.out 2>/run/webcam.err; rc=$?
  line=$(grep -m1 "webcam ${cam:-none}:" /run/webcam.err)
  wframes=$(grep -o '[0-9]* frames' <<<"$line" | head -1 | cut -d' ' -f1)
  werrors=$(grep -o '[0-9]* camera errors' <<<"$line" | cut -d' ' -f1)
  wfailed=$(grep -o '[0-9]* failed opens' <<<"$line" | cut -d' ' -f1)
  # An unpaced run of 100 frames lasts a few seconds under emulation: a handful of webcam frames at its 30 fps.
  check "webcam: backreach run streams vivid over V4L2" "${cam:-no vivid capture node}; rc $rc: ${line:-$(tail -2 /run/webcam.err | paste -sd' ' | cut -c1-200)}" \
    test $rc -eq 0 -a "${wframes:-0}" -ge 3 -a "${werrors:-1}" -eq 0 -a "${wfailed:-1}" -eq 0
else
  say CHECK skip "webcam on vivid" "skipped: the kernel has no vivid module"
fi

# 10. The hardware watchdog: the whole machine hangs (a kernel crash, with the kernel's own reboot on panic
# turned off), so nothing kicks the i6300esb that systemd holds, and it resets the machine. Its timeout is
# first lowered through systemd (RuntimeWatchdogUSec) so the reset comes within a bounded wait. The boot after
# it runs this agent again, which finds the mark and makes the checks above; the host sees QEMU's WATCHDOG event.
if [ -e /sys/class/watchdog/watchdog0 ] && ls -l /proc/1/fd 2>/dev/null | grep -q /dev/watchdog0; then
  busctl set-property org.freedesktop.systemd1 /org/freedesktop/systemd1 org.freedesktop.systemd1.Manager \
    RuntimeWatchdogUSec t 10000000; rc=$?
  sleep 2
  wd_timeout=$(cat /sys/class/watchdog/watchdog0/timeout 2>/dev/null)
  check "hardware watchdog: systemd sets its timeout to 10 s" "busctl rc $rc, watchdog0 timeout ${wd_timeout:-?} s" \
    test $rc -eq 0 -a "${wd_timeout:-0}" -le 20
  mkdir -p "$(dirname "$MARK")"
  echo "$fails" > "$MARK"
  kill "$status_watch" 2>/dev/null
  say RESET "a kernel crash with the reboot on panic off; watchdog0 timeout ${wd_timeout:-?} s"
  journalctl --sync 2>/dev/null
  sync
  sysctl -qw kernel.panic=0
  echo c > /proc/sysrq-trigger
  sleep 600  # not reached: the machine is reset
fi

kill "$status_watch" 2>/dev/null
say DONE "$fails"
