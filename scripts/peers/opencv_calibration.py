#!/usr/bin/env python3
"""OpenCV's chessboard corners and calibration of one image set, as JSON, for phyllo's tests.

Usage: opencv_calibration.py COLSxROWS GLOB OUT.json
Writes {"corners": {file name: [[x, y], ...]}, "K": 3x3, "dist": [k1 k2 p1 p2 k3], "rms": px}
with OpenCV's findChessboardCorners + cornerSubPix (11x11) + calibrateCamera, the settings
of scripts/peers/calib_peers.py.
"""
import glob
import json
import os
import sys

import cv2
import numpy as np

cols, rows = map(int, sys.argv[1].lower().split("x"))
paths = sorted(glob.glob(sys.argv[2]))
term = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
board = np.zeros((rows * cols, 3), np.float32)
board[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2)
found, names, size = [], [], None
for path in paths:
    gray = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    size = gray.shape[::-1]
    ok, pts = cv2.findChessboardCorners(
        gray, (cols, rows), cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if ok:
        found.append(cv2.cornerSubPix(gray, pts, (11, 11), (-1, -1), term))
        names.append(os.path.basename(path))
rms, K, dist, _, _ = cv2.calibrateCamera([board] * len(found), found, size, None, None)
json.dump({
    "corners": {n: p.reshape(-1, 2).tolist() for n, p in zip(names, found)},
    "K": K.tolist(),
    "dist": dist.ravel().tolist(),
    "rms": rms,
}, open(sys.argv[3], "w"))
