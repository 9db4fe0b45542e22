#!/usr/bin/env python3
"""Interop check, run by hand: files genscan writes are read by Open3D,
plyfile and the OpenEXR Python bindings with the same content.

    cargo build --release && python3 bench/interop.py

Writes a synthetic range image through `genscan convert` from the bunny's
range_grid (EXR), then PLY in all three encodings, and a mesh (PLY, OBJ);
each is read back with the third-party readers and compared.
"""
import os
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GENSCAN = os.path.join(ROOT, "target", "release", "genscan")
BUNNY = os.path.join(ROOT, "..", "shared", "data", "bunny-two-scans", "bun000.ply")

failures = 0


def check(cond, what):
    global failures
    print(("ok   " if cond else "FAIL ") + what)
    failures += 0 if cond else 1


def run(*args):
    subprocess.run([GENSCAN, *args], check=True, capture_output=True)


def main():
    import open3d as o3d
    import plyfile
    import OpenEXR

    if not os.path.exists(BUNNY):
        sys.exit(f"skipping: {BUNNY} is absent")
    ref = np.array([[float(v) for v in line.split()[:3]] for line in
                    open(BUNNY).read().split("end_header\n", 1)[1].splitlines()[:40256]])
    with tempfile.TemporaryDirectory() as tmp:
        exr = os.path.join(tmp, "bun000.exr")
        run("convert", BUNNY, exr)
        f = OpenEXR.File(exr)
        ch = f.channels()
        check(all(k in ch for k in ("X", "Y", "Z", "confidence")), f"OpenEXR sees channels {sorted(ch)}")
        X, Y, Z = (np.asarray(ch[k].pixels, dtype=np.float64) for k in ("X", "Y", "Z"))
        check(X.shape == (400, 512), f"EXR size {X.shape}")
        valid = np.isfinite(Z)
        check(valid.sum() == 40256, f"EXR valid pixels {valid.sum()}")
        pts = np.stack([X[valid], Y[valid], Z[valid]], axis=1)
        check(np.allclose(np.sort(pts, axis=0), np.sort(ref, axis=0), atol=1e-6), "EXR points equal the scan's")
        hdr = f.header()
        check(hdr.get("unit") is not None, f"EXR unit attribute {hdr.get('unit')!r}")

        for fmt in ("ascii", "binary_little_endian", "binary_big_endian"):
            ply = os.path.join(tmp, f"bun_{fmt}.ply")
            run("convert", exr, ply, "--format", fmt)
            pc = o3d.io.read_point_cloud(ply)
            p = np.asarray(pc.points)
            check(len(p) > 39000 and pc.has_normals(), f"Open3D reads {fmt}: {len(p)} points, normals {pc.has_normals()}")
            d = plyfile.PlyData.read(ply)
            v = d["vertex"]
            names = [pr.name for pr in v.properties]
            check(names[:6] == ["x", "y", "z", "nx", "ny", "nz"] and "confidence" in names,
                  f"plyfile reads {fmt}: {names}")
            check(np.allclose(np.stack([v["x"], v["y"], v["z"]], 1), p), f"plyfile and Open3D agree ({fmt})")
            n = np.stack([v["nx"], v["ny"], v["nz"]], 1)
            check(np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-5), f"unit normals ({fmt})")

        mesh_ply = os.path.join(tmp, "mesh.ply")
        mesh_obj = os.path.join(tmp, "mesh.obj")
        run("mesh", exr, "-o", mesh_ply)
        run("mesh", exr, "-o", mesh_obj)
        for m in (mesh_ply, mesh_obj):
            tm = o3d.io.read_triangle_mesh(m)
            check(len(tm.triangles) > 60000 and len(tm.vertices) > 39000,
                  f"Open3D reads {os.path.basename(m)}: {len(tm.vertices)} vertices, {len(tm.triangles)} triangles")
        d = plyfile.PlyData.read(mesh_ply)
        check(len(d["face"]) == len(o3d.io.read_triangle_mesh(mesh_ply).triangles), "plyfile reads the faces")
    print(f"{failures} failed")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
