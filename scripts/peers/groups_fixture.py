#!/usr/bin/env python3
"""Writes the fixture of phyllo-analysis's group tests: seeded random groups (like leaf-disc
A3D by treatment: unequal sizes, means and spreads, one planted outlier) and what
scipy.stats says about them. Run from the repository root:

    target/peers-venv/bin/python scripts/peers/groups_fixture.py > crates/phyllo-analysis/tests/data/groups_scipy.json
"""
import json
import sys

import numpy as np
import scipy
from scipy import stats

rng = np.random.default_rng(20261214)
cases = []
for case in range(6):
    k = 2 + case % 3
    groups = []
    for g in range(k):
        n = int(rng.integers(4, 25))
        mu = 120.0 + 15.0 * g * (case % 2)
        sd = 8.0 + 6.0 * g
        groups.append(list(map(float, rng.normal(mu, sd, n))))
    groups[0].append(groups[0][0] + 60.0)  # an outlier for the ±2 SD rule
    f = stats.f_oneway(*groups)
    lev = stats.levene(*groups)
    pairs = []
    for a in range(k):
        for b in range(a + 1, k):
            t = stats.ttest_ind(groups[a], groups[b])
            pairs.append({"a": a, "b": b, "t": float(t.statistic), "p": float(t.pvalue)})
    # Holm's step-down adjustment by its definition.
    p = np.array([q["p"] for q in pairs])
    order = np.argsort(p, kind="stable")
    m = len(p)
    adj = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adj[i] = running
    for q, v in zip(pairs, adj):
        q["p_holm"] = float(v)
    # R's pairwise.t.test default (pool.sd = TRUE): the SD pooled over all groups, N - k df,
    # written out from its definition (R is not on the machine).
    n_all = sum(len(g) for g in groups)
    df_pooled = n_all - k
    s2 = sum((len(g) - 1) * np.var(g, ddof=1) for g in groups) / df_pooled
    pooled_pairs = []
    for a in range(k):
        for b in range(a + 1, k):
            se = np.sqrt(s2 * (1 / len(groups[a]) + 1 / len(groups[b])))
            tv = (np.mean(groups[a]) - np.mean(groups[b])) / se
            pooled_pairs.append({"a": a, "b": b, "t": float(tv), "df": float(df_pooled),
                                 "p": float(2 * stats.t.sf(abs(tv), df_pooled))})
    p = np.array([q["p"] for q in pooled_pairs])
    order = np.argsort(p, kind="stable")
    adj = np.empty(len(p))
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(p) - rank) * p[i]))
        adj[i] = running
    for q, v in zip(pooled_pairs, adj):
        q["p_holm"] = float(v)
    outliers = []
    cv = []
    for g in groups:
        x = np.array(g)
        med, sd = np.median(x), x.std(ddof=1)
        outliers.append([int(i) for i in np.nonzero(np.abs(x - med) > 2 * sd)[0]])
        cv.append(float(100 * sd / x.mean()))
    cases.append({
        "groups": groups,
        "anova": {"f": float(f.statistic), "p": float(f.pvalue)},
        "levene": {"w": float(lev.statistic), "p": float(lev.pvalue)},
        "pairs": pairs,
        "pooled_pairs": pooled_pairs,
        "outliers": outliers,
        "cv_percent": cv,
    })
json.dump({"scipy": scipy.__version__, "numpy": np.__version__, "cases": cases}, sys.stdout, indent=1)
print()
