"""Leaf discs from Python: one pair in memory, and a campaign on files, against the `phyllo`
command and the drawn truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

import phyllo

F_PX, B_MM, D_PX = 1750.0, 20.0, 304
PROFILE = dict(
    focal_px=F_PX,
    principal_point_px=[319.5, 239.5],
    scan_line_angle_deg=0.0,
    disparities=[260, 340],
    rgr_running_mean_h=0.0,
    segmentation={"min_area_px": 500},
)
PROFILE_TOML = """focal_px = 1750.0
principal_point_px = [319.5, 239.5]
scan_line_angle_deg = 0.0
disparities = [260, 340]
rgr_running_mean_h = 0.0
[segmentation]
min_area_px = 500
"""


def drawn_pair(seed: int, r_px: float, cx: int = 420, cy: int = 240, w: int = 640, h: int = 480):
    """A flat, textured disc parallel to the image at Z = f·b/d (disparity D_PX) on dark
    water, seen from the stage's two positions: the scene moves left by D_PX."""
    rng = np.random.default_rng(seed)
    tex = rng.random((h // 4 + 2, (w + D_PX) // 4 + 2))
    ys, xs = np.arange(h) / 4.0, np.arange(w + D_PX) / 4.0
    y0, x0 = ys.astype(int), xs.astype(int)
    fy, fx = (ys - y0)[:, None], (xs - x0)[None, :]
    t = (tex[y0][:, x0] * (1 - fy) * (1 - fx) + tex[y0 + 1][:, x0] * fy * (1 - fx)
         + tex[y0][:, x0 + 1] * (1 - fy) * fx + tex[y0 + 1][:, x0 + 1] * fy * fx)
    yy, xx = np.mgrid[0:h, 0:w + D_PX]
    disc = (xx - cx) ** 2 + (yy - cy) ** 2 <= r_px * r_px
    scene = np.where(disc, 140 + 100 * t, 30 + 5 * t).astype(np.uint8)
    return scene[:, :w].copy(), scene[:, D_PX:D_PX + w].copy(), int(disc[:, :w].sum())


def test_one_pair_in_memory():
    first, second, px = drawn_pair(1, 55.0)
    m = phyllo.measure_disc_pair(first, second, **PROFILE)
    assert m["invalid"] is None
    d = m["discs"]
    assert d["status"] == ["VALID"] and d["a2d_px"] == [px]
    z = F_PX * B_MM / D_PX
    assert d["mean_z_mm"][0] == pytest.approx(z, rel=1e-4)
    truth = px * (z / F_PX) ** 2  # the drawn disc's pixels at its depth
    assert d["a3d_mm2"][0] == pytest.approx(truth, rel=0.002)
    assert d["centroid_x_px"][0] == pytest.approx(420, abs=0.05)
    # An empty pair is not an error: it is INVALID, and says why.
    empty = np.full_like(first, 30)
    assert "no disc" in phyllo.measure_disc_pair(empty, empty, **PROFILE)["invalid"]
    with pytest.raises(phyllo.ConfigError, match="segmentation.min_aera_px"):
        phyllo.measure_disc_pair(first, second, segmentation={"min_aera_px": 5})


def test_campaign_equals_the_command(tmp_path, cli):
    layout = ["plate,well,treatment,genotype,leaf,position,replicate"]
    captures = ["capture,time_h,plate,well,first,second"]
    pairs = {}
    for w, (treatment, r0, rate) in enumerate([("control", 50.0, 0.05), ("drought", 52.0, 0.0)]):
        layout.append(f"P1,A{w},{treatment},Col-0,3,middle,leaf{w}")
        for k, t in enumerate([0.0, 2.0, 4.0]):
            first, second, _ = drawn_pair(10 + w, r0 * math.exp(rate * t / 2))
            a, b = tmp_path / f"w{w}_t{k}_1.png", tmp_path / f"w{w}_t{k}_2.png"
            phyllo.write_image(a, first)
            phyllo.write_image(b, second)
            captures.append(f"c{k},{t},P1,A{w},{a.name},{b.name}")
            pairs[(f"c{k}", f"A{w}")] = (first, second)
    (tmp_path / "layout.csv").write_text("\n".join(layout) + "\n")
    (tmp_path / "captures.csv").write_text("\n".join(captures) + "\n")
    (tmp_path / "discs.toml").write_text(PROFILE_TOML)
    cli("discs", tmp_path / "captures.csv", "--layout", tmp_path / "layout.csv",
        "--config", tmp_path / "discs.toml", "-o", tmp_path / "cli", "--rgr-window", "0:4")
    py = phyllo.discs(tmp_path / "captures.csv", tmp_path / "layout.csv", config=PROFILE,
                      out=tmp_path / "py", rgr_windows=[(0, 4)])
    cli_files = sorted(p.name for p in (tmp_path / "cli").iterdir() if p.suffix == ".csv")
    assert "observations.csv" in cli_files and len(cli_files) >= 3, cli_files
    for name in cli_files:
        assert (tmp_path / "cli" / name).read_bytes() == (tmp_path / "py" / name).read_bytes(), name
    obs = py.tables["observations"]
    assert len(obs["a3d_mm2"]) == 6 and set(obs["status"]) == {"VALID"}
    # Each row is what measure_disc_pair gives for its pair, at the table's 4 decimals.
    for i in range(6):
        first, second = pairs[(obs["capture"][i], obs["well"][i])]
        m = phyllo.measure_disc_pair(first, second, **PROFILE)["discs"]
        assert round(m["a3d_mm2"][0], 4) == obs["a3d_mm2"][i]
    # The control's area grows at 5 %/h (its radius by e^(0.025 t)); the drought discs do not.
    rgr = py.tables["growth"]
    by_well = {}
    for plant, v in zip(rgr["plant_id"], rgr["rgr_a3d_percent_per_h"]):
        by_well.setdefault(plant.split(":")[1], []).append(v)
    assert np.nanmean(by_well["A0"]) == pytest.approx(5.0, abs=0.5)
    assert abs(np.nanmean(by_well["A1"])) < 0.5
