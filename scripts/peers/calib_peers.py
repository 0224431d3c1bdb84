#!/usr/bin/env python3
"""Run OpenCV's chessboard detection and (stereo) calibration on an image set.

Prints one JSON object: detection count and time, intrinsics, distortion,
RMS reprojection error, and for a stereo set the rig's R, T and stereo RMS.
This is the reference a phyllo calibration is compared with on the same images.

Needs: python3 -m pip install opencv-python-headless numpy
Example (the OpenCV 9x6 stereo set, squares of unknown size: use 1.0):
  calib_peers.py --board 9x6 --square 1.0 \
      --left 'data/opencv_stereo_chessboard_9x6/left*.jpg' \
      --right 'data/opencv_stereo_chessboard_9x6/right*.jpg'
"""
import argparse, glob, json, time
import numpy as np
import cv2


def detect(paths, size):
    pts, ok_paths, shape = [], [], None
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
    t = time.perf_counter()
    for p in paths:
        g = cv2.imread(p, cv2.IMREAD_GRAYSCALE)
        shape = g.shape[::-1]
        found, c = cv2.findChessboardCorners(g, size, cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if found:
            c = cv2.cornerSubPix(g, c, (11, 11), (-1, -1), crit)
            pts.append(c); ok_paths.append(p)
    return pts, ok_paths, shape, time.perf_counter() - t


def main():
    a = argparse.ArgumentParser()
    a.add_argument("--board", default="9x6", help="inner corners, columns x rows")
    a.add_argument("--square", type=float, default=1.0, help="square size (sets the unit of T)")
    a.add_argument("--left", required=True, help="glob of (left) images")
    a.add_argument("--right", help="glob of right images (stereo)")
    o = a.parse_args()
    cols, rows = map(int, o.board.lower().split("x"))
    obj = np.zeros((rows * cols, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * o.square
    L = sorted(glob.glob(o.left))
    out = {"peer": "opencv", "cv2": cv2.__version__, "images": len(L)}
    pl, okl, shape, tl = detect(L, (cols, rows))
    out.update(detected_left=len(okl), detect_s=round(tl, 3))
    t = time.perf_counter()
    rms, K, D, _, _ = cv2.calibrateCamera([obj] * len(pl), pl, shape, None, None)
    out.update(calibrate_s=round(time.perf_counter() - t, 3), rms_left=rms,
               K_left=K.tolist(), dist_left=D.ravel().tolist())
    if o.right:
        R_ = sorted(glob.glob(o.right))
        pr, okr, _, tr = detect(R_, (cols, rows))
        out.update(detected_right=len(okr), detect_s=round(tl + tr, 3))
        rms_r, K2, D2, _, _ = cv2.calibrateCamera([obj] * len(pr), pr, shape, None, None)
        # stereo on the pairs where both views were found
        idx_l = {p.replace("left", "").replace("right", ""): i for i, p in enumerate(okl)}
        pairs = [(idx_l[p.replace("right", "").replace("left", "")], j) for j, p in enumerate(okr)
                 if p.replace("right", "").replace("left", "") in idx_l]
        sl = [pl[i] for i, _ in pairs]; sr = [pr[j] for _, j in pairs]
        t = time.perf_counter()
        srms, K1, D1, K2, D2, R, T, E, F = cv2.stereoCalibrate(
            [obj] * len(pairs), sl, sr, K, D, K2, D2, shape, flags=cv2.CALIB_FIX_INTRINSIC)
        out.update(rms_right=rms_r, K_right=K2.tolist(), dist_right=D2.ravel().tolist(),
                   pairs=len(pairs), stereo_rms=srms, R=R.tolist(), T=T.ravel().tolist(),
                   stereo_s=round(time.perf_counter() - t, 3))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
