#!/usr/bin/env python3
"""Writes calibration files in the layouts of the tools genscan users come
from, for the calibration crate's import tests (by hand, not in CI; needs
`pip install opencv-python-headless numpy`).

    python3 bench/calib_tool_fixtures.py [OUT_DIR]

OUT_DIR defaults to calibration/tests/fixtures/tools. OpenCV files are
written by cv2.FileStorage with each tool's key names; the Bouguet toolbox
scripts with the toolbox's own fprintf layout. `expected.json` holds the rig
(K, distortion, R, T, sizes) each file must import as.
"""
import json
import os
import sys

import cv2
import numpy as np

OUT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
    os.path.dirname(__file__), "..", "calibration", "tests", "fixtures", "tools")

CAM_SIZE = (1280, 1024)
PROJ_SIZE = (1280, 800)
K_CAM = np.array([[2612.53, 0.0, 641.27], [0.0, 2609.88, 508.91], [0.0, 0.0, 1.0]])
D_CAM = np.array([[-0.0871, 0.1732, 0.00063, -0.00041, -0.2108]])
K_PROJ = np.array([[2201.17, 0.0, 652.4], [0.0, 2198.6, 801.3], [0.0, 0.0, 1.0]])
D_PROJ = np.array([[0.0412, -0.1093, 0.0011, 0.00024, 0.0]])
R, _ = cv2.Rodrigues(np.array([[0.021], [-0.3487], [0.0113]]))
T = np.array([[182.41], [-11.07], [38.26]])


def fs(name):
    return cv2.FileStorage(os.path.join(OUT, name), cv2.FILE_STORAGE_WRITE)


def opencv_calibration_sample():
    # samples/cpp/calibration.cpp saveCameraParams
    f = fs("opencv_calibration.yml")
    f.write("calibration_time", "Mon Dec 21 17:00:00 2026")
    f.write("nframes", 12)
    f.write("image_width", CAM_SIZE[0])
    f.write("image_height", CAM_SIZE[1])
    f.write("board_width", 9)
    f.write("board_height", 6)
    f.write("square_size", 25.0)
    f.write("flags", 0)
    f.write("camera_matrix", K_CAM)
    f.write("distortion_coefficients", D_CAM)
    f.write("avg_reprojection_error", 0.2871)
    f.write("per_view_reprojection_errors", np.full((12, 1), 0.28, dtype=np.float32))
    f.write("extrinsic_parameters", np.zeros((12, 6)))
    f.release()


def opencv_tutorial():
    # doc/tutorials/calib3d/camera_calibration (older spelling) as XML
    f = fs("opencv_tutorial.xml")
    f.write("calibration_Time", "Mon Dec 21 17:00:00 2026")
    f.write("nrOfFrames", 25)
    f.write("image_Width", CAM_SIZE[0])
    f.write("image_Height", CAM_SIZE[1])
    f.write("board_Width", 9)
    f.write("board_Height", 6)
    f.write("square_Size", 50.0)
    f.write("FixAspectRatio", 1.0)
    f.write("Camera_Matrix", K_CAM)
    f.write("Distortion_Coefficients", D_CAM.T)
    f.write("Avg_Reprojection_Error", 0.2871)
    f.release()


def opencv_stereo():
    # samples/cpp/stereo_calib.cpp intrinsics.yml + extrinsics.yml in one file
    f = fs("opencv_stereo.yml")
    f.write("M1", K_CAM)
    f.write("D1", D_CAM)
    f.write("M2", K_PROJ)
    f.write("D2", D_PROJ)
    f.write("R", R)
    f.write("T", T)
    f.write("R1", np.eye(3))
    f.write("R2", np.eye(3))
    f.write("P1", np.zeros((3, 4)))
    f.write("P2", np.zeros((3, 4)))
    f.write("Q", np.zeros((4, 4)))
    f.release()


def scan3d():
    # Moreno & Taubin scan3d-capture CalibrationData::save_calibration_yml
    f = fs("scan3d_calibration.yml")
    f.write("cam_K", K_CAM)
    f.write("cam_kc", D_CAM)
    f.write("proj_K", K_PROJ)
    f.write("proj_kc", D_PROJ)
    f.write("R", R)
    f.write("T", T)
    f.write("cam_error", 0.1923)
    f.write("proj_error", 0.3107)
    f.write("stereo_error", 0.2764)
    f.release()


def procam():
    f = fs("procam.yaml")
    f.write("cam_K", K_CAM)
    f.write("cam_kc", D_CAM)
    f.write("pro_K", K_PROJ)
    f.write("pro_kc", D_PROJ)
    f.write("cam_size", np.array(CAM_SIZE, dtype=np.int32).reshape(1, 2))
    f.write("pro_size", np.array(PROJ_SIZE, dtype=np.int32).reshape(1, 2))
    f.write("R", R)
    f.write("T", T)
    for k in ("cam_rvecs", "cam_tvecs", "pro_rvecs", "pro_tvecs"):
        f.startWriteStruct(k, cv2.FileNode_SEQ)
        f.endWriteStruct()
    f.release()


def kamino410():
    # kamino410/procam-calibration calibrate.py
    f = fs("kamino410_calibration_result.xml")
    f.write("img_shape", np.array([CAM_SIZE[1], CAM_SIZE[0]], dtype=np.float64))
    f.write("rms", 0.2764)
    f.write("cam_int", K_CAM)
    f.write("cam_dist", D_CAM)
    f.write("proj_int", K_PROJ)
    f.write("proj_dist", D_PROJ)
    f.write("roration", R)
    f.write("translation", T)
    f.release()


def mcol(v):
    return "[ " + " ; ".join(f"{x:.15f}" for x in np.ravel(v)) + " ]"


def bouguet_camera(lines, K, D, suffix):
    lines += [
        "%-- Focal length:", f"fc{suffix} = {mcol([K[0, 0], K[1, 1]])};", "",
        "%-- Principal point:", f"cc{suffix} = {mcol([K[0, 2], K[1, 2]])};", "",
        "%-- Skew coefficient:", f"alpha_c{suffix} = {K[0, 1] / K[0, 0]:.15f};", "",
        "%-- Distortion coefficients:", f"kc{suffix} = {mcol(D)};", "",
        "%-- Focal length uncertainty:", f"fc{suffix}_error = {mcol([1.5, 1.6])};", "",
    ]


def bouguet():
    # Calib_Results.m as saved by saving_calib.m
    lines = ["% Intrinsic and Extrinsic Camera Parameters", "%",
             "% This script file can be directly excecuted under Matlab to recover the camera intrinsic and extrinsic parameters.",
             "", ""]
    bouguet_camera(lines, K_CAM, D_CAM, "")
    lines += ["%-- Image size:", f"nx = {CAM_SIZE[0]};", f"ny = {CAM_SIZE[1]};", "", "",
              "n_ima = 2;\t\t\t\t\t\t% Number of calibration images",
              "est_fc = [ 1 ; 1 ];\t\t\t\t\t% Estimation indicator of the two focal variables",
              "KK = [fc(1) alpha_c*fc(1) cc(1);0 fc(2) cc(2) ; 0 0 1];", "",
              "%-- Image #1:",
              "omc_1 = [ 2.036578e+000 ; 3.580816e-003 ; -5.042894e-003 ];",
              "Tc_1  = [ -1.492369e+002 ; 1.808440e+002 ; 1.603248e+003 ];", ""]
    with open(os.path.join(OUT, "Calib_Results.m"), "w") as f:
        f.write("\n".join(lines) + "\n")
    # Calib_Results_stereo.m as saved by calib_stereo.m (left = camera, right = projector)
    om, _ = cv2.Rodrigues(R)
    lines = ["% Intrinsic and Extrinsic Camera Parameters", "%",
             "% This script file can be directly executed under Matlab to recover the camera intrinsic and extrinsic parameters.",
             "", "", "%-- Intrinsic parameters of left camera:", ""]
    bouguet_camera(lines, K_CAM, D_CAM, "_left")
    lines += ["%-- Intrinsic parameters of right camera:", ""]
    bouguet_camera(lines, K_PROJ, D_PROJ, "_right")
    lines += ["%-- Extrinsic parameters (position of right camera wrt left camera):", "",
              "%-- Rotation vector:", f"om = {mcol(om)};", "",
              "%-- Translation vector:", f"T = {mcol(T)};", "",
              "%-- Image size:", f"nx = {CAM_SIZE[0]};", f"ny = {CAM_SIZE[1]};", ""]
    with open(os.path.join(OUT, "Calib_Results_stereo.m"), "w") as f:
        f.write("\n".join(lines) + "\n")


def main():
    os.makedirs(OUT, exist_ok=True)
    for make in (opencv_calibration_sample, opencv_tutorial, opencv_stereo, scan3d, procam,
                 kamino410, bouguet):
        make()
    expected = {
        "camera_size": CAM_SIZE, "projector_size": PROJ_SIZE,
        "camera_matrix": K_CAM.ravel().tolist(), "camera_distortion": D_CAM.ravel().tolist(),
        "projector_matrix": K_PROJ.ravel().tolist(),
        "projector_distortion": D_PROJ.ravel().tolist(),
        "rotation": R.ravel().tolist(), "translation": T.ravel().tolist(),
    }
    with open(os.path.join(OUT, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1)
        f.write("\n")
    print(f"wrote fixtures to {OUT} (OpenCV {cv2.__version__})")


if __name__ == "__main__":
    main()
