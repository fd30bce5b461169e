#!/usr/bin/env python3
"""Writes a synthetic deadline-miss log (version 2: header, miss records and event records), following
firmware/log/miss_log.hpp independently of the firmware's own encoder, for the report tests where a real
run cannot give the wanted content (under emulation every stage is 10-50x slower and misses by itself).

The kiosk runs the sim board's stage table for HOURS hours (45 ms frames), off during the hours OFF
(A-B), with a start record at each power-on and an identity record every other hour. Misses: every
STALL_EVERY frames the stage STALL takes STALL_MS (blamed on it); every NOISE_EVERY frames knn runs 5 ms
over its budget (blamed on knn).

usage: make_log.py OUT --serial S [--firmware V] [--hours N] [--off A-B] [--stall STAGE --stall-every N
                   --stall-ms MS] [--noise-every N] [--start UNIX_S]
"""
import argparse
import struct
import zlib

STAGES = [("acquire", 500), ("detect", 300), ("pixels", 1500), ("knn", 12000), ("outliers", 3000),
          ("cluster", 2000), ("hand_box", 500), ("publish", 500), ("health", 200)]
PERIOD_NS = 45_000_000
HOUR_NS = 3_600_000_000_000
FRAMES_PER_HOUR = HOUR_NS // PERIOD_NS  # 80,000


def crc(b):
    return zlib.crc32(b) & 0xFFFFFFFF


def header(created_ns):
    h = bytearray(320)
    h[0:8] = b"BRDLOG1\0"
    struct.pack_into("<HHHHqq", h, 8, 2, 320, 128, len(STAGES), created_ns, PERIOD_NS)
    for i, (name, budget) in enumerate(STAGES):
        struct.pack_into("<I", h, 32 + 4 * i, budget)
        h[88 + 16 * i:88 + 16 * i + len(name)] = name.encode()
    struct.pack_into("<I", h, 316, crc(bytes(h[:316])))
    return bytes(h)


def miss(frame, wall_ns, stage_us, blamed):
    r = bytearray(128)
    release = frame * PERIOD_NS
    end = release + sum(stage_us) * 1000 + 60_000
    struct.pack_into("<IHHQqqq", r, 0, 0x52445242, 1, 128, frame, release, end, wall_ns)
    r[40], r[41], r[42] = 0x03, blamed, len(STAGES)
    struct.pack_into("<iiiHhHH", r, 44, 40, 1200, (end - release) // 1000, 0, 523, 117, 0)
    for i, us in enumerate(stage_us):
        struct.pack_into("<I", r, 64 + 4 * i, us)
    struct.pack_into("<I", r, 120, PERIOD_NS // 1000)
    struct.pack_into("<I", r, 124, crc(bytes(r[:124])))
    return bytes(r)


def event(kind, wall_ns, frames, misses, firmware, serial, config_hash=0x5EED):
    e = bytearray(128)
    struct.pack_into("<IHHBBHIqqQQQ", e, 0, 0x45445242, 1, 128, kind, 0, 0, 1, wall_ns, frames * PERIOD_NS, frames,
                     misses, config_hash)
    e[56:56 + len(firmware)] = firmware.encode()[:23]
    e[80:80 + len(serial)] = serial.encode()[:23]
    struct.pack_into("<I", e, 124, crc(bytes(e[:124])))
    return bytes(e)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--serial", required=True)
    ap.add_argument("--firmware", default="0.1.0")
    ap.add_argument("--hours", type=int, default=48)
    ap.add_argument("--off", default="")
    ap.add_argument("--stall", default="")
    ap.add_argument("--stall-every", type=int, default=8000)
    ap.add_argument("--stall-ms", type=float, default=80)
    ap.add_argument("--noise-every", type=int, default=40000)
    ap.add_argument("--start", type=int, default=1_796_083_200)  # 2026-12-01T00:00Z
    a = ap.parse_args()
    off = range(0)
    if a.off:
        lo, hi = (int(x) for x in a.off.split("-"))
        off = range(lo, hi)
    names = [n for n, _ in STAGES]
    stall = names.index(a.stall) if a.stall else -1
    base = a.start * 1_000_000_000
    out = bytearray(header(base))
    frame = misses = 0
    on = False
    for h in range(a.hours):
        t0 = base + h * HOUR_NS
        if h in off:
            if on:
                out += event(6, t0, frame, misses, a.firmware, a.serial)  # stop
            on = False
            continue
        if not on:
            frame = 0
            out += event(1, t0, frame, misses, a.firmware, a.serial)  # start
            on = True
        else:
            out += event(2, t0, frame, misses, a.firmware, a.serial)  # hourly identity
        def hits(every, phase):  # frames f in this hour with f % every == phase
            if every <= 0:
                return []
            first = frame + (phase - frame) % every
            return list(range(first, frame + FRAMES_PER_HOUR, every))
        stalls = set(hits(a.stall_every, a.stall_every // 2)) if stall >= 0 else set()
        noise = set(hits(a.noise_every, a.noise_every // 3)) - stalls
        for f in sorted(stalls | noise):
            us = [20, 60, 180, 4500, 520, 900, 25, 15, 2]
            if f in stalls:
                us[stall] += int(a.stall_ms * 1000)
                blamed = stall
            else:
                us[3] += 17000 + (f * 7919) % 30000
                blamed = 3
            misses += 1
            out += miss(f, t0 + (f - frame) * PERIOD_NS, us, blamed)
        frame += FRAMES_PER_HOUR
    if on:
        out += event(6, base + a.hours * HOUR_NS - 1, frame, misses, a.firmware, a.serial)
    with open(a.out, "wb") as f:
        f.write(out)


if __name__ == "__main__":
    main()
