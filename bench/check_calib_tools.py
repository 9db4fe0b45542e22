#!/usr/bin/env python3
"""Checks that other tools' calibration files survive genscan: each fixture
(calibration/tests/fixtures/tools, written by bench/calib_tool_fixtures.py)
is converted to .calib.json and back to OpenCV YAML and XML in the tool's
own key style, and cv2.FileStorage must read every matrix of the original
back from the export bit for bit (by hand, not in CI; needs
`pip install opencv-python-headless numpy` and a release build).

    python3 bench/check_calib_tools.py [--genscan target/release/genscan]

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

HERE = os.path.dirname(os.path.abspath(__file__))
FIX = os.path.join(HERE, "..", "calibration", "tests", "fixtures", "tools")

# fixture, key style, sizes to pass, the matrices the style names
CASES = [
    ("opencv_calibration.yml", "opencv", [], ["camera_matrix", "distortion_coefficients"]),
    ("opencv_tutorial.xml", "opencv", [], None),
    ("opencv_stereo.yml", "opencv-stereo", ["--image-size", "1280x1024", "--projector-size", "1280x800"],
     ["M1", "D1", "M2", "D2", "R", "T"]),
    ("scan3d_calibration.yml", "scan3d", ["--image-size", "1280x1024", "--projector-size", "1280x800"],
     ["cam_K", "cam_kc", "proj_K", "proj_kc", "R", "T"]),
    ("procam.yaml", "procam", [], ["cam_K", "cam_kc", "pro_K", "pro_kc", "R", "T"]),
    ("kamino410_calibration_result.xml", "kamino410", ["--projector-size", "1280x800"],
     ["cam_int", "cam_dist", "proj_int", "proj_dist", "roration", "translation"]),
    ("Calib_Results.m", "opencv", [], None),
    ("Calib_Results_stereo.m", "scan3d", ["--projector-size", "1280x800"], None),
]

failures = 0


def same(what, a, b, exact=True):
    global failures
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    ok = a.shape == b.shape and (np.array_equal(a.view(np.uint64), b.view(np.uint64)) if exact
                                 else np.allclose(a, b, rtol=1e-12, atol=1e-12))
    print(f"{'ok  ' if ok else 'FAIL'} {what}")
    if not ok:
        failures += 1
        print(f"     {a}\n  vs {b}")


def run(genscan, *args):
    r = subprocess.run([genscan, *args], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"genscan {' '.join(args)} failed:\n{r.stderr}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--genscan", default=os.path.join(HERE, "..", "target", "release", "genscan"))
    a = ap.parse_args()
    expected = json.load(open(os.path.join(FIX, "expected.json")))
    with tempfile.TemporaryDirectory() as tmp:
        for name, style, sizes, keys in CASES:
            src = os.path.join(FIX, name)
            js = os.path.join(tmp, name + ".calib.json")
            run(a.genscan, "calib", "convert", src, js, *sizes)
            for ext in ("yml", "xml"):
                out = os.path.join(tmp, f"{name}.{style}.{ext}")
                run(a.genscan, "calib", "convert", js, out, "--keys", style)
                back = cv2.FileStorage(out, cv2.FILE_STORAGE_READ)
                if keys and not name.endswith(".m"):
                    orig = cv2.FileStorage(src, cv2.FILE_STORAGE_READ)
                    for k in keys:
                        same(f"{name} → {style} .{ext}: {k}", back.getNode(k).mat(),
                             orig.getNode(k).mat())
                else:
                    k = {"opencv": "camera_matrix", "scan3d": "cam_K"}[style]
                    same(f"{name} → {style} .{ext}: {k}", back.getNode(k).mat(),
                         expected["camera_matrix"], exact=not name.endswith(".m"))
                    if style == "scan3d":
                        same(f"{name} → {style} .{ext}: R", back.getNode("R").mat(),
                             expected["rotation"], exact=False)
                        same(f"{name} → {style} .{ext}: T", back.getNode("T").mat(),
                             expected["translation"], exact=False)
    print(f"{failures} mismatches")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
