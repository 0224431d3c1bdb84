#!/usr/bin/env python3
"""Scores a disparity map (PFM, NaN = invalid) with score() of scripts/peers/stereo_peers.py.

Usage: stereo_score.py STEREO_PEERS_DIR DISPARITY.pfm GROUND_TRUTH [GT_SCALE]
Prints one JSON object: bad1, bad2, density, bad2_valid, mae_valid.
"""
import json
import sys

sys.path.insert(0, sys.argv[1])
from stereo_peers import read_gt, read_pfm, score  # noqa: E402

import numpy as np  # noqa: E402

d = read_pfm(sys.argv[2]).astype(np.float64)
gt = read_gt(sys.argv[3], float(sys.argv[4]) if len(sys.argv) > 4 else 1.0)
print(json.dumps(score(d, gt)))
