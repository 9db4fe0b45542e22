#!/usr/bin/env python3
"""Side-by-side camera calibration: OpenCV (findChessboardCorners +
cornerSubPix + calibrateCamera) vs `genscan calibrate camera` on the same
images (run by hand; needs `pip install opencv-contrib-python-headless`).

    python3 bench/opencv_calibrate.py --board 8x6 --square 30 --fix-k3 \
        ../shared/data/shadow-two-plane-lowres/calib/*.jpg

Prints RMS, fx, fy, cx, cy for both, their differences and the wall-time
and CPU-time ratios (on a shared machine the CPU time is the steadier one). The refinement window follows genscan's default rule (0.3 × the
smallest corner spacing, clamped to 2..8 px half size) so both refine alike.
"""
import argparse
import json
import os
import resource
import subprocess
import tempfile
import time

import cv2
import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("images", nargs="+")
    ap.add_argument("--board", required=True, help="COLSxROWS inner corners")
    ap.add_argument("--square", type=float, required=True)
    ap.add_argument("--fix-k3", action="store_true")
    ap.add_argument("--genscan", default="target/release/genscan")
    ap.add_argument("--repeat", type=int, default=3, help="timing repetitions (best of)")
    a = ap.parse_args()
    cols, rows = (int(v) for v in a.board.lower().split("x"))
    obj = np.zeros((cols * rows, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * a.square
    flags = cv2.CALIB_FIX_K3 if a.fix_k3 else 0

    def run_opencv():
        objs, imgs, size = [], [], None
        for p in a.images:
            g = cv2.imread(p, cv2.IMREAD_GRAYSCALE)
            size = g.shape[::-1]
            ok, c = cv2.findChessboardCorners(g, (cols, rows))
            if not ok:
                print(f"opencv: no board in {p}")
                continue
            pts = c.reshape(rows, cols, 2)
            spacing = min(
                np.linalg.norm(np.diff(pts, axis=1), axis=2).min(),
                np.linalg.norm(np.diff(pts, axis=0), axis=2).min(),
            )
            half = int(min(8, max(2, np.floor(0.3 * spacing))))
            crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
            c = cv2.cornerSubPix(g, c, (half, half), (-1, -1), crit)
            objs.append(obj)
            imgs.append(c)
        rms, K, D, _, _ = cv2.calibrateCamera(objs, imgs, size, None, None, flags=flags)
        return rms, K, D, len(imgs)

    best_cv = cpu_cv = float("inf")
    for _ in range(a.repeat):
        t, c0 = time.perf_counter(), time.process_time()
        rms, K, D, n = run_opencv()
        best_cv = min(best_cv, time.perf_counter() - t)
        cpu_cv = min(cpu_cv, time.process_time() - c0)

    out = os.path.join(tempfile.mkdtemp(), "cam.calib.json")
    cmd = [a.genscan, "calibrate", "camera", *a.images, "--board", a.board, "--square", str(a.square), "-o", out]
    if a.fix_k3:
        cmd.append("--fix-k3")
    best_gs = cpu_gs = float("inf")
    for _ in range(a.repeat):
        t, c0 = time.perf_counter(), children_cpu()
        subprocess.run(cmd, check=True, capture_output=True)
        best_gs = min(best_gs, time.perf_counter() - t)
        cpu_gs = min(cpu_gs, children_cpu() - c0)
    g = json.load(open(out))
    c = g["camera"]
    print(f"views used: opencv {n}, genscan {len(g['views'])}")
    print(f"{'':8}{'opencv':>14}{'genscan':>14}{'diff':>12}")
    rows_ = [
        ("RMS px", rms, g["rms"]),
        ("fx", K[0, 0], c["fx"]),
        ("fy", K[1, 1], c["fy"]),
        ("cx", K[0, 2], c["cx"]),
        ("cy", K[1, 2], c["cy"]),
        ("k1", D.ravel()[0], c["distortion"]["k1"]),
        ("k2", D.ravel()[1], c["distortion"]["k2"]),
    ]
    for name, o, s in rows_:
        rel = f" ({100 * (s - o) / o:+.3f} %)" if name in ("fx", "fy") else ""
        print(f"{name:8}{o:14.5f}{s:14.5f}{s - o:12.5f}{rel}")
    print(f"time: opencv {best_cv * 1000:.1f} ms, genscan {best_gs * 1000:.1f} ms (process, incl. image decoding), "
          f"ratio genscan/opencv {best_gs / best_cv:.2f}")
    print(f"cpu time (user + system, all threads): opencv {cpu_cv * 1000:.1f} ms, genscan {cpu_gs * 1000:.1f} ms, "
          f"ratio genscan/opencv {cpu_gs / cpu_cv:.2f}")


def children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


if __name__ == "__main__":
    main()
