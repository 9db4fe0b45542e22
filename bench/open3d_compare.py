#!/usr/bin/env python3
"""Open3D timings on exactly the data of `cargo bench -p genscan-reconstruct
--bench reconstruct` (which writes it to $TMPDIR/genscan-bench/): point-to-plane
ICP on two 40k-point clouds from the same start, and kNN normals (k = 16) on
the 1280x1024 range image's points. Quote the ratio against the criterion
numbers. Run by hand after the benchmark:
    python3 bench/open3d_compare.py
"""
import json
import os
import sys
import tempfile
import time

import numpy as np

try:
    import open3d as o3d
except ImportError:
    sys.exit("open3d is not installed (pip install open3d-cpu)")

D = os.path.join(tempfile.gettempdir(), "genscan-bench")


def best_of(n, f):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        r = f()
        ts.append(time.perf_counter() - t0)
    return min(ts), float(np.median(ts)), r


def main():
    if not os.path.isdir(D):
        sys.exit(f"{D} is absent: run the criterion benchmark first")
    src = o3d.io.read_point_cloud(os.path.join(D, "icp_source.ply"))
    dst = o3d.io.read_point_cloud(os.path.join(D, "icp_target.ply"))
    v = json.load(open(os.path.join(D, "icp_start.json")))
    # nalgebra stores the matrix column-major.
    start = np.eye(4)
    start[:3, :3] = np.array(v[:9]).reshape(3, 3).T
    start[:3, 3] = v[9:12]
    print(f"threads: Open3D default; source {len(src.points)} target {len(dst.points)} points")
    for dist in (10.0, 3.0):
        def icp():
            return o3d.pipelines.registration.registration_icp(
                src, dst, dist, start,
                o3d.pipelines.registration.TransformationEstimationPointToPlane(),
                o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=60))
        tmin, tmed, r = best_of(5, icp)
        print(f"Open3D ICP p2plane (target normals from the file) d={dist} mm: "
              f"median {tmed * 1000:.1f} ms (min {tmin * 1000:.1f}), inlier RMSE {r.inlier_rmse:.4f} mm, "
              f"fitness {r.fitness:.3f}")
    pc = o3d.io.read_point_cloud(os.path.join(D, "normals_1280x1024.ply"))
    def normals():
        c = o3d.geometry.PointCloud(pc.points)
        c.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=16))
        return c
    tmin, tmed, _ = best_of(5, normals)
    print(f"Open3D estimate_normals kNN 16 on {len(pc.points)} points: median {tmed * 1000:.1f} ms (min {tmin * 1000:.1f})")


if __name__ == "__main__":
    main()
