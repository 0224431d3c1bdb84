#!/usr/bin/env python3
"""scikit-image's felzenszwalb on an image: prints {"count": segments, "median_ms": time}.

Usage: felzenszwalb_reference.py IMAGE SCALE SIGMA MIN_SIZE [RUNS]
The image is read with OpenCV (BGR → RGB; gray stays gray).
"""
import json
import sys
import time

import cv2
import numpy as np
from skimage.segmentation import felzenszwalb

img = cv2.imread(sys.argv[1], cv2.IMREAD_UNCHANGED)
if img.ndim == 3:
    img = cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2RGB)
scale, sigma, min_size = float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
runs = int(sys.argv[5]) if len(sys.argv) > 5 else 1
times = []
for _ in range(runs):
    t = time.perf_counter()
    seg = felzenszwalb(img, scale=scale, sigma=sigma, min_size=min_size,
                       channel_axis=-1 if img.ndim == 3 else None)
    times.append(time.perf_counter() - t)
print(json.dumps({"count": int(seg.max()) + 1, "median_ms": 1000 * float(np.median(times)),
                  "shape": list(seg.shape)}))
