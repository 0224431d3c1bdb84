#!/usr/bin/env python3
"""Writes the fixtures of phyllo-light's reference tests: what pvlib, scipy and statsmodels
say on seeded random inputs. These peers are not in the CI venv (requirements.txt); the
fixtures are committed. To remake them (from the repository root):

    python3 -m venv /tmp/lv && /tmp/lv/bin/pip install pvlib scipy statsmodels pandas
    /tmp/lv/bin/python scripts/peers/light_fixtures.py crates/phyllo-light/tests/data

Files:
  sun_pvlib.csv    1,000 random sites and times (1950-2050) with pvlib's NREL SPA
                   (method nrel_numpy) apparent zenith and azimuth, and the delta T given.
  fits_scipy.json  light-response curves (eq. 1 and the Hill function, eq. 2) with noise,
                   their scipy curve_fit parameters and standard errors; the Wald tests of
                   each parameter between two groups (statsmodels); a fit from a bad start
                   that scipy cannot finish.
  anova_statsmodels.json  randomised complete blocks (treatment fixed, block random): the
                   treatment F and p of statsmodels' anova_lm on y ~ C(treatment) + C(block).
  erbs_pvlib.csv   global irradiance split into direct and diffuse by pvlib's Erbs model.
"""
import datetime
import json
import sys
import warnings
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pvlib
import scipy
import statsmodels
import statsmodels.formula.api as smf
from scipy.optimize import curve_fit
from statsmodels.base.model import LikelihoodModelResults
from statsmodels.stats.anova import anova_lm

out = sys.argv[1]
rng = np.random.default_rng(20261218)

# --- Sun position -------------------------------------------------------------------------
rows = []
for i in range(1000):
    # Uniform seconds between 1950-01-01 and 2050-12-31 UTC.
    t0 = pd.Timestamp("1950-01-01T00:00:00Z").value // 10**9
    t1 = pd.Timestamp("2050-12-31T23:59:59Z").value // 10**9
    unix = int(rng.integers(t0, t1))
    lat = float(rng.uniform(-89.0, 89.0))
    lon = float(rng.uniform(-180.0, 180.0))
    elev = float(rng.uniform(-100.0, 4500.0))
    pressure_hpa = float(rng.uniform(550.0, 1050.0))
    temperature_c = float(rng.uniform(-30.0, 45.0))
    # The time is written in a random zone (whole and half hours), as a user's table would.
    offset_min = int(rng.integers(-24, 29)) * 30
    utc = pd.Timestamp(unix, unit="s", tz="UTC")
    local = utc.tz_convert(datetime.timezone(datetime.timedelta(minutes=offset_min)))
    delta_t = float(pvlib.spa.calculate_deltat(utc.year, utc.month))
    sp = pvlib.solarposition.get_solarposition(
        pd.DatetimeIndex([utc]), lat, lon, altitude=elev, pressure=pressure_hpa * 100.0,
        method="nrel_numpy", temperature=temperature_c, delta_t=delta_t)
    rows.append({
        "time": local.isoformat(),
        "latitude_deg": repr(lat), "longitude_deg": repr(lon), "elevation_m": repr(elev),
        "pressure_hpa": repr(pressure_hpa), "temperature_c": repr(temperature_c),
        "delta_t_s": repr(delta_t),
        "apparent_zenith_deg": repr(float(sp["apparent_zenith"].iloc[0])),
        "zenith_deg": repr(float(sp["zenith"].iloc[0])),
        "azimuth_deg": repr(float(sp["azimuth"].iloc[0])),
    })
pd.DataFrame(rows).to_csv(f"{out}/sun_pvlib.csv", index=False)

# --- Light-response fits ------------------------------------------------------------------
def etr(x, etr_max, b):
    return etr_max * (1.0 - np.exp(-b * x))

def hill(x, npq_min, npq_increase, c, d):
    return npq_min + npq_increase * x**c / (d**c + x**c)

TOL = dict(ftol=1e-14, xtol=1e-14, gtol=1e-14, maxfev=100000)

def fit(f, x, y, p0):
    p, cov = curve_fit(f, x, y, p0=p0, **TOL)
    return [float(v) for v in p], [float(v) for v in np.sqrt(np.diag(cov))], cov

def wald(pa, cova, pb, covb):
    """Per parameter: W = (a - b)^2 / (var a + var b), chi-square with 1 df, by statsmodels
    on the stacked estimates of the two independent fits."""
    k = len(pa)
    params = np.concatenate([pa, pb])
    cov = np.zeros((2 * k, 2 * k))
    cov[:k, :k] = cova
    cov[k:, k:] = covb
    # statsmodels' Wald machinery on the stacked estimates; the results object only needs the
    # parameter names from its model.
    names = [f"a{j}" for j in range(k)] + [f"b{j}" for j in range(k)]
    model = SimpleNamespace(data=SimpleNamespace(cov_names=names, param_names=names),
                            exog_names=names)
    res = LikelihoodModelResults(model, params, normalized_cov_params=cov, scale=1.0)
    tests = []
    for j in range(k):
        r = np.zeros((1, 2 * k))
        r[0, j], r[0, k + j] = 1.0, -1.0
        w = res.wald_test(r, use_f=False, scalar=True)
        tests.append({"statistic": float(w.statistic), "p": float(w.pvalue)})
    return tests

cases = []
for case in range(6):
    n = int(rng.integers(25, 80))
    x = np.sort(rng.uniform(20.0, 2000.0, n))
    groups = []
    for g, (etr_max, b) in enumerate([(247.8, 0.0021), (278.6, 0.0019)]):
        y = etr(x, etr_max * (1 + 0.05 * case), b) + rng.normal(0.0, 6.0 + 2.0 * case, n)
        p, se, cov = fit(etr, x, y, [max(y), 1.0 / np.median(x)])
        groups.append({"ppfd": list(map(float, x)), "etr": list(map(float, y)),
                       "params": p, "se": se, "cov": cov})
    npq = []
    for g, pars in enumerate([(0.8, 2.0, 3.0, 1100.0), (0.85, 2.4, 2.6, 1000.0)]):
        y = hill(x, *pars) + rng.normal(0.0, 0.06 + 0.02 * case, n)
        p, se, cov = fit(hill, x, y, [min(y), max(y) - min(y), 2.0, float(np.median(x))])
        npq.append({"npq": list(map(float, y)), "params": p, "se": se, "cov": cov})
    cases.append({
        "etr": [{k: v for k, v in g.items() if k != "cov"} for g in groups],
        "etr_wald": wald(groups[0]["params"], groups[0]["cov"], groups[1]["params"], groups[1]["cov"]),
        "npq": [{k: v for k, v in g.items() if k != "cov"} for g in npq],
        "npq_wald": wald(npq[0]["params"], npq[0]["cov"], npq[1]["params"], npq[1]["cov"]),
    })

# A Hill fit from a start where the curve is flat over the data (d far beyond it, c huge):
# scipy stops without a usable answer.
x = np.linspace(50.0, 2000.0, 30)
y = hill(x, 0.8, 2.0, 3.0, 1100.0) + rng.normal(0.0, 0.05, 30)
bad_start = [0.0, 1.0, 60.0, 1.0e7]
with warnings.catch_warnings(), np.errstate(all="ignore"):
    warnings.simplefilter("error", scipy.optimize.OptimizeWarning)
    try:
        p, cov = curve_fit(hill, x, y, p0=bad_start, maxfev=2000)
        scipy_outcome = "no usable covariance" if not np.all(np.isfinite(cov)) else "converged"
    except Exception as e:  # RuntimeError or OptimizeWarning
        scipy_outcome = f"{type(e).__name__}: {e}"
bad = {"ppfd": list(map(float, x)), "npq": list(map(float, y)), "start": bad_start,
       "scipy": scipy_outcome}

json.dump({"scipy": scipy.__version__, "statsmodels": statsmodels.__version__,
           "cases": cases, "bad_start": bad}, open(f"{out}/fits_scipy.json", "w"), indent=1)

# --- Block ANOVA --------------------------------------------------------------------------
anova_cases = []
for case in range(5):
    t = 2 + case % 2
    b = 3 + case % 3
    block_effect = rng.normal(0.0, 10.0, b)
    cells = []
    for i in range(t):
        for j in range(b):
            cells.append({"treatment": f"T{i}", "block": f"B{j}",
                          "y": float(250.0 + 12.0 * i * (case % 3) + block_effect[j] + rng.normal(0, 8.0))})
    df = pd.DataFrame(cells)
    model = smf.ols("y ~ C(treatment) + C(block)", data=df).fit()
    table = anova_lm(model, typ=2)
    anova_cases.append({
        "cells": cells,
        "f": float(table.loc["C(treatment)", "F"]),
        "p": float(table.loc["C(treatment)", "PR(>F)"]),
        "df_treatment": float(table.loc["C(treatment)", "df"]),
        "df_error": float(table.loc["Residual", "df"]),
    })
json.dump({"statsmodels": statsmodels.__version__, "cases": anova_cases},
          open(f"{out}/anova_statsmodels.json", "w"), indent=1)

# --- Erbs ---------------------------------------------------------------------------------
erbs_rows = []
for i in range(300):
    doy = int(rng.integers(1, 366))
    zenith = float(rng.uniform(0.0, 95.0))
    ghi = float(rng.uniform(0.0, 1100.0) * max(np.cos(np.radians(zenith)), 0.0))
    r = pvlib.irradiance.erbs(np.array([ghi]), np.array([zenith]), doy)
    erbs_rows.append({"doy": doy, "zenith_deg": repr(zenith), "ghi_w_m2": repr(ghi),
                      "dni_w_m2": repr(float(r["dni"][0])), "dhi_w_m2": repr(float(r["dhi"][0])),
                      "kt": repr(float(r["kt"][0]))})
pd.DataFrame(erbs_rows).to_csv(f"{out}/erbs_pvlib.csv", index=False)
print("pvlib", pvlib.__version__, "scipy", scipy.__version__, "statsmodels", statsmodels.__version__,
      "bad start:", scipy_outcome)
