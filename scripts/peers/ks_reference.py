#!/usr/bin/env python3
"""scipy.stats.ks_2samp on sample pairs: reads JSON [[a, b], ...] on stdin, prints
[[D, P], ...] (two-sided, method="exact") as JSON."""
import json
import sys

from scipy.stats import ks_2samp

pairs = json.load(sys.stdin)
print(json.dumps([[float(r.statistic), float(r.pvalue)]
                  for r in (ks_2samp(a, b, method="exact") for a, b in pairs)]))
