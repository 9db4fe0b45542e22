#!/usr/bin/env python3
"""Checks genscan's OpenCV FileStorage export against OpenCV itself (by hand,
not in CI; needs `pip install opencv-contrib-python-headless`).

    python3 bench/check_opencv_yaml.py RIG.calib.json [--genscan target/release/genscan]

1. `genscan calib convert` the JSON to .yml and .xml, read both with
   cv2.FileStorage and compare every number bit for bit with the JSON.
2. Write single-camera and procam files with cv2.FileStorage (YAML and XML),
   `genscan calib convert` them to JSON and compare the numbers again.
Exits non-zero on any mismatch.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import cv2
import numpy as np

failures = 0


def check(what, a, b):
    global failures
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    same = a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))
    if not same:
        failures += 1
    print(f"{'ok  ' if same else 'FAIL'} {what}: {a.tolist()} vs {b.tolist()}")


def k_of(c):
    return [c["fx"], c["skew"], c["cx"], 0.0, c["fy"], c["cy"], 0.0, 0.0, 1.0]


def d_of(c):
    d = c["distortion"]
    return [d["k1"], d["k2"], d["p1"], d["p2"], d["k3"]]


def genscan(bin_, *args):
    r = subprocess.run([bin_, *args], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"genscan {' '.join(args)} failed: {r.stderr}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("json_file")
    ap.add_argument("--genscan", default="target/release/genscan")
    a = ap.parse_args()
    rig = json.load(open(a.json_file))
    cam = rig["camera"]
    tmp = tempfile.mkdtemp()
    # 1. genscan writes, OpenCV reads.
    for ext in ("yml", "xml"):
        out = os.path.join(tmp, f"rig.{ext}")
        genscan(a.genscan, "calib", "convert", a.json_file, out)
        fs = cv2.FileStorage(out, cv2.FILE_STORAGE_READ)
        if not fs.isOpened():
            sys.exit(f"cv2.FileStorage could not open {out}")
        proj = rig.get("projector")
        kname, dname = ("cam_int", "cam_dist") if proj else ("camera_matrix", "distortion_coefficients")
        check(f"{ext} {kname}", fs.getNode(kname).mat(), k_of(cam))
        check(f"{ext} {dname}", fs.getNode(dname).mat(), d_of(cam))
        check(f"{ext} image_width", [fs.getNode("image_width").real()], [cam["width"]])
        check(f"{ext} image_height", [fs.getNode("image_height").real()], [cam["height"]])
        if proj:
            pi = proj["intrinsics"]
            check(f"{ext} proj_int", fs.getNode("proj_int").mat(), k_of(pi))
            check(f"{ext} proj_dist", fs.getNode("proj_dist").mat(), d_of(pi))
            check(f"{ext} rotation", fs.getNode("rotation").mat(), proj["pose"]["rotation"])
            check(f"{ext} translation", fs.getNode("translation").mat(), proj["pose"]["translation"])
        print(f"     {ext} unit = {fs.getNode('unit').string()!r}")
        fs.release()
    # 2. OpenCV writes, genscan reads.
    rng = np.random.default_rng(7)
    K = np.array([[812.123456789, 0, 319.87654321], [0, 813.5555555, 241.333333], [0, 0, 1]])
    D = np.array([[-0.2134567891, 0.0456789, 0.00123456, -0.000987654, 0.0111111]])
    R, _ = cv2.Rodrigues(rng.normal(size=3) * 0.1)
    T = rng.normal(size=(3, 1)) * 100
    for ext in ("yml", "xml"):
        for procam in (False, True):
            src = os.path.join(tmp, f"cv_{'procam' if procam else 'cam'}.{ext}")
            fs = cv2.FileStorage(src, cv2.FILE_STORAGE_WRITE)
            fs.write("image_width", 640)
            fs.write("image_height", 480)
            if procam:
                fs.write("cam_int", K)
                fs.write("cam_dist", D)
                fs.write("proj_int", K * [[1.2], [1.2], [1]])
                fs.write("proj_dist", D * 0.5)
                fs.write("roration", R)
                fs.write("translation", T)
            else:
                fs.write("camera_matrix", K)
                fs.write("distortion_coefficients", D)
            fs.release()
            dst = src + ".calib.json"
            args = ["calib", "convert", src, dst] + (["--projector-size", "1024x768"] if procam else [])
            genscan(a.genscan, *args)
            back = json.load(open(dst))
            check(f"cv2 {os.path.basename(src)} K", k_of(back["camera"]), K)
            check(f"cv2 {os.path.basename(src)} D", d_of(back["camera"]), D)
            if procam:
                p = back["projector"]
                check(f"cv2 {os.path.basename(src)} proj K", k_of(p["intrinsics"]), K * [[1.2], [1.2], [1]])
                check(f"cv2 {os.path.basename(src)} R", p["pose"]["rotation"], R)
                check(f"cv2 {os.path.basename(src)} T", p["pose"]["translation"], T)
    print(f"{failures} mismatches (OpenCV {cv2.__version__})")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
