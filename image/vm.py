#!/usr/bin/env python3
"""The virtual kiosk: boots the arm64 image (image/build-image.sh) in qemu-system-aarch64 -M virt (TCG) with
virtio-gpu, an i6300esb watchdog and the virt machine's PL061 GPIO, and runs the system checks.

  image/vm.py boot  IMAGE_DIR [--out DIR]   boot, wait for the firmware's READY=1, take a screendump, stop
  image/vm.py test  IMAGE_DIR [--out DIR]   boot and run the guest agent's checks (image/guest/agent.sh)

QEMU runs with a QMP socket (screendumps, quit), the serial console logged to OUT/serial.log and a virtio
serial port to the guest agent. Every wait has a deadline; QEMU is killed on every way out. The disk is used
with snapshot=on: the built image is never changed by a run. Exit status 0 only when every check passed.
"""
import argparse
import json
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import time
import zlib

T0 = time.monotonic()


def log(msg):
    print(f"[vm {time.monotonic() - T0:6.1f}s] {msg}", flush=True)


class Qmp:
    def __init__(self, path, deadline_s=60):
        end = time.monotonic() + deadline_s
        while True:
            try:
                self.s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
                self.s.connect(path)
                break
            except OSError:
                if time.monotonic() > end:
                    raise
                time.sleep(0.2)
        self.s.settimeout(30)
        self.buf = b""
        self.events = []  # asynchronous events (WATCHDOG, RESET...), read while waiting for a command's answer
        self._read()  # greeting
        self.cmd("qmp_capabilities")

    def _read(self):
        while b"\n" not in self.buf:
            chunk = self.s.recv(65536)
            if not chunk:
                raise OSError("QMP closed")
            self.buf += chunk
        line, self.buf = self.buf.split(b"\n", 1)
        return json.loads(line)

    def cmd(self, name, **args):
        self.s.sendall(json.dumps({"execute": name, "arguments": args}).encode() + b"\n")
        while True:
            r = self._read()
            if "return" in r or "error" in r:
                return r
            if "event" in r:
                self.events.append(r)


def read_ppm(path):
    data = open(path, "rb").read()
    parts = data.split(maxsplit=4)
    if parts[0] != b"P6":
        raise ValueError("not a binary PPM")
    w, h, maxv = int(parts[1]), int(parts[2]), int(parts[3])
    pix = parts[4][: w * h * 3]
    if maxv != 255 or len(pix) != w * h * 3:
        raise ValueError("unexpected PPM")
    return w, h, pix


def write_png(path, w, h, rgb):
    raw = b"".join(b"\x00" + rgb[y * w * 3:(y + 1) * w * 3] for y in range(h))

    def chunk(tag, body):
        return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def classify(w, h, rgb):
    """Fractions of the picture that are red-dominant (the left eye's dice), cyan-dominant (the right eye's)
    and grey (the text console's characters, the table's overlap). Sampled on a 4-pixel grid."""
    red = cyan = grey = lit = n = 0
    for y in range(0, h, 4):
        row = y * w * 3
        for x in range(0, w, 4):
            i = row + x * 3
            r, g, b = rgb[i], rgb[i + 1], rgb[i + 2]
            n += 1
            if max(r, g, b) < 40:
                continue
            lit += 1
            if r > 80 and g < r // 3 and b < r // 3:
                red += 1
            elif g > 60 and b > 60 and r < min(g, b) // 3:
                cyan += 1
            elif abs(r - g) < 24 and abs(g - b) < 24:
                grey += 1
    return {"red": red / n, "cyan": cyan / n, "grey": grey / n, "lit": lit / n}


# The dice wall in red/cyan colour masks: both eyes' dice must be on the screen, each covering at least 0.5 %
# of it (the dice's red and cyan fringes cover several percent at every frame of the simulated scene; where
# both eyes overlap the faces are grey), and at least a tenth of the screen lit (the scene, not a few lines of
# text). A text console is grey on black and has no red or cyan at all.
MIN_EYE_FRACTION = 0.005
MIN_LIT_FRACTION = 0.10


def is_dice_wall(stats):
    return (stats["red"] >= MIN_EYE_FRACTION and stats["cyan"] >= MIN_EYE_FRACTION
            and stats["lit"] >= MIN_LIT_FRACTION)


def screendump(qmp, out, name):
    ppm = os.path.join(out, name + ".ppm")
    r = qmp.cmd("screendump", filename=ppm)
    if "error" in r:
        return None, f"screendump failed: {r['error'].get('desc')}"
    w, h, rgb = read_ppm(ppm)
    png = os.path.join(out, name + ".png")
    write_png(png, w, h, rgb)
    os.unlink(ppm)
    st = classify(w, h, rgb)
    return st, (f"{w}x{h} red {st['red'] * 100:.1f}% cyan {st['cyan'] * 100:.1f}% grey {st['grey'] * 100:.1f}% "
                f"lit {st['lit'] * 100:.1f}% ({png})")


def serial_says(path, text):
    try:
        with open(path, "rb") as f:
            return text in f.read()
    except OSError:
        return False


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["boot", "test"])
    ap.add_argument("image_dir")
    ap.add_argument("--out", default=None)
    ap.add_argument("--ready-timeout", type=float, default=420, help="seconds to the firmware's READY=1")
    ap.add_argument("--total-timeout", type=float, default=660, help="seconds for the whole run")
    ap.add_argument("--smp", default="2")
    ap.add_argument("--memory", default="1536")
    a = ap.parse_args()
    img = os.path.abspath(a.image_dir)
    out = os.path.abspath(a.out or os.path.join(img, "run"))
    os.makedirs(out, exist_ok=True)
    for f in ("qmp.sock", "ctl.sock", "serial.log"):
        try:
            os.unlink(os.path.join(out, f))
        except FileNotFoundError:
            pass
    qmp_path, ctl_path, serial = (os.path.join(out, f) for f in ("qmp.sock", "ctl.sock", "serial.log"))
    cmd = ["qemu-system-aarch64", "-M", "virt", "-cpu", "cortex-a72", "-smp", a.smp, "-m", a.memory,
           "-accel", "tcg,thread=multi", "-display", "none", "-monitor", "none", "-nic", "none",
           "-serial", f"file:{serial}",
           "-qmp", f"unix:{qmp_path},server=on,wait=off",
           "-kernel", os.path.join(img, "vmlinuz"), "-initrd", os.path.join(img, "initrd.img"),
           "-append", "root=/dev/vda1 rw console=tty0 console=ttyAMA0 systemd.show_status=1 panic=10",
           "-drive", f"file={os.path.join(img, 'disk.img')},if=none,format=raw,id=disk,snapshot=on",
           "-device", "virtio-blk-pci,drive=disk",
           "-device", "virtio-gpu-pci,romfile=,xres=800,yres=480",
           "-device", "i6300esb", "-watchdog-action", "reset",
           "-device", "virtio-serial-pci",
           "-chardev", f"socket,id=ctl,path={ctl_path},server=on,wait=off",
           "-device", "virtserialport,chardev=ctl,name=br.ctl"]
    log("qemu: " + " ".join(cmd))
    qemu = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, start_new_session=True)

    def kill_qemu(*_):
        if qemu.poll() is None:
            try:
                os.killpg(qemu.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            qemu.wait(timeout=10)

    def on_signal(sig, _):
        kill_qemu()
        sys.exit(128 + sig)

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    rc = 1
    try:
        rc = run(a, qemu, qmp_path, ctl_path, serial, out)
    finally:
        kill_qemu()
        log(f"qemu stopped; serial console log: {serial}")
    return rc


def run(a, qemu, qmp_path, ctl_path, serial, out):
    end = T0 + a.total_timeout
    qmp = Qmp(qmp_path)
    ctl = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    ctl.connect(ctl_path)
    ctl.setblocking(False)
    # The text console, before the firmware runs (systemd's welcome on the console): the classifier must not
    # take it for the dice wall.
    boot_shot = None
    buf = b""
    ready_at = None
    results = []
    skipped = []
    done = None
    log_lines = []
    ready_deadline = T0 + a.ready_timeout
    reset_at = None  # the agent hung the machine for the hardware watchdog (BR RESET)
    watchdog_seen = None
    last_poll = 0.0
    while True:
        now = time.monotonic()
        if reset_at is not None and watchdog_seen is None and now - last_poll > 2:
            last_poll = now
            try:
                qmp.cmd("query-status")  # collects the events sent meanwhile
            except OSError:
                pass
            for e in qmp.events:
                if e.get("event") == "WATCHDOG":
                    watchdog_seen = now - reset_at
                    act = e.get("data", {}).get("action", "?")
                    ok = act == "reset"
                    results.append((ok, f"hardware watchdog: QEMU's i6300esb fired (QMP WATCHDOG action {act}) {watchdog_seen:.1f} s after the hang"))
                    log(f"{'ok  ' if ok else 'FAIL'} {results[-1][1]}")
                    break
        if qemu.poll() is not None:
            log(f"qemu exited ({qemu.returncode})")
            break
        if now > end or (ready_at is None and now > ready_deadline):
            log("TIMEOUT: " + ("no READY=1 from the firmware" if ready_at is None else "the checks did not finish"))
            break
        if boot_shot is None and serial_says(serial, b"Welcome to"):
            boot_shot = screendump(qmp, out, "screen-boot")  # systemd has started: the text console shows
        r, _, _ = select.select([ctl], [], [], 1.0)
        if not r:
            continue
        try:
            chunk = ctl.recv(65536)
        except BlockingIOError:
            continue
        if not chunk:
            time.sleep(0.5)
            continue
        buf += chunk
        while b"\n" in buf:
            raw, buf = buf.split(b"\n", 1)
            line = raw.decode(errors="replace").rstrip("\r")
            if not line.startswith("BR "):
                continue
            words = line[3:].split(" ", 1)
            kind, rest = words[0], (words[1] if len(words) > 1 else "")
            if kind == "READY":
                ready_at = time.monotonic() - T0
                log(f"READY=1: {rest} s after the kernel started, {ready_at:.1f} s after qemu started")
                if a.mode == "boot":
                    st, desc = screendump(qmp, out, "screen")
                    log(f"screendump: {desc}")
                    done = 0
            elif kind == "CHECK":
                ok, name_detail = rest.split(" ", 1)
                if ok == "skip":  # a check this image cannot run, with its reason: neither passed nor failed
                    skipped.append(name_detail)
                    log(f"skip {name_detail}")
                    continue
                results.append((ok == "ok", name_detail))
                log(f"{'ok  ' if ok == 'ok' else 'FAIL'} {name_detail}")
            elif kind == "STATUS":
                log(f"firmware STATUS= {rest}")
            elif kind == "LOG":
                log_lines.append(rest)
                print("    journal| " + rest, flush=True)
            elif kind == "SCREEN":
                st, desc = screendump(qmp, out, "screen")
                ok = st is not None and is_dice_wall(st)
                ctl.setblocking(True)
                ctl.sendall(f"SHOT {'ok' if ok else 'FAIL'} {desc}\n".encode())
                ctl.setblocking(False)
            elif kind == "RESET":
                reset_at = time.monotonic()
                log(f"the agent hangs the machine for the hardware watchdog: {rest}")
            elif kind == "DONE":
                done = int(rest or "1")
        if done is not None:
            if reset_at is not None and watchdog_seen is None:
                results.append((False, "hardware watchdog: no QMP WATCHDOG event after the hang"))
                log("FAIL " + results[-1][1])
            break
    try:
        qmp.cmd("quit")
    except OSError:
        pass
    fails = sum(1 for ok, _ in results if not ok)
    if boot_shot is not None and boot_shot[0] is not None:
        st, desc = boot_shot
        neg_ok = not is_dice_wall(st)
        results.append((neg_ok, f"the boot console is not taken for the dice wall: {desc}"))
        log(f"{'ok  ' if neg_ok else 'FAIL'} the boot console is not taken for the dice wall: {desc}")
        fails += 0 if neg_ok else 1
    if done is None:
        log("FAIL: the run did not complete; serial console tail:")
        try:
            tail = open(serial, errors="replace").read().splitlines()[-40:]
            for l in tail:
                print("    serial| " + l)
        except OSError:
            pass
        return 1
    log(f"{len(results)} checks, {fails} failed, {len(skipped)} skipped; READY=1 at {ready_at:.1f} s; total {time.monotonic() - T0:.1f} s")
    return 0 if fails == 0 and done == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
