#!/usr/bin/env python3
"""genscan vs Open3D point-to-plane ICP on the Stanford bunny (bun000/bun045).

Both start from the README alignment of bun045 perturbed by 3 degrees and
5 mm (a fixed rotation axis and direction), register bun045 onto bun000, and
are scored the same way: Open3D's evaluate_registration RMSE and fitness at
a 1 mm correspondence distance, plus the pose error against the README
alignment (rotation, and displacement at the scan's centroid). Time is wall
time of the registration call for Open3D and of the whole `genscan merge
--icp` process (file reading and normals included) for genscan.

Run by hand from the repository root after `cargo build --release`:
    python3 bench/open3d_icp.py [--genscan target/release/genscan]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

try:
    import open3d as o3d
except ImportError:
    sys.exit("open3d is not installed (pip install open3d-cpu)")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "..", "shared", "data", "bunny-two-scans")


def quat_matrix(w, x, y, z):
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def rot_axis_angle(axis, deg):
    a = np.asarray(axis, float)
    a /= np.linalg.norm(a)
    t = np.radians(deg)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k


def pose_error(T, truth, centroid):
    d = T @ np.linalg.inv(truth)
    angle = np.degrees(np.arccos(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1)))
    c = np.append(centroid, 1.0)
    return angle, np.linalg.norm((T @ c)[:3] - (truth @ c)[:3])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--genscan", default=os.path.join(ROOT, "target", "release", "genscan"))
    args = ap.parse_args()
    if not os.path.isdir(DATA):
        sys.exit(f"skipping: {DATA} is absent")
    src = o3d.io.read_point_cloud(os.path.join(DATA, "bun045.ply"))
    dst = o3d.io.read_point_cloud(os.path.join(DATA, "bun000.ply"))
    # README: p_common = R(q)^-1 p + t
    q = quat_matrix(0.955586, 0.00548449, -0.294635, -0.0038555)
    truth = np.eye(4)
    truth[:3, :3] = q.T
    truth[:3, 3] = [-0.0520211, -0.000383981, -0.0109223]
    centroid = np.asarray(src.points).mean(axis=0)
    aligned_c = (truth @ np.append(centroid, 1))[:3]
    r = rot_axis_angle([0.3, 1.0, -0.2], 3.0)
    d = np.eye(4)
    d[:3, :3] = r
    d[:3, 3] = aligned_c - r @ aligned_c + 0.005 * np.array([1.0, -0.5, 0.4]) / np.linalg.norm([1.0, -0.5, 0.4])
    start = d @ truth
    e0 = pose_error(start, truth, centroid)
    print(f"start: {e0[0]:.3f} deg, {e0[1] * 1000:.3f} mm at the centroid")

    rows = []
    # Open3D: normals by hybrid kNN/radius search, then point-to-plane ICP.
    t0 = time.perf_counter()
    dst.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.003, max_nn=16))
    t_normals = time.perf_counter() - t0
    for dist in (0.01, 0.002):
        t0 = time.perf_counter()
        res = o3d.pipelines.registration.registration_icp(
            src, dst, dist, start,
            o3d.pipelines.registration.TransformationEstimationPointToPlane(),
            o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=200,
                                                              relative_fitness=1e-9,
                                                              relative_rmse=1e-9))
        t = time.perf_counter() - t0
        rows.append((f"Open3D p2plane d={dist * 1000:g}mm", res.transformation, t + t_normals))

    # genscan: merge with a poses file holding the same start.
    with tempfile.TemporaryDirectory() as tmp:
        poses = os.path.join(tmp, "start.poses.json")
        views = [
            {"scan": os.path.join(DATA, "bun000.ply"), "rotation": np.eye(3).tolist(), "translation": [0, 0, 0]},
            {"scan": os.path.join(DATA, "bun045.ply"), "rotation": start[:3, :3].tolist(),
             "translation": start[:3, 3].tolist()},
        ]
        json.dump({"format": "genscan-poses", "version": 1, "unit": "m", "views": views}, open(poses, "w"))
        out = os.path.join(tmp, "merged.ply")
        refined = os.path.join(tmp, "refined.poses.json")
        t0 = time.perf_counter()
        subprocess.run([args.genscan, "merge", "--poses", poses, "--icp", "--poses-out", refined, "-o", out],
                       check=True, capture_output=True)
        t = time.perf_counter() - t0
        v = json.load(open(refined))["views"]
        T = np.eye(4)
        T[:3, :3] = np.array(v[1]["rotation"])
        T[:3, 3] = v[1]["translation"]
        rows.append(("genscan merge --icp (whole run)", T, t))

    print(f"{'method':36s} {'rot err':>9s} {'centroid':>10s} {'RMSE@1mm':>10s} {'fitness':>8s} {'time':>8s}")
    for name, T, t in rows:
        ev = o3d.pipelines.registration.evaluate_registration(src, dst, 0.001, T)
        a, c = pose_error(T, truth, centroid)
        print(f"{name:36s} {a:8.4f}° {c * 1000:7.4f} mm {ev.inlier_rmse * 1000:7.4f} mm {ev.fitness:8.3f} {t:7.3f} s")


if __name__ == "__main__":
    main()
