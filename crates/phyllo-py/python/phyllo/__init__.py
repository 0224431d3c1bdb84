"""phyllo: the 3D structure of plants from images (B. Biskup, *Determination of structural
parameters of single plants and canopies using 3D techniques*, dissertation, 2009).

Arrays in and out are NumPy arrays; tables are column dicts that ``pandas.DataFrame(...)``
takes as they are; settings are keyword arguments (or a ``config`` dict) with the keys and
defaults of the workflow's TOML settings file. Every function that computes releases the
GIL, stops on Ctrl-C, and reports progress to ``progress(stage, done, total)`` when given
(return ``False`` from it to cancel). Errors are :class:`Error` and its subclasses.

Array functions (in memory): :func:`read_image`, :func:`write_image`, :func:`disparity`,
:func:`reconstruct`, :func:`measure_disc_pair`. Workflows (on files, as the ``phyllo``
command runs them, returning a :class:`Result`): :func:`calibrate`, :func:`rectify`,
:func:`leaf_angles`, :func:`analyze`, :func:`flow_depth`, :func:`mosaic`, :func:`discs`,
:func:`light_fit`, :func:`light_canopy`, and :func:`phyllo.synth.render`.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._errors import Cancelled, ConfigError, Error, FileError, InputError, MeasurementError
from ._tables import Columns, parse_csv, read_csv

__version__: str = _native.__version__

PathLike = Union[str, "os.PathLike[str]"]
Progress = Callable[[str, int, int], Optional[bool]]

__all__ = [
    "Error",
    "InputError",
    "ConfigError",
    "FileError",
    "MeasurementError",
    "Cancelled",
    "Result",
    "Disparity",
    "read_image",
    "write_image",
    "gray",
    "disparity",
    "reconstruct",
    "measure_disc_pair",
    "calibrate",
    "rectify",
    "leaf_angles",
    "analyze",
    "flow_depth",
    "mosaic",
    "discs",
    "light_fit",
    "light_canopy",
    "defaults",
    "read_csv",
    "parse_csv",
    "synth",
]


def _merge(config: Optional[Mapping[str, Any]], settings: Mapping[str, Any]) -> Dict[str, Any]:
    """``config`` with ``settings`` on top; a nested dict is merged into its table."""
    out: Dict[str, Any] = json.loads(json.dumps(dict(config or {}), default=_jsonable))
    for key, value in settings.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key].update(value)
        else:
            out[key] = value
    return out


def _jsonable(value: Any) -> Any:
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, (np.integer, np.floating)):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not a settings value")


def _json(value: Any) -> str:
    return json.dumps(value, default=_jsonable)


def _span(value: Any) -> Any:
    """``(min, max)`` as phyllo's ``"MIN:MAX"``; anything else as given."""
    if isinstance(value, (tuple, list)) and len(value) == 2:
        return f"{int(value[0])}:{int(value[1])}"
    return value


def _window(value: Any) -> Any:
    """``(width, height)`` as phyllo's ``"WxH"``; anything else as given."""
    if isinstance(value, (tuple, list)) and len(value) == 2:
        return f"{int(value[0])}x{int(value[1])}"
    return value


def _matching(table: Dict[str, Any]) -> Dict[str, Any]:
    if "disparities" in table:
        table["disparities"] = _span(table["disparities"])
    if "window" in table:
        table["window"] = _window(table["window"])
    return table


def defaults(workflow: str) -> Dict[str, Any]:
    """The default settings of a workflow (``"leaf-angles"``, ``"discs"``, …): the
    dissertation's values, with the keys of its TOML settings file."""
    return json.loads(_native.defaults(workflow))


# ---------------------------------------------------------------------------------------------
# Arrays


def read_image(path: PathLike) -> np.ndarray:
    """Reads PNG, JPEG, TIFF, PGM/PPM or PFM: ``(H, W)`` gray or ``(H, W, 3)`` RGB, of the
    file's sample type (``uint8``, ``uint16``, ``float32``; PFM maps keep NaN)."""
    return _native.read_image(os.fspath(path))


def write_image(path: PathLike, image: np.ndarray) -> None:
    """Writes an array (``uint8``, ``uint16``, ``float32``; ``(H, W)`` or ``(H, W, 3)``) as the
    format the extension names (``.png``, ``.tif``, ``.pgm``, ``.pfm``, ``.jpg``)."""
    _native.write_image(os.fspath(path), image)


def gray(image: np.ndarray) -> np.ndarray:
    """An image as gray ``float32``, as phyllo converts what it reads before matching (RGB by
    its luma weights; integer samples keep their values, unscaled)."""
    return _native.gray(image)


@dataclass
class Disparity:
    """A disparity map and its confidence, in the (rectified) left image.

    ``disparity``: ``d = x_left − x_right`` (px, ``float32``, NaN where unknown); ``peak``: the
    correlation peak per pixel; ``peak_ratio``: how much the best match stands out of the second
    best (1 = ambiguous); ``disparities``: the ``(min, max)`` searched. :func:`reconstruct` adds
    ``depth_mm`` (Z, mm) and ``points_mm`` (``(H, W, 3)``, the rectified left camera's frame)
    and ``left_rectified``.
    """

    disparity: np.ndarray
    peak: np.ndarray
    peak_ratio: np.ndarray
    disparities: Tuple[int, int]
    depth_mm: Optional[np.ndarray] = None
    points_mm: Optional[np.ndarray] = None
    left_rectified: Optional[np.ndarray] = None

    def points(self) -> np.ndarray:
        """The finite points as an ``(N, 3)`` array (mm), row by row."""
        if self.points_mm is None:
            raise InputError("points: this disparity has no geometry (give reconstruct a rig)")
        p = self.points_mm.reshape(-1, 3)
        return p[np.isfinite(p).all(axis=1)]


def disparity(
    left: np.ndarray,
    right: np.ndarray,
    *,
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **matching: Any,
) -> Disparity:
    """Matches a rectified pair with the dissertation's C2 correlation (the ``[matching]``
    table: ``window="17x7"`` or ``(17, 7)``, ``disparities="auto"``, ``"MIN:MAX"`` or
    ``(MIN, MAX)``, ``criterion="c2"``, ``lr_tolerance_px=1``, ``min_peak_ratio``,
    ``min_texture``).

    A C-contiguous ``float32`` ``(H, W)`` pair is read in place, without a copy; any other
    array (``uint8``, ``uint16``, ``float64``, RGB, or not C-contiguous) is converted to gray
    ``float32`` first (one copy). The maps are returned without a copy.
    """
    table = _matching(_merge(config, matching))
    d = _native.disparity(left, right, _json(table), progress)
    return Disparity(d["disparity"], d["peak"], d["peak_ratio"], tuple(d["disparities"]))


def reconstruct(
    left: np.ndarray,
    right: np.ndarray,
    rig: Optional[PathLike] = None,
    *,
    rectified: bool = False,
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **matching: Any,
) -> Disparity:
    """``phyllo reconstruct`` on arrays: the pair as read (gray or RGB) is rectified with the
    rig file (phyllo TOML, OpenCV YAML/XML, Middlebury ``calib.txt``) unless ``rectified``,
    matched (``**matching`` as in :func:`disparity`) and triangulated where the rig gives
    the geometry (``depth_mm``, ``points_mm``)."""
    table = _matching(_merge((config or {}).get("matching"), matching))
    stereo_config = {"matching": table, "rectified": rectified}
    d = _native.stereo(
        left, right, None if rig is None else os.fspath(rig), _json(stereo_config), progress
    )
    return Disparity(
        d["disparity"],
        d["peak"],
        d["peak_ratio"],
        tuple(d["disparities"]),
        d.get("depth_mm"),
        d.get("points_mm"),
        d.get("left_rectified"),
    )


def measure_disc_pair(
    first: np.ndarray,
    second: np.ndarray,
    *,
    references: Optional[Tuple[np.ndarray, np.ndarray]] = None,
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **settings: Any,
) -> Dict[str, Any]:
    """Measures the leaf discs of one pair of the screening stage (§5.4): ``first`` and
    ``second`` are the two positions (gray or RGB), ``references`` their flat-field images.
    ``**settings`` are the disc profile's keys (:func:`defaults` ``("discs")``).

    Returns ``{"discs": {column: [...]}, "invalid": str | None}``: per disc of the first
    image its centroid (px), A2D (px and mm²), A3D (mm²), mean Z (mm), matched share and
    status (``VALID`` or ``INVALID: why``).
    """
    table = _merge(config, settings)
    if "matching" in table and isinstance(table["matching"], dict):
        _matching(table["matching"])
    m = _native.measure_disc_pair(first, second, _json(table), references, progress)
    rows: List[Dict[str, Any]] = m["discs"]
    keys = list(rows[0].keys()) if rows else [
        "disc", "centroid_x_px", "centroid_y_px", "a2d_px", "a2d_mm2", "a3d_mm2",
        "mean_z_mm", "matched_share", "status",
    ]
    columns = {k: [r[k] for r in rows] for k in keys}
    return {"discs": columns, "invalid": m["invalid"]}


# ---------------------------------------------------------------------------------------------
# Workflows on files


@dataclass
class Result:
    """What a workflow gave: ``summary`` (the dict ``phyllo --json`` prints), ``text`` (the
    same for a person), ``files`` (what it wrote; empty when it ran in a temporary folder),
    ``tables`` (every CSV it wrote, by file stem, as column dicts), ``arrays`` (every map and
    image it wrote, by file stem) and ``documents`` (every JSON file, by stem)."""

    summary: Dict[str, Any]
    text: str
    files: List[Path] = field(default_factory=list)
    tables: Dict[str, Columns] = field(default_factory=dict)
    arrays: Dict[str, np.ndarray] = field(default_factory=dict)
    documents: Dict[str, Any] = field(default_factory=dict)


_IMAGE_SUFFIXES = {".pfm", ".tif", ".tiff", ".png", ".pgm", ".ppm", ".jpg", ".jpeg"}


def _load(
    folder: Path, written: Iterable[str], keep: bool, since: float
) -> Tuple[List[Path], Dict, Dict, Dict]:
    # What the run wrote: the files it names, and those in its folder written since it began
    # (some workflows name only their record, e.g. synth.json for every rendered shot), so
    # that older files in a reused folder are not taken for results.
    fresh = {p for p in folder.rglob("*") if p.is_file() and p.stat().st_mtime >= since}
    paths = sorted({Path(p) for p in written} | fresh)
    tables: Dict[str, Columns] = {}
    arrays: Dict[str, np.ndarray] = {}
    documents: Dict[str, Any] = {}
    for p in paths:
        key = p.relative_to(folder).with_suffix("").as_posix() if p.is_relative_to(folder) else p.stem
        suffix = p.suffix.lower()
        if suffix == ".csv":
            tables[key] = read_csv(p)
        elif suffix == ".json":
            documents[key] = json.loads(p.read_text(encoding="utf-8"))
        elif suffix in _IMAGE_SUFFIXES:
            arrays[key] = read_image(p)
    return (paths if keep else []), tables, arrays, documents


def _workflow(
    name: str,
    inputs: Dict[str, Any],
    config: Optional[Mapping[str, Any]],
    settings: Mapping[str, Any],
    out: Optional[PathLike],
    progress: Optional[Progress],
    options: Optional[Dict[str, Any]] = None,
) -> Result:
    table = _merge(config, settings)
    if isinstance(table.get("matching"), dict):
        _matching(table["matching"])

    def go(folder: Path, keep: bool) -> Result:
        since = time.time() - 1.0  # file times may be coarser than the clock
        summary, written, text = _native.run_workflow(
            name, _json(inputs), _json(table), os.fspath(folder), _json(options or {}), progress
        )
        files, tables, arrays, documents = _load(folder, written, keep, since)
        return Result(json.loads(summary), text, files, tables, arrays, documents)

    if out is not None:
        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        return go(folder, True)
    with tempfile.TemporaryDirectory(prefix="phyllo-") as tmp:
        return go(Path(tmp), False)


def _paths(values: Sequence[PathLike]) -> List[str]:
    if isinstance(values, (str, os.PathLike)):
        return [os.fspath(values)]
    return [os.fspath(v) for v in values]


def calibrate(
    left: Sequence[PathLike],
    right: Optional[Sequence[PathLike]] = None,
    *,
    out: Optional[PathLike] = None,
    rig: str = "rig.toml",
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **settings: Any,
) -> Result:
    """Calibrates a camera (``left`` only) or a stereo rig from chessboard images
    (``phyllo calibrate``). ``rig`` names the rig file written into ``out`` (``.toml``,
    ``.yml``, ``.xml``); ``summary`` is the calibration report (RMS, per-view errors)."""
    inputs = {"left": _paths(left), "right": None if right is None else _paths(right)}
    return _workflow("calibrate", inputs, config, settings, out, progress, {"rig": rig})


def rectify(
    left: PathLike,
    right: PathLike,
    rig: PathLike,
    *,
    out: Optional[PathLike] = None,
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **settings: Any,
) -> Result:
    """Rectifies a pair with its rig file (``phyllo rectify``); ``arrays`` holds the
    rectified images."""
    inputs = {"left": os.fspath(left), "right": os.fspath(right), "rig": os.fspath(rig)}
    return _workflow("rectify", inputs, config, settings, out, progress)


def leaf_angles(
    pairs: Sequence[Tuple[PathLike, PathLike]],
    rig: PathLike,
    *,
    out: Optional[PathLike] = None,
    rois: Optional[PathLike] = None,
    mask: Optional[np.ndarray] = None,
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **settings: Any,
) -> Result:
    """Leaf angles from stereo pairs (``phyllo leaf-angles``, §5.1): ``tables["patches"]`` has
    every patch's zenith, azimuth and 3D area and whether it was kept; ``summary`` the
    area-weighted distributions.

    ``mask``: a plant mask over the left images (``bool`` or nonzero = plant, such as a
    PlantCV mask), ``(H, W)``; pixels outside it are excluded. ``rois``: an ROI JSON file of
    manual regions. ``**settings``: the leaf-angle settings file's tables
    (``filters={"max_zenith_deg": 70}``, ``matching={"disparities": (150, 450)}``).
    """
    inputs: Dict[str, Any] = {
        "rig": os.fspath(rig),
        "pairs": [[os.fspath(a), os.fspath(b)] for a, b in pairs],
        "rois": None if rois is None else os.fspath(rois),
        "config_file": None,
        "keep_points": False,
        "exclude_mask": None,
    }
    with tempfile.TemporaryDirectory(prefix="phyllo-mask-") as tmp:
        if mask is not None:
            m = np.asarray(mask)
            if m.ndim != 2:
                raise InputError(f"mask: a mask is shaped (H, W); this one is {m.shape}")
            exclude = np.where(m.astype(bool), 0, 255).astype(np.uint8)
            path = Path(tmp) / "exclude.png"
            write_image(path, exclude)
            inputs["exclude_mask"] = os.fspath(path)
        return _workflow("leaf-angles", inputs, config, settings, out, progress)


def analyze(
    tables: Sequence[PathLike],
    *,
    groups: Optional[PathLike] = None,
    times: Optional[PathLike] = None,
    orientations: Sequence[PathLike] = (),
    out: Optional[PathLike] = None,
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **settings: Any,
) -> Result:
    """Leaf-angle tables → group distributions, KS tests, time series and periods
    (``phyllo analyze``). ``orientations``: ``orientations.csv`` tables of leaflets given a
    base and a tip (one beside a ``patches.csv`` is read anyway): ``summary["orientations"]``
    and, with ``times``, ``tables["orientation_series"]``. ``split_h`` (e.g. sunrise) splits
    the periods into one before and one after."""
    inputs = {
        "tables": _paths(tables),
        "groups": None if groups is None else os.fspath(groups),
        "times": None if times is None else os.fspath(times),
        "orientations": _paths(orientations) if orientations else [],
    }
    return _workflow("analyze", inputs, config, settings, out, progress)


def flow_depth(
    frames: Sequence[PathLike],
    *,
    rig: Optional[PathLike] = None,
    out: Optional[PathLike] = None,
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **settings: Any,
) -> Result:
    """Depth from 3 or 5 frames of a small-baseline stage (``phyllo flow-depth``, §4):
    ``arrays["depth"]`` (mm, NaN where not valid), ``arrays["flow"]``, ``arrays["confidence"]``
    and ``arrays["classes"]``."""
    inputs = {"frames": _paths(frames), "rig": None if rig is None else os.fspath(rig)}
    return _workflow("flow-depth", inputs, config, settings, out, progress)


def mosaic(
    views: PathLike,
    *,
    out: Optional[PathLike] = None,
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **settings: Any,
) -> Result:
    """The views of a pan/tilt head merged into one world-frame cloud (``phyllo mosaic``,
    §5.2), with its mesh and height map (``arrays["height"]``)."""
    return _workflow("mosaic", os.fspath(views), config, settings, out, progress)  # type: ignore[arg-type]


def discs(
    captures: PathLike,
    layout: PathLike,
    *,
    out: Optional[PathLike] = None,
    rgr_windows: Sequence[Tuple[float, float]] = (),
    rgr_window_tolerance_h: float = 1.0,
    separate_sd: bool = False,
    crops: bool = False,
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **settings: Any,
) -> Result:
    """A leaf-disc campaign (``phyllo discs``, §5.4): ``tables["observations"]`` (A2D, A3D per
    disc and time), ``tables["growth"]`` (RGR) and the treatment statistics in ``summary``.
    ``rgr_windows``: ``[(0, 24), (0, 48)]`` for the RGR of A3D per replicate over those hours
    (the dissertation's main statistic) and its treatment comparison, with the observations
    used no farther than ``rgr_window_tolerance_h`` from each end and the pairwise t tests on
    the SD pooled over all groups (R's ``pairwise.t.test`` default) unless ``separate_sd``.
    ``crops``: write each disc's ROI crop and mask into ``out/crops``."""
    inputs = {
        "captures": os.fspath(captures),
        "layout": os.fspath(layout),
        "crops": os.fspath(Path(out) / "crops") if crops and out is not None else None,
        "rgr_windows": [
            {"from_h": float(a), "to_h": float(b), "tolerance_h": float(rgr_window_tolerance_h),
             "pooled_sd": not separate_sd}
            for a, b in rgr_windows
        ],
    }
    if crops and out is None:
        raise InputError("crops: give out, the folder the crops go into")
    return _workflow("discs", inputs, config, settings, out, progress)


def light_fit(
    curves: PathLike,
    *,
    out: Optional[PathLike] = None,
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **settings: Any,
) -> Result:
    """Light-response fits of fluorescence curves (``phyllo light fit``, §5.3)."""
    return _workflow("light-fit", {"curves": os.fspath(curves)}, config, settings, out, progress)


def light_canopy(
    patches: Sequence[PathLike],
    times: PathLike,
    ppfd: PathLike,
    *,
    curves: Optional[PathLike] = None,
    out: Optional[PathLike] = None,
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **settings: Any,
) -> Result:
    """The light the measured leaf patches intercept over a day, and the canopy's electron
    transport where light-response curves are given (``phyllo light canopy``, §5.3)."""
    inputs = {
        "patches": _paths(patches),
        "times": os.fspath(times),
        "ppfd": os.fspath(ppfd),
        "curves": None if curves is None else os.fspath(curves),
    }
    return _workflow("light-canopy", inputs, config, settings, out, progress)


from . import synth  # noqa: E402  (uses the helpers above)
