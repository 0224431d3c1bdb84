"""Times phyllo.disparity from Python on a pair already loaded (as `phyllo bench stereo`
does): DATA_DIR RUNS → one JSON line with the median and minimum in ms after a warm-up."""

import json
import statistics
import sys
import time
from pathlib import Path

import phyllo

data, runs = Path(sys.argv[1]), int(sys.argv[2])
left = phyllo.gray(phyllo.read_image(data / "im0.png"))
right = phyllo.gray(phyllo.read_image(data / "im1.png"))
phyllo.disparity(left, right, disparities=(0, 160))
times = []
for _ in range(runs):
    t0 = time.perf_counter()
    phyllo.disparity(left, right, disparities=(0, 160))
    times.append(1000 * (time.perf_counter() - t0))
print(json.dumps({"median_ms": statistics.median(times), "min_ms": min(times), "runs": runs}))
