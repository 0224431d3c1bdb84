"""Every workflow from Python gives what the `phyllo` command gives on the same inputs: the
same files, byte for byte, and the same numbers in memory."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

import phyllo

from conftest import DATA


def files_equal(a: Path, b: Path, names) -> None:
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def columns_equal(a, b) -> bool:
    """Two column dicts hold the same values, NaN equal to NaN."""
    def same(x, y):
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))
    return a.keys() == b.keys() and all(
        len(a[k]) == len(b[k]) and all(same(x, y) for x, y in zip(a[k], b[k])) for k in a
    )


def ground_normal(synth_dir: Path):
    """The ground's normal in the left camera's frame, from the scene's truth."""
    shots = json.loads((synth_dir / "synth.json").read_text())["shots"]
    ground = [o for o in shots[0]["objects"] if o["kind"] == "background"][0]
    return ground["normal_camera"]


def test_synth_render_equals_the_command(canopy, tmp_path):
    r = phyllo.synth.render("canopy", seed=3, samples=1)
    assert r.files == []  # rendered in a temporary folder, everything loaded
    for name in ["left", "right", "left_disparity", "left_depth", "left_labels"]:
        ext = ".pfm" if "depth" in name or "disparity" in name else ".png"
        want = phyllo.read_image(canopy / f"{name}{ext}")
        assert np.array_equal(r.arrays[name], want, equal_nan=True), name
    assert r.documents["objects"] == json.loads((canopy / "objects.json").read_text())
    assert columns_equal(r.tables["objects"], phyllo.read_csv(canopy / "objects.csv"))
    assert r.summary["seed"] == 3 and r.summary["source"] == "canopy"
    # A file left in the folder by an earlier run is not taken for a result.
    (tmp_path / "s").mkdir()
    stale = tmp_path / "s" / "stale.csv"
    stale.write_text("a,b\n1,2\n")
    os.utime(stale, (1_000_000_000, 1_000_000_000))
    kept = phyllo.synth.render("canopy", seed=3, samples=1, out=tmp_path / "s")
    assert "stale" not in kept.tables and stale not in kept.files
    assert (tmp_path / "s" / "left.png").read_bytes() == (canopy / "left.png").read_bytes()
    assert tmp_path / "s" / "synth.json" in kept.files


@pytest.fixture(scope="module")
def angles(canopy, tmp_path_factory, cli):
    """leaf-angles on the canopy by the command and from Python."""
    base = tmp_path_factory.mktemp("angles")
    n = ground_normal(canopy)
    cli(
        "leaf-angles", "--rig", canopy / "rig.toml", canopy / "left.png", canopy / "right.png",
        "--reference-normal", ",".join(f"{v}" for v in n), "--north", "1,0,0", "-o", base / "cli",
    )
    py = phyllo.leaf_angles(
        [(canopy / "left.png", canopy / "right.png")], canopy / "rig.toml",
        reference={"normal": n}, north={"vector": [1, 0, 0]}, out=base / "py",
    )
    return base, py


def test_leaf_angles_equal_the_command(angles):
    base, py = angles
    files_equal(base / "cli", base / "py", ["patches.csv"])
    patches = py.tables["patches"]
    cli_patches = phyllo.read_csv(base / "cli" / "patches.csv")
    assert columns_equal(patches, cli_patches)
    kept = [k for k in patches["kept"] if k in ("true", True)]
    assert len(kept) > 20
    # The area-weighted mean zenith of the summary is that of the kept patches in the table.
    z = np.array(patches["zenith_deg"], float)
    a = np.array(patches["area_mm2"], float)
    k = np.array([v in ("true", True) for v in patches["kept"]])
    mean = float((z[k] * a[k]).sum() / a[k].sum())
    want = json.loads((base / "cli" / "summary.json").read_text())["pairs"][0]
    got = py.documents["summary"]["pairs"][0]
    for key in ["mta_deg", "fwhm_deg", "kept", "patches", "disparities", "zenith_share_10deg",
                "azimuth_circular_mean_deg"]:
        assert got[key] == want[key], key
    assert mean == pytest.approx(got["mta_deg"], abs=0.05)


def test_leaf_angles_with_a_plant_mask(canopy, angles):
    base, full = angles
    n = ground_normal(canopy)
    left = phyllo.read_image(canopy / "left.png")
    mask = np.zeros(left.shape[:2], bool)
    mask[:, left.shape[1] // 2 :] = True  # a PlantCV-style mask: the right half is plant
    half = phyllo.leaf_angles(
        [(canopy / "left.png", canopy / "right.png")], canopy / "rig.toml",
        reference={"normal": n}, north={"vector": [1, 0, 0]}, mask=mask,
    )
    xs = np.array(half.tables["patches"]["u_px"], float)
    assert len(xs) > 0 and len(xs) < len(full.tables["patches"]["u_px"])
    assert (xs >= left.shape[1] // 2).all()


def test_analyze_equals_the_command(angles, cli, tmp_path):
    base, _ = angles
    cli("analyze", base / "cli" / "patches.csv", "-o", tmp_path / "cli")
    py = phyllo.analyze([base / "py" / "patches.csv"], out=tmp_path / "py")
    want = json.loads((tmp_path / "cli" / "summary.json").read_text())
    got = py.documents["summary"]
    for key in ["groups", "ks_tests", "resampling", "zenith_by_time", "window_h"]:
        assert got[key] == want[key], key
    assert got["groups"][0]["patches"] > 20
    files_equal(tmp_path / "cli", tmp_path / "py", ["zenith.svg", "azimuth.svg"])
    # A leaflet's orientation table, with capture times: its series and summary.
    left = py.documents["summary"]["tables"][0]
    patches_left = phyllo.read_csv(base / "py" / "patches.csv")["left"][0]
    orient = tmp_path / "leaflet.csv"
    orient.write_text("left,region,midvein_inclination_deg,roll_deg\n"
                      f"{patches_left},leaf-1,-52.5,3.0\n")
    times = tmp_path / "times.csv"
    times.write_text(f"left,hours\n{patches_left},1.5\n")
    cli("analyze", base / "cli" / "patches.csv", "--orientations", orient, "--times", times,
        "-o", tmp_path / "cli_o")
    o = phyllo.analyze([base / "py" / "patches.csv"], orientations=[orient], times=times,
                       out=tmp_path / "py_o")
    assert o.summary["orientations"][0]["midvein_inclination_mean_deg"] == -52.5
    assert o.tables["orientation_series"]["hours"] == [1.5]
    assert left.endswith("patches.csv")
    files_equal(tmp_path / "cli_o", tmp_path / "py_o", ["orientation_series.csv", "series.csv"])


def test_flow_depth_equals_the_command(cli, tmp_path):
    sb = tmp_path / "sb"
    cli("synth", "--preset", "small-baseline", "--step-mm", 0.2, "--samples", 2, "-o", sb)
    frames = [sb / f"frame_00{i}.png" for i in range(5)]
    cli("flow-depth", *frames, "--rig", sb / "camera.toml", "--step-mm", 0.2, "-o", tmp_path / "cli.pfm",
        "--confidence", tmp_path / "cli_sd.pfm")
    py = phyllo.flow_depth(frames, rig=sb / "camera.toml", step_mm=0.2)
    depth = phyllo.read_image(tmp_path / "cli.pfm")
    assert np.array_equal(py.arrays["depth"], depth, equal_nan=True)
    assert np.array_equal(py.arrays["confidence"], phyllo.read_image(tmp_path / "cli_sd.pfm"), equal_nan=True)
    truth = phyllo.read_image(sb / "frame_002_depth.pfm")
    ok = np.isfinite(depth) & np.isfinite(truth)
    assert ok.mean() > 0.3
    assert abs(np.median(depth[ok] / truth[ok] - 1)) < 0.005


def test_calibrate_equals_the_command(cli, tmp_path):
    d = DATA / "opencv_stereo_chessboard_9x6"
    lefts = sorted(d.glob("left*.jpg"))
    rights = sorted(d.glob("right*.jpg"))
    cli("calibrate", "--board", "9x6", "--square-mm", 25, "--left", d / "left*.jpg",
        "--right", d / "right*.jpg", "-o", tmp_path / "cli.toml")
    py = phyllo.calibrate(lefts, rights, board="9x6", square_mm=25.0, out=tmp_path / "py")
    strip = lambda t: [l for l in t.splitlines() if "_s " not in l and "seconds" not in l]
    assert strip((tmp_path / "py" / "rig.toml").read_text()) == strip((tmp_path / "cli.toml").read_text())
    assert py.summary["stereo"]["rms_px"] < 0.5


def test_rectify_equals_the_command(cli, tmp_path):
    d = DATA / "opencv_stereo_chessboard_9x6"
    rig = tmp_path / "rig.toml"
    lefts = sorted(d.glob("left*.jpg"))
    rights = sorted(d.glob("right*.jpg"))
    cli("calibrate", "--board", "9x6", "--square-mm", 25, "--left", d / "left*.jpg",
        "--right", d / "right*.jpg", "-o", rig)
    cli("rectify", "--rig", rig, lefts[0], rights[0], "-o", tmp_path / "cli")
    py = phyllo.rectify(lefts[0], rights[0], rig)
    for name in [p.stem for p in (tmp_path / "cli").iterdir() if p.suffix == ".png"]:
        assert np.array_equal(py.arrays[name], phyllo.read_image(tmp_path / "cli" / f"{name}.png")), name


def etr(x: float, etr_max: float, b: float) -> float:
    return etr_max * (1 - math.exp(-b * x))


def test_light_fit_and_canopy_equal_the_command(angles, canopy, cli, tmp_path):
    base, _ = angles
    rows = ["co2,ppfd,etr"]
    for i in range(1, 31):
        x = i * 66.0
        rows += [f"ambient,{x},{etr(x, 247.8, 0.0021)}", f"elevated,{x},{etr(x, 278.6, 0.0019)}"]
    curves = tmp_path / "curves.csv"
    curves.write_text("\n".join(rows) + "\n")
    cli("light", "fit", curves, "--groups", "co2", "-o", tmp_path / "fit_cli")
    fit = phyllo.light_fit(curves, groups="co2", out=tmp_path / "fit_py")
    files_equal(tmp_path / "fit_cli", tmp_path / "fit_py", ["fits.csv"])
    params = fit.documents["fits"]["groups"][0]["etr"]["params"]
    assert params[0] == pytest.approx(247.8, rel=1e-8) and params[1] == pytest.approx(0.0021, rel=1e-8)
    patches = base / "py" / "patches.csv"
    left = phyllo.read_csv(patches)["left"][0]
    times = tmp_path / "times.csv"
    times.write_text(f"left,time,plot,treatment\n{left},2006-07-20T13:00:00-05:00,p1,ambient\n")
    ppfd = tmp_path / "ppfd.csv"
    ppfd.write_text("time,ppfd_dir_horizontal,ppfd_diff\n2006-07-20T12:00:00-05:00,1500,300\n"
                    "2006-07-20T14:00:00-05:00,1400,300\n")
    cli("light", "canopy", patches, "--site", "40.04,-88.24,220", "--times", times, "--ppfd", ppfd,
        "--curves", tmp_path / "fit_cli" / "fits.json", "-o", tmp_path / "canopy_cli")
    py = phyllo.light_canopy([patches], times, ppfd, curves=tmp_path / "fit_py" / "fits.json",
                             site=[40.04, -88.24, 220.0], out=tmp_path / "canopy_py")
    files_equal(tmp_path / "canopy_cli", tmp_path / "canopy_py", ["integrated.csv", "patches_light.csv"])
    assert py.tables["integrated"]["plot"] == ["p1"]


def test_mosaic_equals_the_command(cli, tmp_path):
    entries = []
    for i, (pan, tilt) in enumerate([(-10.0, -50.0), (10.0, -50.0), (-10.0, -70.0)]):
        yy, xx = np.mgrid[0:60, 0:80]
        depth = (2800 + 3 * xx + 2 * yy + 40 * i).astype(np.float32)
        phyllo.write_image(tmp_path / f"view_{i}.pfm", depth)
        entries.append(f'[[view]]\npan_deg = {pan}\ntilt_deg = {tilt}\ndepth = "view_{i}.pfm"\n')
    views = tmp_path / "views.toml"
    views.write_text("[head]\norigin_mm = [0, 0, 3000]\ncamera_offset_mm = [0, 200, 0]\n\n"
                     "[camera]\nfocal_px = 100\nwidth_px = 80\nheight_px = 60\n\n" + "\n".join(entries))
    cli("mosaic", views, "-o", tmp_path / "cli.ply", "--height-map", tmp_path / "cli_height.pfm",
        "--cell-mm", 200, "--mesh", tmp_path / "cli_mesh.ply", "--blocks", 2)
    py = phyllo.mosaic(views, out=tmp_path / "py", height_map_cell_mm=200.0, mesh_blocks=2)
    assert (tmp_path / "py" / "mosaic.ply").read_bytes() == (tmp_path / "cli.ply").read_bytes()
    assert (tmp_path / "py" / "mesh.ply").read_bytes() == (tmp_path / "cli_mesh.ply").read_bytes()
    assert np.array_equal(py.arrays["height"], phyllo.read_image(tmp_path / "cli_height.pfm"), equal_nan=True)
    assert py.summary["mesh_vertices"] > 0
