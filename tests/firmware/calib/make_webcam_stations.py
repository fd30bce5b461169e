#!/usr/bin/env python3
"""Synthesises a recorded webcam stream for `backreach calibrate --webcam --frames DIR`: one labelled face of
the data set's photos (faces/boxes.csv) pasted, scaled, into 8-bit grey frames where a webcam at a known pose
sees a viewer's head at each station (on the display's axis), as the tracker's head model places it (face
box width = fx * face width / depth, eye line 0.40 of the box below its top). The webcam's rotation is the
configuration's default ([0, 180, 0]: facing the viewer, camera x = -display x, camera y = -display y, camera
z = -display z); its position is given. Each frame moves the head by up to a millimetre or two (a viewer is
never quite still).

The face detector's box is not the labelled one: RATIO is the detected box's side over the labelled box's
on this face (`backreach face --json` on a pasted frame), so that the pasted face gives the model's width.

usage: make_webcam_stations.py PGM LEFT TOP BOX RATIO OUTDIR X,Y,Z D1,D2,... FRAMES WIDTH HEIGHT FX
"""
import os
import sys


def read_pgm(path):
    with open(path, "rb") as f:
        data = f.read()
    parts, i = [], 0
    while len(parts) < 4:  # magic, width, height, maxval (no comments in the data set's files)
        while data[i:i + 1].isspace():
            i += 1
        j = i
        while not data[j:j + 1].isspace():
            j += 1
        parts.append(data[i:j])
        i = j
    i += 1
    w, h = int(parts[1]), int(parts[2])
    return w, h, data[i:i + w * h]


def main():
    pgm, left, top, box = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    ratio, out = float(sys.argv[5]), sys.argv[6]
    cam = [float(v) for v in sys.argv[7].split(",")]
    stations = [float(v) for v in sys.argv[8].split(",")]
    frames, W, H, fx = int(sys.argv[9]), int(sys.argv[10]), int(sys.argv[11]), float(sys.argv[12])
    cx, cy = 0.5 * W - 0.5, 0.5 * H - 0.5
    sw, sh, src = read_pgm(pgm)
    margin = 0.2  # of the box on each side: the face's surroundings, not the neighbour's face
    for s, d in enumerate(stations):
        sub = os.path.join(out, "station_%d" % (s + 1))
        os.makedirs(sub, exist_ok=True)
        for k in range(frames):
            # The head (display coordinates) and the webcam's view of it.
            jx, jy, jz = 0.0015 * ((k % 3) - 1), 0.001 * ((k % 2) * 2 - 1), 0.002 * ((k % 5) - 2)
            hx, hy, hz = jx, jy, -d + jz
            c = (-(hx - cam[0]), -(hy - cam[1]), -(hz - cam[2]))
            bw = fx * 0.18 / c[2]
            u, v = fx * c[0] / c[2] + cx, fx * c[1] / c[2] + cy
            bx, by = u + 0.5 - 0.5 * bw, v + 0.5 - 0.40 * bw  # the box's top-left (headInCamera's inverse)
            scale = bw / (box * ratio)
            img = bytearray([118]) * (W * H)
            x0, y0 = int(bx - margin * bw), int(by - margin * bw)
            x1, y1 = int(bx + (1 + margin) * bw) + 1, int(by + (1 + margin) * bw) + 1
            for y in range(max(0, y0), min(H, y1)):
                sy = top + (y + 0.5 - by) / scale - 0.5
                iy = int(sy) if sy >= 0 else int(sy) - 1
                fy = sy - iy
                for x in range(max(0, x0), min(W, x1)):
                    sx = left + (x + 0.5 - bx) / scale - 0.5
                    ix = int(sx) if sx >= 0 else int(sx) - 1
                    fxx = sx - ix
                    if ix < 0 or iy < 0 or ix + 1 >= sw or iy + 1 >= sh:
                        continue
                    p00, p01 = src[iy * sw + ix], src[iy * sw + ix + 1]
                    p10, p11 = src[(iy + 1) * sw + ix], src[(iy + 1) * sw + ix + 1]
                    img[y * W + x] = int((p00 * (1 - fxx) + p01 * fxx) * (1 - fy) + (p10 * (1 - fxx) + p11 * fxx) * fy + 0.5)
            with open(os.path.join(sub, "frame_%03d.pgm" % k), "wb") as f:
                f.write(b"P5\n%d %d\n255\n" % (W, H) + bytes(img))


if __name__ == "__main__":
    main()
