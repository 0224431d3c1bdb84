"""Images and stereo matching from NumPy: the same numbers as the `phyllo` command, arrays
read in place, the GIL released, Ctrl-C honoured, and clear errors for bad arrays."""

from __future__ import annotations

import _thread
import threading
import time

import numpy as np
import pytest

import phyllo


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit for bit, NaN included."""
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def test_read_write_round_trip(jadeplant, tmp_path):
    rgb = phyllo.read_image(jadeplant / "im0.png")
    assert rgb.dtype == np.uint8 and rgb.shape == (497, 659, 3)
    gt = phyllo.read_image(jadeplant / "disp0GT.pfm")
    assert gt.dtype == np.float32 and gt.shape == (497, 659)
    assert np.isinf(gt).any() or np.isnan(gt).any() or np.isfinite(gt).all()
    for name, img in [("a.png", rgb), ("b.tif", gt), ("c.pfm", gt), ("d.png", rgb[..., 1].copy())]:
        phyllo.write_image(tmp_path / name, img)
        assert same(phyllo.read_image(tmp_path / name), img), name
    sixteen = (np.arange(40 * 30, dtype=np.uint16) * 50).reshape(30, 40)
    phyllo.write_image(tmp_path / "e.png", sixteen)
    assert same(phyllo.read_image(tmp_path / "e.png"), sixteen)


@pytest.mark.parametrize("range_", ["0:160", "auto"])
def test_disparity_equals_the_command(jadeplant, tmp_path, cli, range_):
    out = tmp_path / "d.pfm"
    cli(
        "disparity", jadeplant / "im0.png", jadeplant / "im1.png", "--rectified",
        "--disparities", range_, "-o", out,
        "--confidence", tmp_path / "c.pfm", "--peak-ratio", tmp_path / "r.pfm",
    )
    left = phyllo.read_image(jadeplant / "im0.png")
    right = phyllo.read_image(jadeplant / "im1.png")
    d = phyllo.disparity(left, right, disparities=range_)
    assert same(d.disparity, phyllo.read_image(out))
    assert same(d.peak, phyllo.read_image(tmp_path / "c.pfm"))
    assert same(d.peak_ratio, phyllo.read_image(tmp_path / "r.pfm"))
    assert np.isfinite(d.disparity).mean() > 0.5
    if range_ == "0:160":
        assert d.disparities == (0, 160)
        # The gray pair as phyllo makes it, given as C-contiguous float32 (read in place).
        gl, gr = phyllo.gray(left), phyllo.gray(right)
        assert gl.dtype == np.float32 and gl.flags.c_contiguous
        assert same(gl, phyllo.reconstruct(left, right, rectified=True, disparities=(0, 160)).left_rectified)
        d2 = phyllo.disparity(gl, gr, window=(17, 7), disparities=(0, 160))
        assert same(d2.disparity, d.disparity)
        # A view that is not C-contiguous is copied (documented) and gives the same map.
        wide_l = np.zeros((497, 2 * 659), np.float32)
        wide_l[:, ::2] = gl
        wide_r = np.zeros((497, 2 * 659), np.float32)
        wide_r[:, ::2] = gr
        d3 = phyllo.disparity(wide_l[:, ::2], wide_r[:, ::2], disparities=(0, 160))
        assert same(d3.disparity, d.disparity)


def test_reconstruct_equals_the_command(jadeplant, tmp_path, cli):
    cli(
        "reconstruct", jadeplant / "im0.png", jadeplant / "im1.png", "--rig", jadeplant / "calib.txt",
        "--rectified", "--disparities", "0:160", "-o", tmp_path / "points.ply",
        "--depth", tmp_path / "depth.pfm", "--disparity", tmp_path / "d.pfm",
    )
    left = phyllo.read_image(jadeplant / "im0.png")
    right = phyllo.read_image(jadeplant / "im1.png")
    r = phyllo.reconstruct(left, right, jadeplant / "calib.txt", rectified=True, disparities=(0, 160))
    assert same(r.disparity, phyllo.read_image(tmp_path / "d.pfm"))
    assert same(r.depth_mm, phyllo.read_image(tmp_path / "depth.pfm"))
    assert r.points_mm.shape == (497, 659, 3) and r.points_mm.dtype == np.float32
    # Z of the point map is the depth map; x follows from the principal point.
    z = r.points_mm[..., 2]
    assert same(z, r.depth_mm)
    pts = r.points()
    assert pts.shape[1] == 3 and len(pts) == np.isfinite(r.depth_mm).sum()


def test_c_contiguous_float32_is_read_in_place():
    a = np.random.default_rng(1).random((64, 80), dtype=np.float32)
    address, borrowed = phyllo._native._input_address(a)
    assert borrowed and address == a.ctypes.data
    for copied in [a[:, ::2], np.asfortranarray(a), (a * 255).astype(np.uint8), a.astype(np.float64)]:
        address, borrowed = phyllo._native._input_address(copied)
        assert not borrowed and address != copied.ctypes.data
    # The maps come back as arrays over phyllo's own buffers (no copy): not owning their data.
    d = phyllo.disparity(a, np.roll(a, -3, axis=1), disparities=(0, 8))
    assert not d.disparity.flags.owndata and d.disparity.flags.writeable
    assert d.disparity.base is not None


def big_pair(seed: int = 2, h: int = 3000, w: int = 4000):
    rng = np.random.default_rng(seed)
    left = rng.random((h, w), dtype=np.float32) * 200
    right = np.roll(left, -20, axis=1)
    return left, right


def test_the_gil_is_released_during_a_match():
    left, right = big_pair()
    counts = {"during": 0}
    running = threading.Event()
    stop = threading.Event()

    def count():
        running.set()
        while not stop.is_set():
            counts["during"] += 1

    t = threading.Thread(target=count)
    t.start()
    running.wait()
    start = counts["during"]
    t0 = time.perf_counter()
    d = phyllo.disparity(left, right, disparities=(0, 127))
    elapsed = time.perf_counter() - t0
    during = counts["during"] - start
    stop.set()
    t.join()
    assert np.nanmedian(d.disparity) == pytest.approx(20, abs=0.01)
    # A Python thread that can run only with the GIL counted on while phyllo matched.
    assert elapsed > 0.2, f"the match took only {elapsed:.3f} s: make the pair larger"
    assert during > 10_000, f"{during} counts in {elapsed:.2f} s"


def test_ctrl_c_stops_a_match():
    left, right = big_pair()
    t0 = time.perf_counter()
    phyllo.disparity(left, right, disparities=(0, 127))
    full = time.perf_counter() - t0
    timer = threading.Timer(0.1 * full, _thread.interrupt_main)
    t0 = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        phyllo.disparity(left, right, disparities=(0, 127))
    stopped = time.perf_counter() - t0
    timer.join()
    assert stopped < 0.7 * full, f"stopped after {stopped:.2f} s of {full:.2f} s"


def test_progress_is_reported_and_can_cancel():
    left, right = big_pair(h=600, w=800)
    seen = []
    phyllo.disparity(left, right, disparities=(0, 31), progress=lambda *a: seen.append(a))
    assert seen[-1] == ("match", 1, 1), seen
    big_left, big_right = big_pair()
    with pytest.raises(phyllo.Cancelled, match="cancelled"):
        phyllo.disparity(big_left, big_right, disparities=(0, 127), progress=lambda *a: False)


def test_bad_arrays_are_clear_errors():
    a = np.zeros((40, 60), np.float32)
    with pytest.raises(phyllo.InputError, match=r"left: dtype int64 .* use uint8, uint16, float32 or float64"):
        phyllo.disparity(np.zeros((40, 60), np.int64), a, disparities=(0, 8))
    with pytest.raises(phyllo.InputError, match=r"right: an image is shaped \(H, W\) or \(H, W, 3\); .*\[40, 60, 4\]"):
        phyllo.disparity(a, np.zeros((40, 60, 4), np.uint8), disparities=(0, 8))
    with pytest.raises(phyllo.InputError, match="right: expected a NumPy array, got list"):
        phyllo.disparity(a, [[1.0]], disparities=(0, 8))
    with pytest.raises(phyllo.InputError, match="60×40 px and the right 50×40 px"):
        phyllo.disparity(a, np.zeros((40, 50), np.float32), disparities=(0, 8))
    with pytest.raises(phyllo.InputError, match="NaN or infinite"):
        phyllo.disparity(np.full((40, 60), np.nan, np.float32), a, disparities=(0, 8))
    e = pytest.raises(phyllo.ConfigError, phyllo.disparity, a, a, windw=(5, 5)).value
    assert "windw" in str(e) and e.chain[0].startswith("config: not a valid matching table")
    assert isinstance(e, ValueError) and isinstance(e, phyllo.Error)
    with pytest.raises(phyllo.ConfigError, match="config: not a valid matching table: window: '4x5' is not a window WxH: both sides must be odd"):
        phyllo.disparity(a, a, window=(4, 5))
    with pytest.raises(phyllo.ConfigError, match="depth range needs the rig"):
        phyllo.disparity(a, a, disparities="depth:100:200")
    e = pytest.raises(phyllo.FileError, phyllo.read_image, "/nonexistent/left.png").value
    assert isinstance(e, OSError) and "/nonexistent/left.png" in str(e)
    with pytest.raises(phyllo.InputError, match="not.png"):
        import tempfile, os
        with tempfile.TemporaryDirectory() as tmp:
            p = os.path.join(tmp, "not.png")
            open(p, "wb").write(b"this is not an image")
            phyllo.read_image(p)
