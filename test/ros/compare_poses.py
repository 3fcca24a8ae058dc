#!/usr/bin/env python3
"""Compares the pose files of a flat folder written from a bag with a dataset's: every written frame must be
in the allowed list (e.g. train.txt: no frame whose SLAM pose was absent), and its pose must match the dataset's
within the tolerances. Writes the written frame names to --kept. Plain Python (no numpy)."""
import argparse
import glob
import math
import os
import sys


def read_matrix(path):
    rows = [[float(v) for v in line.split()] for line in open(path) if line.strip()]
    if len(rows) != 4 or any(len(r) != 4 for r in rows):
        raise ValueError(path + ": not a 4x4 matrix")
    return rows


def pose_error(a, b):
    dt = math.sqrt(sum((a[i][3] - b[i][3]) ** 2 for i in range(3)))
    # trace(Ra^T Rb), normalized by the matrices' own scale (ground-truth rotations of 7-Scenes are orthonormal only
    # to 1e-4, which alone reads as 1 degree through the trace)
    def dot(x, y):
        return sum(x[k][i] * y[k][i] for i in range(3) for k in range(3))
    tr = dot(a, b) / math.sqrt(dot(a, a) / 3.0 * dot(b, b) / 3.0)
    return dt, math.degrees(math.acos(max(-1.0, min(1.0, (tr - 1.0) / 2.0))))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--written", required=True)
    p.add_argument("--dataset", required=True)
    p.add_argument("--allowed", required=True)
    p.add_argument("--kept", required=True)
    p.add_argument("--max-mm", type=float, default=2.0)
    p.add_argument("--max-deg", type=float, default=0.2)
    p.add_argument("--min-frames", type=int, default=1)
    a = p.parse_args()
    allowed = {l.strip() for l in open(a.allowed) if l.strip()}
    kept = sorted(os.path.basename(f)[: -len(".pose.txt")] for f in glob.glob(os.path.join(a.written, "*.pose.txt")))
    failures = []
    leaked = [k for k in kept if k not in allowed]
    if leaked:
        failures.append("%d frames written whose SLAM pose was absent: %s" % (len(leaked), " ".join(leaked[:10])))
    if len(kept) < a.min_frames:
        failures.append("only %d frames written, expected at least %d" % (len(kept), a.min_frames))
    errors = [pose_error(read_matrix(os.path.join(a.written, k + ".pose.txt")),
                         read_matrix(os.path.join(a.dataset, k + ".pose.txt"))) for k in kept]
    if errors:
        mm = sorted(e[0] * 1000.0 for e in errors)
        deg = sorted(e[1] for e in errors)
        print("compare_poses: %d frames; pose vs ground truth: median %.3f mm / %.4f deg, max %.3f mm / %.4f deg"
              % (len(kept), mm[len(mm) // 2], deg[len(deg) // 2], mm[-1], deg[-1]))
        if mm[-1] > a.max_mm or deg[-1] > a.max_deg:
            failures.append("pose interpolated from tf off by %.3f mm / %.4f deg (max %.1f mm / %.2f deg)"
                            % (mm[-1], deg[-1], a.max_mm, a.max_deg))
    with open(a.kept, "w") as f:
        f.write("".join(k + "\n" for k in kept))
    for m in failures:
        print("compare_poses: FAIL: " + m)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
