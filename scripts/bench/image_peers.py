#!/usr/bin/env python3
"""The peers of phyllo-image's benchmarks (crates/phyllo-image/benches/kernels.rs).

Runs the same operations on the same input (1280x960 crop of Middlebury's Aloe left view,
gray, scaled to [0, 1]; mask = gray > 0.5) with OpenCV and scipy, and prints one JSON object:
{kernel: {peer: median seconds over --runs runs after one warm-up}}.

usage: image_peers.py DATA_DIR [--runs N]
"""
import argparse
import json
import time

import cv2
import numpy as np
from scipy import ndimage


def disc(r):
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    return (x * x + y * y <= r * r)


def timed(fn, runs):
    fn()
    t = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    return float(np.median(t))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("data_dir")
    p.add_argument("--runs", type=int, default=10)
    a = p.parse_args()
    gray = cv2.imread(f"{a.data_dir}/middlebury2006_full_Aloe_opencv/aloeL.jpg", cv2.IMREAD_GRAYSCALE)
    img = np.ascontiguousarray(gray[:960, :1280]).astype(np.float32) / 255.0
    mask = img > 0.5
    mask_u8 = mask.astype(np.uint8) * 255
    d5, d15, d25 = disc(5), disc(15), disc(25)
    k5 = d5.astype(np.uint8)
    k15 = d15.astype(np.uint8)
    mean15 = (d15 / d15.sum()).astype(np.float32)
    rot = cv2.getRotationMatrix2D(((1280 - 1) / 2, (960 - 1) / 2), -0.09, 1.0)
    slow = max(1, a.runs // 5)
    out = {
        "gaussian_sigma2": {
            "opencv": timed(lambda: cv2.GaussianBlur(img, (0, 0), 2.0, borderType=cv2.BORDER_REFLECT_101), a.runs),
            "scipy": timed(lambda: ndimage.gaussian_filter(img, 2.0, mode="mirror", truncate=4.0), a.runs),
        },
        "box_mean_17x7": {
            "opencv": timed(lambda: cv2.boxFilter(img, -1, (17, 7), normalize=True), a.runs),
        },
        "mean_disc_r15": {
            "opencv": timed(lambda: cv2.filter2D(img, -1, mean15), a.runs),
            "scipy": timed(lambda: ndimage.convolve(img, mean15), slow),
        },
        "distance_transform": {
            "opencv": timed(lambda: cv2.distanceTransform(mask_u8, cv2.DIST_L2, cv2.DIST_MASK_PRECISE), a.runs),
            "scipy": timed(lambda: ndimage.distance_transform_edt(mask), a.runs),
        },
        "open_mask_disc_r5": {
            "opencv": timed(lambda: cv2.morphologyEx(mask_u8, cv2.MORPH_OPEN, k5), a.runs),
            "scipy": timed(lambda: ndimage.binary_opening(mask, d5), slow),
        },
        "open_mask_disc_r15": {
            "opencv": timed(lambda: cv2.morphologyEx(mask_u8, cv2.MORPH_OPEN, k15), a.runs),
        },
        "erode_u8_rect_11x11": {
            "opencv": timed(lambda: cv2.erode(mask_u8, np.ones((11, 11), np.uint8)), a.runs),
        },
        "erode_f32_disc_r5": {
            "opencv": timed(lambda: cv2.erode(img, k5), a.runs),
        },
        "rotate_minus_0.09deg": {
            "opencv": timed(lambda: cv2.warpAffine(img, rot, (1280, 960), flags=cv2.INTER_LINEAR,
                                                   borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan")), a.runs),
        },
        "median_disc_r25": {
            "scipy": timed(lambda: ndimage.median_filter(img, footprint=d25, mode="nearest"), 1),
        },
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
