#!/usr/bin/env python3
"""OpenCV's fisheye calibration (cv2.fisheye.calibrate) of given chessboard corners, for phyllo's tests.

Usage: opencv_fisheye.py IN.json OUT.json
IN:  {"cols": C, "rows": R, "square_mm": s, "width": W, "height": H,
      "views": [[[x, y], ...], ...]}   (corners in the board's row-major order)
OUT: {"K": 3x3, "D": [k1, k2, k3, k4], "rms": px, "view_rms": [px, ...]}

Flags: CALIB_RECOMPUTE_EXTRINSIC | CALIB_FIX_SKEW, 200 iterations to 1e-12, OpenCV's own start
(the equidistant model with f = max(W, H) / pi at the image centre). The RMS is recomputed
from the reprojection, over points, as phyllo reports it.
"""
import json
import math
import sys

import cv2
import numpy as np

spec = json.load(open(sys.argv[1]))
cols, rows, square = spec["cols"], spec["rows"], spec["square_mm"]
obj = np.zeros((1, rows * cols, 3), np.float64)
obj[0, :, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
img = [np.asarray(v, np.float64).reshape(1, -1, 2) for v in spec["views"]]
flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
term = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
K, D = np.zeros((3, 3)), np.zeros((4, 1))
rms, K, D, rvecs, tvecs = cv2.fisheye.calibrate(
    [obj] * len(img), img, (spec["width"], spec["height"]), K, D, flags=flags, criteria=term)
sq, n, view_rms = 0.0, 0, []
for r, t, pts in zip(rvecs, tvecs, img):
    proj, _ = cv2.fisheye.projectPoints(obj, r, t, K, D)
    e = ((proj - pts) ** 2).sum()
    sq += e
    n += pts.shape[1]
    view_rms.append(math.sqrt(e / pts.shape[1]))
json.dump({
    "K": K.tolist(),
    "D": D.ravel().tolist(),
    "rms": math.sqrt(sq / n),
    "opencv_rms": rms,
    "view_rms": view_rms,
}, open(sys.argv[2], "w"))
