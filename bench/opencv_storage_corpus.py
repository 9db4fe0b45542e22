#!/usr/bin/env python3
"""Writes a corpus of OpenCV FileStorage files with OpenCV itself, for the
calibration crate's storage tests (by hand, not in CI; needs
`pip install opencv-python-headless numpy`).

    python3 bench/opencv_storage_corpus.py [OUT_DIR]

OUT_DIR defaults to calibration/tests/fixtures/storage. For every file
(YAML and XML, text and base64 data) it writes `NAME.yml`/`NAME.xml` and
records in `expected.json`, per file, every matrix (key path, rows, cols,
channels, values as read back by cv2.FileStorage) and every scalar, so the
Rust tests compare our reader with OpenCV's own.
"""
import json
import os
import sys

import cv2
import numpy as np

OUT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
    os.path.dirname(__file__), "..", "calibration", "tests", "fixtures", "storage")


def matrices(base64):
    """One matrix per OpenCV depth, with extreme values of each (OpenCV's
    base64 writer has no half floats). Every file holds the same values."""
    rng = np.random.default_rng(17)
    yield "m_u8", np.array([[0, 1, 127], [128, 254, 255]], dtype=np.uint8)
    yield "m_i8_3c", np.arange(-6, 6, dtype=np.int8).reshape(2, 2, 3)
    yield "m_u16", np.array([[0, 65535], [1, 40000]], dtype=np.uint16)
    yield "m_i16", np.array([[-32768, 32767, -1]], dtype=np.int16)
    yield "m_i32", np.array([[-2147483648], [2147483647], [7]], dtype=np.int32)
    yield "m_f32", rng.standard_normal((3, 4)).astype(np.float32)
    yield "m_f64", rng.standard_normal((3, 3)) * np.array([1e-300, 1.0, 1e300])
    yield "m_f64_2c", rng.standard_normal((2, 2, 2))
    if not base64:
        yield "m_f16", np.array([[1.5, -2.0, 65504.0, 0.000061035156]], dtype=np.float16)
    yield "m_empty", np.zeros((0, 0))
    yield "m_row", np.array([[0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1]])


def write(path, base64):
    flags = cv2.FILE_STORAGE_WRITE | (cv2.FILE_STORAGE_BASE64 if base64 else 0)
    fs = cv2.FileStorage(path, flags)
    for k, m in matrices(base64):
        fs.write(k, m)
    fs.write("s_text", "hello world")
    fs.write("s_colon", "a: b # not a comment")
    fs.write("s_empty", "")
    fs.write("i_int", -5)
    fs.write("r_real", 2.5)
    fs.startWriteStruct("cam_rvecs", cv2.FileNode_SEQ)
    fs.endWriteStruct()
    fs.startWriteStruct("empty_map", cv2.FileNode_MAP)
    fs.endWriteStruct()
    fs.startWriteStruct("nested", cv2.FileNode_MAP)
    fs.write("inner", np.eye(2))
    fs.startWriteStruct("list", cv2.FileNode_SEQ)
    fs.write("", np.eye(3) * 2.0)
    fs.write("", 3)
    fs.startWriteStruct("", cv2.FileNode_MAP)
    fs.write("deep", np.array([[1.0, 2.0]]))
    fs.endWriteStruct()
    fs.endWriteStruct()
    fs.startWriteStruct("nothing", cv2.FileNode_SEQ)
    fs.endWriteStruct()
    fs.endWriteStruct()
    fs.startWriteStruct("flow_seq", cv2.FileNode_SEQ | cv2.FileNode_FLOW)
    for v in (1, 2, 3):
        fs.write("", v)
    fs.endWriteStruct()
    fs.startWriteStruct("views", cv2.FileNode_SEQ)
    for i in range(3):
        fs.write("", np.array([[0.1 * i], [-1.0 / 3.0], [2.0 ** -40]]))
    fs.endWriteStruct()
    fs.write("nd", np.arange(24, dtype=np.int32).reshape(2, 3, 4, 1))
    fs.release()


def is_matrix(node):
    return node.isMap() and "dt" in node.keys() and (
        "rows" in node.keys() or "sizes" in node.keys())


def collect(node, path, out):
    if is_matrix(node):
        m = node.mat()
        m = np.zeros((0, 0)) if m is None else np.asarray(m)
        nd = "sizes" in node.keys()
        rows = m.shape[0] if m.ndim >= 1 and m.size else 0
        if nd:
            cols, channels = int(np.prod(m.shape[1:])), 1
        else:
            cols = m.shape[1] if m.ndim >= 2 else (1 if m.size else 0)
            channels = m.shape[2] if m.ndim == 3 else 1
        out["matrices"].append({
            "path": "/".join(path),
            "rows": int(rows),
            "cols": int(cols),
            "channels": int(channels),
            "data": [float(v) for v in m.astype(np.float64).ravel()],
        })
    elif node.isMap():
        for k in node.keys():
            collect(node.getNode(k), path + [k], out)
    elif node.isSeq():
        for i in range(node.size()):
            collect(node.at(i), path + [str(i)], out)
    elif node.isString():
        out["strings"].append({"path": "/".join(path), "value": node.string()})
    elif node.isInt() or node.isReal():
        out["numbers"].append({"path": "/".join(path), "value": float(node.real())})


def main():
    os.makedirs(OUT, exist_ok=True)
    expected = {}
    for ext in ("yml", "xml"):
        for base64 in (False, True):
            name = f"opencv_{'base64' if base64 else 'text'}.{ext}"
            path = os.path.join(OUT, name)
            write(path, base64)
            fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
            out = {"matrices": [], "numbers": [], "strings": []}
            collect(fs.root(), [], out)
            fs.release()
            expected[name] = out
    with open(os.path.join(OUT, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1, sort_keys=True)
        f.write("\n")
    print(f"wrote {len(expected)} files and expected.json to {OUT} (OpenCV {cv2.__version__})")


if __name__ == "__main__":
    main()
