#!/usr/bin/env python3
"""Converts an OpenCV cascade classifier XML (new format, stump-based BOOST, HAAR or LBP features) into a
compact C++ translation unit defining one rt::face::Cascade (rt_pipeline/face/cascade_data.hpp).

Run by CMake at build time (add_custom_command), on the build machine, so it serves the host build and the
arm64 cross build alike: the output is plain C++ data, identical for every target. Python's standard
library only (xml.etree), no OpenCV.

    cascade_to_cpp.py INPUT.xml SYMBOL OUTPUT.cpp

Refuses (exit status 1, a message naming the file and what is wrong) anything the firmware's evaluator
does not implement: old-format cascades, trees deeper than one split, tilted Haar features, more than
three rectangles per feature, rectangles outside the window, LBP subsets other than 8 words.
"""

import os
import sys
import xml.etree.ElementTree as ET


def fail(path, msg):
    sys.stderr.write("cascade_to_cpp: %s: %s\n" % (path, msg))
    sys.exit(1)


def f32(v):
    # Nine significant digits round-trip an IEEE single exactly.
    s = "%.9g" % float(v)
    if "e" not in s and "." not in s and "inf" not in s and "nan" not in s:
        s += ".0"
    return s + "f"


def child_text(node, tag, path):
    c = node.find(tag)
    if c is None or c.text is None:
        fail(path, "missing <%s>" % tag)
    return c.text.strip()


def convert(path, symbol):
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        fail(path, "cannot parse: %s" % e)
    casc = root.find("cascade")
    if casc is None:
        fail(path, "no <cascade> element (old-format cascades are not supported)")
    if child_text(casc, "stageType", path) != "BOOST":
        fail(path, "stageType must be BOOST")
    ftype = child_text(casc, "featureType", path)
    if ftype not in ("HAAR", "LBP"):
        fail(path, "featureType %s is not supported" % ftype)
    width = int(child_text(casc, "width", path))
    height = int(child_text(casc, "height", path))
    if not (4 <= width <= 64 and 4 <= height <= 64):
        fail(path, "window %dx%d outside 4..64" % (width, height))

    feats = casc.find("features")
    if feats is None:
        fail(path, "no <features>")
    feat_rows = []
    for i, f in enumerate(feats.findall("_")):
        if ftype == "HAAR":
            tilted = f.find("tilted")
            if tilted is not None and int(tilted.text.strip()) != 0:
                fail(path, "feature %d is tilted (not supported)" % i)
            rects = f.find("rects")
            if rects is None:
                fail(path, "feature %d has no <rects>" % i)
            rs = []
            for r in rects.findall("_"):
                vals = r.text.split()
                if len(vals) != 5:
                    fail(path, "feature %d: rect needs 5 values" % i)
                x, y, w, h = (int(v) for v in vals[:4])
                wt = float(vals[4])
                if x < 0 or y < 0 or w <= 0 or h <= 0 or x + w > width or y + h > height:
                    fail(path, "feature %d: rect %s outside the %dx%d window" % (i, vals[:4], width, height))
                rs.append((x, y, w, h, wt))
            if not 1 <= len(rs) <= 3:
                fail(path, "feature %d has %d rects (1..3 supported)" % (i, len(rs)))
            feat_rows.append(rs)
        else:
            vals = child_text(f, "rect", path).split()
            if len(vals) != 4:
                fail(path, "feature %d: rect needs 4 values" % i)
            x, y, w, h = (int(v) for v in vals)
            if x < 0 or y < 0 or w <= 0 or h <= 0 or x + 3 * w > width or y + 3 * h > height:
                fail(path, "feature %d: 3x3 cells of %dx%d at (%d,%d) leave the window" % (i, w, h, x, y))
            feat_rows.append((x, y, w, h))
    nfeat = len(feat_rows)
    if nfeat == 0 or nfeat > 65535:
        fail(path, "feature count %d" % nfeat)

    stages = casc.find("stages")
    if stages is None:
        fail(path, "no <stages>")
    stage_rows = []
    weak_rows = []
    for si, s in enumerate(stages.findall("_")):
        thr = float(child_text(s, "stageThreshold", path))
        weak = s.find("weakClassifiers")
        if weak is None:
            fail(path, "stage %d has no <weakClassifiers>" % si)
        first = len(weak_rows)
        for wi, w in enumerate(weak.findall("_")):
            nodes = child_text(w, "internalNodes", path).split()
            leaves = child_text(w, "leafValues", path).split()
            if len(leaves) != 2:
                fail(path, "stage %d weak %d: only stumps (one split, two leaves) are supported" % (si, wi))
            if ftype == "HAAR":
                if len(nodes) != 4 or nodes[0] != "0" or nodes[1] != "-1":
                    fail(path, "stage %d weak %d: not a stump" % (si, wi))
                fi = int(nodes[2])
                if not 0 <= fi < nfeat:
                    fail(path, "stage %d weak %d: feature index %d out of range" % (si, wi, fi))
                weak_rows.append((fi, float(nodes[3]), float(leaves[0]), float(leaves[1])))
            else:
                if len(nodes) != 11 or nodes[0] != "0" or nodes[1] != "-1":
                    fail(path, "stage %d weak %d: not a stump with an 8-word subset" % (si, wi))
                fi = int(nodes[2])
                if not 0 <= fi < nfeat:
                    fail(path, "stage %d weak %d: feature index %d out of range" % (si, wi, fi))
                subset = [int(v) & 0xFFFFFFFF for v in nodes[3:]]
                weak_rows.append((fi, subset, float(leaves[0]), float(leaves[1])))
        count = len(weak_rows) - first
        if count == 0:
            fail(path, "stage %d is empty" % si)
        stage_rows.append((first, count, thr))
    if not stage_rows or len(weak_rows) > 65535:
        fail(path, "stage/weak counts out of range")
    declared = int(child_text(casc, "stageNum", path))
    if declared != len(stage_rows):
        fail(path, "stageNum %d but %d stages" % (declared, len(stage_rows)))
    return ftype, width, height, feat_rows, stage_rows, weak_rows


def emit(path, symbol, out_path, parsed):
    ftype, width, height, feat_rows, stage_rows, weak_rows = parsed
    name = os.path.splitext(os.path.basename(path))[0]
    o = []
    o.append("// Generated at build time by rt_pipeline/face/cascade_to_cpp.py from %s." % os.path.basename(path))
    o.append("// Do not edit: the source is OpenCV's trained cascade as Debian's opencv-data ships it.")
    o.append('#include "rt_pipeline/face/cascade_data.hpp"')
    o.append("")
    o.append("namespace rt::face {")
    o.append("namespace {")
    o.append("constexpr CascadeStage kStages[] = {")
    for first, count, thr in stage_rows:
        o.append("  {%d, %d, %s}," % (first, count, f32(thr)))
    o.append("};")
    if ftype == "HAAR":
        o.append("constexpr HaarFeature kFeatures[] = {")
        for rs in feat_rows:
            cells = ["{%d, %d, %d, %d, %s}" % (x, y, w, h, f32(wt)) for (x, y, w, h, wt) in rs]
            while len(cells) < 3:
                cells.append("{0, 0, 0, 0, 0.0f}")
            o.append("  {{%s}, %d}," % (", ".join(cells), len(rs)))
        o.append("};")
        o.append("constexpr HaarStump kWeak[] = {")
        for fi, thr, left, right in weak_rows:
            o.append("  {%d, %s, %s, %s}," % (fi, f32(thr), f32(left), f32(right)))
        o.append("};")
    else:
        o.append("constexpr LbpFeature kFeatures[] = {")
        for x, y, w, h in feat_rows:
            o.append("  {%d, %d, %d, %d}," % (x, y, w, h))
        o.append("};")
        o.append("constexpr LbpStump kWeak[] = {")
        for fi, subset, left, right in weak_rows:
            o.append("  {%d, {%s}, %s, %s}," % (fi, ", ".join("0x%08xu" % v for v in subset), f32(left), f32(right)))
        o.append("};")
    o.append("}  // namespace")
    o.append("")
    haar = ftype == "HAAR"
    o.append("extern const Cascade %s;" % symbol)
    o.append("const Cascade %s = {" % symbol)
    o.append('  "%s", CascadeType::%s, %d, %d,' % (name, "Haar" if haar else "Lbp", width, height))
    o.append("  %d, kStages, %d, %d," % (len(stage_rows), len(weak_rows), len(feat_rows)))
    o.append("  %s, %s, %s, %s," % ("kWeak" if haar else "nullptr", "nullptr" if haar else "kWeak",
                                     "kFeatures" if haar else "nullptr", "nullptr" if haar else "kFeatures"))
    o.append("};")
    o.append("")
    o.append("}  // namespace rt::face")
    tmp = out_path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write("\n".join(o) + "\n")
    os.replace(tmp, out_path)


def main():
    if len(sys.argv) != 4:
        sys.stderr.write("usage: cascade_to_cpp.py INPUT.xml SYMBOL OUTPUT.cpp\n")
        return 2
    path, symbol, out_path = sys.argv[1:]
    emit(path, symbol, out_path, convert(path, symbol))
    return 0


if __name__ == "__main__":
    sys.exit(main())
