#!/usr/bin/env python3
"""Side-by-side checks of genscan's Gray-code decoder against OpenCV's.

Needs: pip install opencv-contrib-python-headless OpenEXR numpy

  # Real data: per-pixel agreement with cv2.structured_light.GrayCodePattern
  # (black threshold 40, white threshold 5), fraction of board pixels decoded,
  # and the RMS distance of each triangulated board to its best-fit plane.
  python3 bench/opencv_graycode.py compare \
      --data ../shared/data/procam-chessboard --genscan target/release/genscan

  # Speed: OpenCV's decoder on a capture folder (images in name order,
  # OpenCV layout), to set beside `cargo bench -p genscan-reconstruct --bench procam`.
  python3 bench/opencv_graycode.py time --capture DIR --projector 1280x800

Board masks come from cv2.findChessboardCorners (9 x 7 inner corners) on the
white frame, grown by one square on every side (the whole printed board).
"""

import argparse
import glob
import os
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np
import OpenEXR


def load_capture(folder):
    files = sorted(
        f
        for f in glob.glob(os.path.join(folder, "*"))
        if f.lower().endswith((".png", ".jpg", ".jpeg", ".tif", ".tiff"))
    )
    return [cv2.imread(f, cv2.IMREAD_GRAYSCALE) for f in files]


def opencv_codes(imgs, proj_w, proj_h, black=40, white=5):
    """Per-pixel (col, row) from OpenCV's own decoder; -1 where it rejects.

    OpenCV's shadow mask is white - black > blackThreshold; inside it,
    getProjPixel rejects a pixel when any pattern/inverse pair differs by
    less than whiteThreshold."""
    gc = cv2.structured_light.GrayCodePattern.create(proj_w, proj_h)
    gc.setBlackThreshold(black)
    gc.setWhiteThreshold(white)
    n = gc.getNumberOfPatternImages()
    pat, wimg, bimg = imgs[:n], imgs[n], imgs[n + 1]
    h, w = wimg.shape
    col = np.full((h, w), -1, np.int32)
    row = np.full((h, w), -1, np.int32)
    mask = (wimg.astype(np.int32) - bimg.astype(np.int32)) > black
    ys, xs = np.nonzero(mask)
    for x, y in zip(xs.tolist(), ys.tolist()):
        err, p = gc.getProjPixel(pat, x, y)
        if not err:
            col[y, x], row[y, x] = p
    return col, row


def read_exr(path):
    chans = OpenEXR.File(path).channels()
    return {k: v.pixels for k, v in chans.items()}


def board_mask(white, corners=(9, 7)):
    ok, c = cv2.findChessboardCorners(white, corners)
    if not ok:
        return None
    c = cv2.cornerSubPix(
        white, c, (11, 11), (-1, -1),
        (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01),
    ).reshape(-1, 2)
    nx, ny = corners
    grid = np.array([[i, j] for j in range(ny) for i in range(nx)], np.float64)
    H, _ = cv2.findHomography(grid, c)
    outer = np.array([[-1, -1], [nx, -1], [nx, ny], [-1, ny]], np.float64)
    poly = cv2.perspectiveTransform(outer.reshape(-1, 1, 2), H).reshape(-1, 2)
    m = np.zeros(white.shape, np.uint8)
    cv2.fillPoly(m, [np.round(poly).astype(np.int32)], 1)
    return m.astype(bool)


def plane_rms(points):
    c = points.mean(0)
    _, s, vt = np.linalg.svd(points - c, full_matrices=False)
    d = (points - c) @ vt[2]
    rms = np.sqrt(np.mean(d * d))
    # The same after one 3-sigma trim (isolated spikes at stripe edges).
    keep = np.abs(d) < 3 * rms
    c2 = points[keep].mean(0)
    _, _, vt2 = np.linalg.svd(points[keep] - c2, full_matrices=False)
    d2 = (points[keep] - c2) @ vt2[2]
    return rms, np.sqrt(np.mean(d2 * d2)), keep.mean()


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{r.stderr}")
    return r.stdout


def compare(args):
    work = args.work or tempfile.mkdtemp(prefix="genscan-opencv-")
    calib = os.path.join(args.data, "calibration_result.xml")
    views = sorted(glob.glob(os.path.join(args.data, "capture_*")))
    pw, ph = args.projector
    print(f"{'view':<10} {'agree%':>7} {'both':>8} {'board dec% genscan':>19} {'opencv':>7} "
          f"{'plane RMS sub':>14} {'trim':>6} {'integer':>8} {'trim':>6}")
    agree_all, both_all = 0, 0
    for v in views:
        name = os.path.basename(v)
        common = ["--layout", "opencv", "--projector", f"{pw}x{ph}"]
        ci = os.path.join(work, f"{name}.int.exr")
        run([args.genscan, "decode", "graycode", v, *common, "--no-subpixel", "--no-png", "-o", ci])
        rs = os.path.join(work, f"{name}.range.exr")
        ri = os.path.join(work, f"{name}.range.int.exr")
        tri = ["triangulate", v, *common, "--calib", calib, "--projector-scale", str(args.projector_scale)]
        run([args.genscan, *tri, "-o", rs])
        run([args.genscan, *tri, "--no-subpixel", "-o", ri])
        imgs = load_capture(v)
        cvc, cvr = opencv_codes(imgs, pw, ph)
        g = read_exr(ci)
        gcol, grow = g["col"], g["row"]
        mine = np.isfinite(gcol) & np.isfinite(grow)
        theirs = cvc >= 0
        both = mine & theirs
        agree = both & (np.nan_to_num(gcol, nan=-9).astype(np.int32) == cvc) & (
            np.nan_to_num(grow, nan=-9).astype(np.int32) == cvr)
        agree_all += int(agree.sum())
        both_all += int(both.sum())
        board = board_mask(imgs[-2])
        row = f"{name:<10} {100 * agree.sum() / max(both.sum(), 1):7.2f} {int(both.sum()):8d} "
        if board is None:
            print(row + "board not found")
            continue
        row += f"{100 * mine[board].mean():19.1f} {100 * theirs[board].mean():7.1f} "
        for path in (rs, ri):
            r = read_exr(path)
            pts = np.stack([r["X"], r["Y"], r["Z"]], -1)[board]
            pts = pts[np.isfinite(pts).all(1)].astype(np.float64)
            rms, trimmed, _ = plane_rms(pts)
            row += f"{rms:14.3f} {trimmed:6.3f} " if path == rs else f"{rms:8.3f} {trimmed:6.3f}"
        print(row)
    print(f"overall agreement on pixels both decode: {100 * agree_all / max(both_all, 1):.3f} % "
          f"of {both_all}")
    print(f"(outputs in {work})")


def time_opencv(args):
    pw, ph = args.projector
    imgs = load_capture(args.capture)
    gc = cv2.structured_light.GrayCodePattern.create(pw, ph)
    gc.setBlackThreshold(40)
    gc.setWhiteThreshold(5)
    n = gc.getNumberOfPatternImages()
    if len(imgs) != n + 2:
        sys.exit(f"{args.capture}: {len(imgs)} images, OpenCV layout for {pw}x{ph} needs {n + 2}")
    pat, w, b = imgs[:n], imgs[n], imgs[n + 1]
    # decode() needs two or more cameras and also matches them; the time
    # of one camera's decode is the increase from two to three cameras.
    best = {}
    for k in (2, 3):
        ts = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            gc.decode([pat] * k, None, [b] * k, [w] * k, cv2.structured_light.DECODE_3D_UNDERWORLD)
            ts.append(time.perf_counter() - t)
        best[k] = min(ts)
    per_cam = best[3] - best[2]
    h, wd = w.shape
    mpf = wd * h * (n + 2) / 1e6
    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads, {wd}x{h}, {n + 2} frames")
    print(f"decode() 2 cameras {best[2]:.3f} s, 3 cameras {best[3]:.3f} s")
    print(f"one camera's decode ~ {per_cam:.3f} s = {mpf / per_cam:.1f} megapixel-frames/s "
          f"(half of the two-camera call: {best[2] / 2:.3f} s = {mpf / (best[2] / 2):.1f} Mpf/s)")


def size(s):
    w, h = s.lower().split("x")
    return int(w), int(h)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compare")
    c.add_argument("--data", required=True)
    c.add_argument("--genscan", default="target/release/genscan")
    c.add_argument("--projector", type=size, default=(1024, 768))
    c.add_argument("--projector-scale", type=float, default=2.0,
                   help="calibration projector pixels per pattern pixel (2 for procam-chessboard)")
    c.add_argument("--work")
    t = sub.add_parser("time")
    t.add_argument("--capture", required=True)
    t.add_argument("--projector", type=size, required=True)
    t.add_argument("--repeat", type=int, default=3)
    a = p.parse_args()
    compare(a) if a.cmd == "compare" else time_opencv(a)


if __name__ == "__main__":
    main()
