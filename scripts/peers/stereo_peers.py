#!/usr/bin/env python3
"""Run the peers (OpenCV StereoBM, StereoSGBM) on a rectified stereo pair.

Prints one JSON line per peer: median run time over --runs runs (after one
warm-up) in the same process, and, when a ground-truth disparity is given,
the share of pixels with |d - d_gt| > 1 and > 2 px ("bad-1", "bad-2") over
all ground-truth pixels (an invalid output pixel counts as bad), the density
(share of ground-truth pixels with a valid output), and bad-2 and the mean
absolute error over the valid output pixels only ("bad2_valid", "mae_valid").
Import score() and read_gt() from here to score phyllo's output the same way.

Needs: python3 -m pip install opencv-python-headless numpy
Example:
  stereo_peers.py data/middlebury2014_Q_Jadeplant/im0.png \
      data/middlebury2014_Q_Jadeplant/im1.png --min-disp 0 --num-disp 160 \
      --gt data/middlebury2014_Q_Jadeplant/disp0GT.pfm
"""
import argparse, json, sys, time
import numpy as np
import cv2


def read_pfm(path):
    with open(path, "rb") as f:
        kind = f.readline().strip()
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        data = np.fromfile(f, "<f4" if scale < 0 else ">f4")
    chans = 3 if kind == b"PF" else 1
    return np.flipud(data.reshape(h, w, chans)[..., 0] if chans == 3 else data.reshape(h, w))


def read_gt(path, scale):
    if path.endswith(".pfm"):
        d = read_pfm(path).astype(np.float64)
        d[~np.isfinite(d)] = np.nan
        return d
    d = cv2.imread(path, cv2.IMREAD_UNCHANGED).astype(np.float64)
    if d.ndim == 3:
        d = d[..., 0]
    d[d == 0] = np.nan
    return d / scale


def score(d, gt):
    known = np.isfinite(gt)
    valid = np.isfinite(d) & known
    err = np.abs(np.where(valid, d, 0) - np.nan_to_num(gt))
    bad1 = (~valid | (err > 1)) & known
    bad2 = (~valid | (err > 2)) & known
    e = err[valid]
    return dict(bad1=float(bad1.sum() / known.sum()), bad2=float(bad2.sum() / known.sum()),
                density=float(valid.sum() / known.sum()),
                bad2_valid=float((e > 2).mean()) if e.size else None,
                mae_valid=float(e.mean()) if e.size else None)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("left"); p.add_argument("right")
    p.add_argument("--min-disp", type=int, default=0)
    p.add_argument("--num-disp", type=int, default=64, help="rounded up to a multiple of 16")
    p.add_argument("--block", type=int, default=15, help="StereoBM block size (odd)")
    p.add_argument("--sgbm-block", type=int, default=5)
    p.add_argument("--gt", help="ground-truth disparity (PFM, or PNG/PGM scaled by --gt-scale; 0 = unknown)")
    p.add_argument("--gt-scale", type=float, default=1.0)
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--threads", type=int, default=0, help="cv2.setNumThreads; 0 = OpenCV default")
    a = p.parse_args()
    if a.threads:
        cv2.setNumThreads(a.threads)
    L = cv2.imread(a.left, cv2.IMREAD_GRAYSCALE); R = cv2.imread(a.right, cv2.IMREAD_GRAYSCALE)
    if L is None or R is None:
        sys.exit("cannot read input images")
    nd = ((a.num_disp + 15) // 16) * 16
    gt = read_gt(a.gt, a.gt_scale) if a.gt else None
    peers = {
        "opencv-stereobm": cv2.StereoBM_create(numDisparities=nd, blockSize=a.block),
        "opencv-stereosgbm": cv2.StereoSGBM_create(minDisparity=a.min_disp, numDisparities=nd,
            blockSize=a.sgbm_block, P1=8 * a.sgbm_block ** 2, P2=32 * a.sgbm_block ** 2,
            disp12MaxDiff=1, uniquenessRatio=10, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY),
    }
    peers["opencv-stereobm"].setMinDisparity(a.min_disp)
    for name, m in peers.items():
        m.compute(L, R)
        times = []
        for _ in range(a.runs):
            t = time.perf_counter(); out = m.compute(L, R); times.append(time.perf_counter() - t)
        d = out.astype(np.float64) / 16.0
        d[out < (a.min_disp * 16)] = np.nan
        row = dict(peer=name, cv2=cv2.__version__, threads=cv2.getNumThreads(),
                   width=L.shape[1], height=L.shape[0], num_disp=nd,
                   median_ms=round(1000 * float(np.median(times)), 2))
        if gt is not None:
            row.update(score(d, gt))
        print(json.dumps(row))


if __name__ == "__main__":
    main()
