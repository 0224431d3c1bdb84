"""OpenCV's Farnebäck dense flow as the peer of `phyllo bench flow`.

Usage: farneback_flow.py RUNS STEP_MM FOCAL_PX TRUTH_DEPTH.pfm FRAME... [--phyllo DEPTH.pfm]

Flow from the central frame to the next one (what a user of OpenCV would compute for a
stage sequence), depth Z = -f*V/u_x, timed over RUNS runs after one warm-up. Prints one JSON
line: median time, pixel-frames per second, and the median signed and absolute relative depth
error over pixels with a finite true depth (and, with --phyllo, the same statistics of
phyllo's depth map over its valid pixels).
"""
import json
import sys
import time

import cv2
import numpy as np


def read_pfm(path):
    with open(path, "rb") as f:
        kind = f.readline().strip()
        if kind != b"Pf":
            raise ValueError(f"{path}: only gray PFM (Pf) is read here")
        w, h = (int(v) for v in f.readline().split())
        scale = float(f.readline().strip())
        dtype = "<f4" if scale < 0 else ">f4"
        data = np.frombuffer(f.read(w * h * 4), dtype=dtype).reshape(h, w)
    return np.flipud(data).astype(np.float64)


def errors(depth, truth):
    ok = np.isfinite(depth) & np.isfinite(truth) & (truth > 0)
    rel = (depth[ok] - truth[ok]) / truth[ok]
    if rel.size == 0:
        return None
    return {
        "median_signed_pct": float(100 * np.median(rel)),
        "median_abs_pct": float(100 * np.median(np.abs(rel))),
        "share_within_1pct": float(np.mean(np.abs(rel) < 0.01)),
        "pixels": int(rel.size),
    }


def main():
    args = sys.argv[1:]
    phyllo = None
    if "--phyllo" in args:
        i = args.index("--phyllo")
        phyllo = args[i + 1]
        del args[i : i + 2]
    runs, step, focal, truth_path = int(args[0]), float(args[1]), float(args[2]), args[3]
    frames = [cv2.imread(p, cv2.IMREAD_GRAYSCALE) for p in args[4:]]
    c = len(frames) // 2
    a, b = frames[c], frames[c + 1]

    def flow():
        return cv2.calcOpticalFlowFarneback(a, b, None, 0.5, 3, 15, 3, 5, 1.2, 0)

    flow()
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        f = flow()
        times.append(1e3 * (time.perf_counter() - t))
    times.sort()
    ux = f[..., 0].astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = -focal * step / ux
    depth[~(depth > 0)] = np.nan
    truth = read_pfm(truth_path)
    out = {
        "tool": "opencv-farneback",
        "opencv": cv2.__version__,
        "threads": cv2.getNumThreads(),
        "width": a.shape[1],
        "height": a.shape[0],
        "frames_used": 2,
        "median_ms": times[len(times) // 2],
        "pixel_frames_per_s": a.size * 2 / (times[len(times) // 2] / 1e3),
        "depth_error": errors(depth, truth),
    }
    if phyllo:
        out["phyllo_depth_error"] = errors(read_pfm(phyllo), truth)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
